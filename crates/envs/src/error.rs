use s2v_sim::SimError;

/// Everything that can go wrong creating or stepping an environment.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// `suggestion`: the canonical id nearest to `id`, if one is close.
    #[error("unknown task '{id}'{}; known tasks: {known}", did_you_mean(.suggestion))]
    UnknownTask {
        id: String,
        suggestion: Option<String>,
        known: String,
    },
    #[error("task {task}: invalid action: {reason}")]
    InvalidAction { task: String, reason: String },
    #[error("task {task}: step() called before reset()")]
    NotReset { task: String },
    #[error("task {task}: {reason}")]
    BadOption { task: String, reason: String },
    #[error("task {task}: cannot load its real models: {reason}")]
    Assets { task: String, reason: String },
    /// The simulator's message is part of this one (Python shows only the top message), so it
    /// is not also a `source`: the CLI's `error: a: b` chain would print it twice.
    #[error("task {task}: {error}")]
    Sim { task: String, error: SimError },
    #[error("environment worker thread {0} stopped unexpectedly")]
    WorkerDied(usize),
}

fn did_you_mean(suggestion: &Option<String>) -> String {
    suggestion
        .as_ref()
        .map(|s| format!(" (did you mean '{s}'?)"))
        .unwrap_or_default()
}

impl EnvError {
    pub fn sim(task: &str, source: SimError) -> Self {
        EnvError::Sim {
            task: task.to_string(),
            error: source,
        }
    }
}
