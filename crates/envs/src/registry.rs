//! The task registry: every task id s2v knows, and how to build it.

use serde::{Deserialize, Serialize};

use crate::{ActionRepeat, Env, EnvError, FrameStack, PixelConfig};

/// How to build an environment beyond its id.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EnvOptions {
    /// Produce pixels alongside the state (None: state only, nothing is rendered).
    pub pixels: Option<PixelConfig>,
    /// Agent action repeat (1 or 0 = none).
    #[serde(default)]
    pub action_repeat: usize,
    /// Frames stacked along channels (1 or 0 = none); only meaningful with pixels.
    #[serde(default)]
    pub frame_stack: usize,
}

/// Builds a task's base environment (pixels only if configured).
pub type Constructor = fn(Option<PixelConfig>) -> Result<Box<dyn Env>, EnvError>;

/// One registered task.
pub struct TaskEntry {
    pub id: &'static str,
    pub build: Constructor,
}

/// All tasks, in the order `s2v envs` lists them. Each suite owns its list.
pub fn registry() -> Vec<TaskEntry> {
    let mut all = crate::dmc::tasks();
    all.extend(crate::adroit::tasks());
    all.extend(crate::maniskill::tasks());
    all
}

/// Builds a state-only environment.
pub fn make(id: &str) -> Result<Box<dyn Env>, EnvError> {
    make_with(id, &EnvOptions::default())
}

/// Builds an environment with pixels and wrappers as asked.
pub fn make_with(id: &str, options: &EnvOptions) -> Result<Box<dyn Env>, EnvError> {
    let entries = registry();
    let entry = entries
        .iter()
        .find(|e| e.id == id)
        .ok_or_else(|| EnvError::UnknownTask {
            id: id.to_string(),
            known: entries.iter().map(|e| e.id).collect::<Vec<_>>().join(", "),
        })?;
    let mut env = (entry.build)(options.pixels.clone())?;
    if options.action_repeat > 1 {
        env = Box::new(ActionRepeat::new(env, options.action_repeat)?);
    }
    if options.frame_stack > 1 {
        if options.pixels.is_none() {
            return Err(EnvError::BadOption {
                task: id.to_string(),
                reason: "frame stacking needs pixels".into(),
            });
        }
        env = Box::new(FrameStack::new(env, options.frame_stack)?);
    }
    Ok(env)
}
