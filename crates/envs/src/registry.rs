//! The task registry: every task id s2v knows, and how to build it.

use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use crate::maniskill::{ControlMode, RewardMode};
use crate::{ActionRepeat, Env, EnvError, FrameStack, PixelConfig, Suite, TaskSpec};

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

/// Builds a task's base environment with task options ([`TaskOptions`]).
pub type OptionsConstructor =
    fn(&'static str, Option<PixelConfig>, &TaskOptions) -> Result<Box<dyn Env>, EnvError>;

/// One registered task, with the facts about it that presets and reports need (so that no
/// crate above works them out from the id).
pub struct TaskEntry {
    /// The canonical id: what specs, configs and run records carry.
    pub id: &'static str,
    /// Other names of the same task (e.g. `adroit/hammer` for `adroit/hammer-v1`); they are
    /// accepted wherever an id is and resolve to `id`.
    pub aliases: &'static [&'static str],
    pub build: Constructor,
    /// The benchmark suite it belongs to.
    pub suite: Suite,
    /// Its name within the suite without reward version (`pick-cube`, `relocate`,
    /// `cartpole-balance`).
    pub name: &'static str,
    /// Runs on a mobile base (ManiSkill's mobile Panda).
    pub mobile: bool,
    /// The constructor that takes task options; `None`: the task takes none.
    pub with_options: Option<OptionsConstructor>,
}

/// Options beyond pixels and wrappers that some tasks take (today the ManiSkill ports): the
/// arm's control mode, the reward mode, and pick-cube's goal range and grasp force. Each
/// is `None` for the task's own default; [`check_task_option`] validates the numbers.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TaskOptions {
    pub control: Option<ControlMode>,
    pub reward_mode: Option<RewardMode>,
    pub goal_max_height: Option<f64>,
    pub grasp_min_force: Option<f64>,
}

impl TaskOptions {
    pub fn is_empty(&self) -> bool {
        self == &Self::default()
    }
}

/// Whether `id` names a registered task that takes [`TaskOptions`].
pub fn takes_task_options(id: &str) -> bool {
    lookup(id).is_ok_and(|e| e.with_options.is_some())
}

/// Checks one numeric task option (`goal_max_height` in m, `grasp_min_force` in N) for `id`:
/// the task must take it and the value be in its range. One place for the env and the
/// trainers' configs.
pub fn check_task_option(id: &str, name: &str, value: f64) -> Result<(), String> {
    crate::maniskill::check_pick_cube_option(id, name, value)
}

/// Builds a base environment (pixels if given) with task options; a task that takes none is
/// refused.
pub fn make_with_task_options(
    id: &str,
    pixels: Option<PixelConfig>,
    options: &TaskOptions,
) -> Result<Box<dyn Env>, EnvError> {
    let entry = lookup(id)?;
    match entry.with_options {
        Some(build) => build(entry.id, pixels, options),
        None => Err(EnvError::BadOption {
            task: entry.id.to_string(),
            reason: "not a ManiSkill task".into(),
        }),
    }
}

impl TaskSpec {
    /// The suite of this spec's task, from its registry entry (`None` for an env that is not
    /// registered, such as a test's own).
    pub fn suite(&self) -> Option<Suite> {
        lookup(&self.id).ok().map(|e| e.suite)
    }
}

/// The suite of a task id, from its registry entry. An id no table declares is an error: the
/// registry's unknown-task error (with its suggestion) where the id starts with a suite's
/// prefix, else one naming the prefixes.
pub fn suite_of(id: &str) -> Result<Suite, String> {
    match lookup(id) {
        Ok(e) => Ok(e.suite),
        Err(err) => {
            let prefix = id.split('/').next().unwrap_or("");
            if SUITES.iter().any(|s| s.as_str() == prefix) {
                Err(err.to_string())
            } else {
                Err(format!(
                    "task '{id}' has no known benchmark prefix (dmc/, adroit/, maniskill/)"
                ))
            }
        }
    }
}

/// The suite's display name of a task id (`DMControl`, `Adroit`, `ManiSkill`); for an id no
/// table declares (an old run's), the suite its prefix names, else that first path part.
pub fn suite_label(id: &str) -> String {
    if let Ok(e) = lookup(id) {
        return e.suite.label().to_string();
    }
    let prefix = id.split('/').next().unwrap_or("");
    SUITES
        .iter()
        .find(|s| s.as_str() == prefix)
        .map_or_else(|| prefix.to_string(), |s| s.label().to_string())
}

/// Every suite, in the registry's order.
const SUITES: [Suite; 3] = [Suite::Dmc, Suite::Adroit, Suite::ManiSkill];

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
