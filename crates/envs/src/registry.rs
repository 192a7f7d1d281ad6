//! The task registry: every task id s2v knows, and how to build it.

use std::sync::OnceLock;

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

/// Builds a task's base environment (pixels only if configured). It receives the entry's
/// canonical id, which its spec carries, so no constructor rebuilds an id from parts.
pub type Constructor = fn(&'static str, Option<PixelConfig>) -> Result<Box<dyn Env>, EnvError>;

/// One registered task.
pub struct TaskEntry {
    /// The canonical id: what specs, configs and run records carry.
    pub id: &'static str,
    /// Other names of the same task (e.g. `adroit/hammer` for `adroit/hammer-v1`); they are
    /// accepted wherever an id is and resolve to `id`.
    pub aliases: &'static [&'static str],
    pub build: Constructor,
}

/// All tasks, in the order `s2v envs` lists them. Each suite declares its own table once;
/// this only concatenates them.
pub fn registry() -> &'static [TaskEntry] {
    static REGISTRY: OnceLock<Vec<TaskEntry>> = OnceLock::new();
    REGISTRY.get_or_init(|| {
        let mut all = crate::dmc::tasks();
        all.extend(crate::adroit::tasks());
        all.extend(crate::maniskill::tasks());
        all
    })
}

/// The registry entry of a canonical id or an alias.
pub fn lookup(id: &str) -> Result<&'static TaskEntry, EnvError> {
    registry()
        .iter()
        .find(|e| e.id == id || e.aliases.contains(&id))
        .ok_or_else(|| unknown_task(id))
}

/// The canonical id of a registered id or alias; an unknown id is an error that suggests the
/// nearest known one and lists them all.
pub fn canonical_id(id: &str) -> Result<&'static str, EnvError> {
    lookup(id).map(|e| e.id)
}

/// The error for an id no table declares.
fn unknown_task(id: &str) -> EnvError {
    let entries = registry();
    let wanted = id.to_ascii_lowercase();
    // Nearest name (ids and aliases alike), by edit distance, if it is close enough to be a typo.
    let suggestion = entries
        .iter()
        .flat_map(|e| {
            std::iter::once(e.id)
                .chain(e.aliases.iter().copied())
                .map(move |n| (n, e.id))
        })
        .map(|(name, canonical)| {
            (
                strsim::levenshtein(&wanted, &name.to_ascii_lowercase()),
                canonical,
            )
        })
        .min_by_key(|&(d, _)| d)
        .filter(|&(d, _)| d <= (id.len() / 3).max(3))
        .map(|(_, canonical)| canonical.to_string());
    EnvError::UnknownTask {
        id: id.to_string(),
        suggestion,
        known: entries.iter().map(|e| e.id).collect::<Vec<_>>().join(", "),
    }
}

/// Builds a state-only environment.
pub fn make(id: &str) -> Result<Box<dyn Env>, EnvError> {
    make_with(id, &EnvOptions::default())
}

/// Builds an environment with pixels and wrappers as asked; `id` may be an alias, the env's
/// spec carries the canonical id.
pub fn make_with(id: &str, options: &EnvOptions) -> Result<Box<dyn Env>, EnvError> {
    let entry = lookup(id)?;
    wrap((entry.build)(entry.id, options.pixels.clone())?, options)
}

/// Wraps a base env (pixels already as `options` asks) in the action repeat and frame stack
/// of `options`, as [`make_with`] does.
pub fn wrap(mut env: Box<dyn Env>, options: &EnvOptions) -> Result<Box<dyn Env>, EnvError> {
    if options.action_repeat > 1 {
        env = Box::new(ActionRepeat::new(env, options.action_repeat)?);
    }
    if options.frame_stack > 1 {
        if options.pixels.is_none() {
            return Err(EnvError::BadOption {
                task: env.spec().id.clone(),
                reason: "frame stacking needs pixels".into(),
            });
        }
        env = Box::new(FrameStack::new(env, options.frame_stack)?);
    }
    Ok(env)
}
