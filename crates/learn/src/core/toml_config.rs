//! What every typed run config can do: read and write TOML, merge a file over itself, take
//! `--set key.path=value` overrides, validate. One implementation for every method's config.

use std::path::Path;

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::config::ConfigError;

/// Keys that may be absent from a serialised config (optional fields: TOML has no `None`) yet
/// set by the user. A key set in the wrong section is still refused, by that section's
/// `deny_unknown_fields`.
const OPTIONAL_KEYS: [&str; 9] = [
    "anneal_env_steps",
    "trunk",
    "target_entropy",
    "goal_max_height",
    "grasp_min_force",
    "target_kl",
    "control_mode",
    "reward_mode",
    "time_limit",
];

/// Where a number must lie (beyond being finite, which every float must be).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Range {
    /// `> 0`.
    Positive,
    /// `>= 0`.
    NonNegative,
    /// `[0, 1]`.
    Unit,
    /// `>= 1` (sizes and counts).
    AtLeastOne,
    /// Any finite value: the key has no range, and the table says so (every numeric key of
    /// every config is in [`RANGES`], which `config_values.rs` checks by walking them all).
    Any,
}

impl Range {
    /// A value outside the range, for tests that walk every key.
    pub fn violation(self) -> Option<&'static str> {
        match self {
            Range::Positive | Range::AtLeastOne => Some("0"),
            Range::NonNegative => Some("-1"),
            Range::Unit => Some("1.5"),
            Range::Any => None,
        }
    }
}

/// The range of every numeric key of every config (SAC, PPO, DAgger, AAC, DrQ-v2), by dotted path:
/// the one table a value is checked against, wherever the config comes from. `[]` stands for
/// any array index, and a pattern starting with `*` matches any key ending in the rest.
pub const RANGES: &[(&str, Range)] = &[
    ("run.seed", Range::Any),
    ("run.total_env_steps", Range::AtLeastOne),
    ("run.max_wall_s", Range::NonNegative),
    // 0 = all cores / one env thread per core torch leaves free.
    ("run.threads", Range::Any),
    ("run.env_threads", Range::Any),
    // 0 = a metrics line at every evaluation only / a checkpoint only at the end.
    ("run.log_every", Range::Any),
    ("run.checkpoint_every", Range::Any),
    ("eval.every", Range::Any),
    ("eval.episodes", Range::AtLeastOne),
    ("eval.seed_offset", Range::Any),
    // 0 or 1 = the final evaluation only.
    ("eval.final_points", Range::Any),
    ("env.num_envs", Range::AtLeastOne),
    ("env.action_repeat", Range::AtLeastOne),
    ("env.time_limit", Range::AtLeastOne),
    ("env.goal_max_height", Range::Positive),
    ("env.grasp_min_force", Range::NonNegative),
    ("env.pixels.width", Range::AtLeastOne),
    ("env.pixels.height", Range::AtLeastOne),
    ("env.pixels.frame_stack", Range::AtLeastOne),
    ("env.pixels.action_repeat", Range::AtLeastOne),
    // Every MLP's hidden widths: a zero-width layer has no weights to draw.
    ("*hidden[]", Range::AtLeastOne),
    ("sac.gamma", Range::Unit),
    ("sac.tau", Range::Unit),
    ("sac.batch_size", Range::AtLeastOne),
    ("sac.buffer_size", Range::AtLeastOne),
    ("sac.lr_actor", Range::Positive),
    ("sac.lr_critic", Range::Positive),
    ("sac.lr_alpha", Range::Positive),
    ("sac.reward_scale", Range::Positive),
    ("sac.learning_starts", Range::Any),
    ("sac.training_freq", Range::AtLeastOne),
    ("sac.utd", Range::Positive),
    // 0 with autotune off: no entropy term (with autotune, SacParams::validate refuses it).
    ("sac.init_alpha", Range::NonNegative),
    ("sac.target_entropy", Range::Any),
    ("sac.actor_update_every", Range::AtLeastOne),
    ("sac.target_update_every", Range::AtLeastOne),
    // The bounds' order is a cross-field check (the configs' `validate`).
    ("network.log_std_min", Range::Any),
    ("network.log_std_max", Range::Any),
    ("log_std_min", Range::Any),
    ("log_std_max", Range::Any),
    ("ppo.num_envs", Range::AtLeastOne),
    ("ppo.rollout_steps", Range::AtLeastOne),
    ("ppo.gamma", Range::Unit),
    ("ppo.gae_lambda", Range::Unit),
    ("ppo.clip_coef", Range::Positive),
    ("ppo.ent_coef", Range::NonNegative),
    ("ppo.vf_coef", Range::Positive),
    ("ppo.max_grad_norm", Range::Positive),
    ("ppo.update_epochs", Range::AtLeastOne),
    ("ppo.num_minibatches", Range::AtLeastOne),
    ("ppo.lr", Range::Positive),
    ("ppo.target_kl", Range::Positive),
    ("ppo.anneal_env_steps", Range::AtLeastOne),
    ("ppo.network.init_log_std", Range::Any),
    ("ppo.network.actor_out_scale", Range::Positive),
    ("dagger.buffer_size", Range::AtLeastOne),
    ("dagger.lr", Range::Positive),
    ("dagger.n_collect", Range::AtLeastOne),
    ("dagger.batch_size", Range::AtLeastOne),
    ("dagger.utd", Range::Positive),
    ("dagger.bc_threshold", Range::NonNegative),
    ("dagger.learning_starts", Range::Any),
    ("drq.gamma", Range::Unit),
    ("drq.tau", Range::Unit),
    ("drq.lr", Range::Positive),
    ("drq.batch_size", Range::AtLeastOne),
    ("drq.buffer_size", Range::AtLeastOne),
    ("drq.learning_starts", Range::Any),
    ("drq.training_freq", Range::AtLeastOne),
    ("drq.utd", Range::Positive),
    ("drq.n_step", Range::AtLeastOne),
    ("drq.std_init", Range::Positive),
    ("drq.std_final", Range::Positive),
    // 0: σ is `std_final` from the first step.
    ("drq.std_schedule_env_steps", Range::Any),
    ("drq.std_clip", Range::Positive),
    // 0: no augmentation (an ablation).
    ("drq.augment_pad", Range::NonNegative),
    ("critic_features", Range::AtLeastOne),
    ("actor.trunk", Range::AtLeastOne),
    ("student.trunk", Range::AtLeastOne),
];

/// The range [`RANGES`] gives `key` (array indices written `[3]` or `[]`), if any.
pub fn range_of(key: &str) -> Option<Range> {
    let normalised = strip_indices(key);
    RANGES
        .iter()
        .find(|(pattern, _)| match pattern.strip_prefix('*') {
            Some(suffix) => normalised.ends_with(suffix),
            None => *pattern == normalised,
        })
        .map(|(_, range)| *range)
}

/// `a.b[3].c[0]` → `a.b[].c[]`.
fn strip_indices(key: &str) -> String {
    let mut out = String::with_capacity(key.len());
    let mut in_index = false;
    for ch in key.chars() {
        match ch {
            '[' => {
                in_index = true;
                out.push('[');
            }
            ']' => {
                in_index = false;
                out.push(']');
            }
            _ if in_index => {}
            _ => out.push(ch),
        }
    }
    out
}

/// Every float in `value` finite, every key of [`RANGES`] in its range; errors name the key.
pub fn check_values(value: &toml::Value, path: &str) -> Result<(), ConfigError> {
    let bad = |message: String| {
        Err(ConfigError::Value {
            key: path.to_string(),
            message,
        })
    };
    let number = match value {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let key = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                check_values(v, &key)?;
            }
            return Ok(());
        }
        toml::Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                check_values(v, &format!("{path}[{i}]"))?;
            }
            return Ok(());
        }
        toml::Value::Float(f) => {
            if !f.is_finite() {
                return bad(format!("{f} is not a finite number"));
            }
            *f
        }
        toml::Value::Integer(i) => *i as f64,
        _ => return Ok(()),
    };
    let Some(range) = range_of(path) else {
        return Ok(());
    };
    let (ok, want) = match range {
        Range::Any => (true, ""),
        Range::Positive => (number > 0.0, "must be positive"),
        Range::NonNegative => (number >= 0.0, "must be non-negative"),
        Range::Unit => ((0.0..=1.0).contains(&number), "must be in [0, 1]"),
        Range::AtLeastOne => (number >= 1.0, "must be at least 1"),
    };
    if ok {
        Ok(())
    } else {
        bad(format!("{value} {want}"))
    }
}

pub trait TomlConfig: Serialize + DeserializeOwned + Sized {
    /// The config's own cross-field checks.
    fn validate(&self) -> Result<(), ConfigError>;

    /// [`check_values`] (finite floats, known ranges) and then [`TomlConfig::validate`]: what
    /// every config read from a file or changed by `--set` passes.
    fn check(&self) -> Result<(), ConfigError> {
        check_values(
            &toml::Value::Table(toml::Table::try_from(self).expect("serialisable")),
            "",
        )?;
        self.validate()
    }

    fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a config always serialises")
    }

    fn from_toml(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let parse = |message: String| ConfigError::Parse {
            origin: origin.to_string(),
            message,
        };
        // Values first, so a NaN is reported as such whatever the field's type.
        let tree: toml::Table = toml::from_str(text).map_err(|e| parse(e.to_string()))?;
        let tree = toml::Value::Table(tree);
        check_values(&tree, "").map_err(|e| parse(e.to_string()))?;
        let cfg: Self = tree
            .try_into()
            .map_err(|e: toml::de::Error| parse(e.to_string()))?;
        cfg.check()?;
        Ok(cfg)
    }

    /// Merges a TOML file over this config: keys in the file replace ours, the rest stay.
    fn merge_file(&self, path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.display().to_string(),
            source,
        })?;
        let origin = path.display().to_string();
        let parse = |message: String| ConfigError::Parse {
            origin: origin.clone(),
            message,
        };
        let overlay: toml::Table = toml::from_str(&text).map_err(|e| parse(e.to_string()))?;
        check_values(&toml::Value::Table(overlay.clone()), "").map_err(|e| parse(e.to_string()))?;
        let mut base = toml::Table::try_from(self).expect("serialisable");
        merge_tables(&mut base, overlay, "").map_err(parse)?;
        let merged: Self = toml::Value::Table(base)
            .try_into()
            .map_err(|e: toml::de::Error| parse(e.to_string()))?;
        merged.check()?;
        Ok(merged)
    }

    /// Applies `key.path=value`; the value is read as TOML (`0.5`, `true`, `[256, 256]`) or
    /// else as a plain string.
    fn set(&self, assignment: &str) -> Result<Self, ConfigError> {
        let err = |message: String| ConfigError::Override {
            assignment: assignment.to_string(),
            message,
        };
        let (key, raw) = assignment
            .split_once('=')
            .ok_or_else(|| err("expected key=value, e.g. run.seed=3".into()))?;
        let (key, raw) = (key.trim(), raw.trim());
        if looks_like_integer(raw) && raw.replace('_', "").parse::<i64>().is_err() {
            return Err(err(format!(
                "{raw} is out of range: config integers lie in [{}, {}] (TOML's 64-bit integers)",
                i64::MIN,
                i64::MAX
            )));
        }
        let value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(raw.to_string()));
        let mut root = toml::Value::Table(toml::Table::try_from(self).expect("serialisable"));
        let parts: Vec<&str> = key.split('.').collect();
        let mut node = &mut root;
        for (depth, part) in parts.iter().enumerate() {
            let table = node
                .as_table_mut()
                .ok_or_else(|| err(format!("'{}' is not a section", parts[..depth].join("."))))?;
            let last = depth + 1 == parts.len();
            if !table.contains_key(*part) {
                if !(last && OPTIONAL_KEYS.contains(part)) {
                    let known: Vec<&String> = table.keys().collect();
                    return Err(err(format!("unknown key '{part}'; known here: {known:?}")));
                }
                table.insert(part.to_string(), value.clone());
                break;
            }
            node = table.get_mut(*part).unwrap();
            if last {
                // An integer where a float is expected is fine (`sac.gamma=1`).
                *node = match (&*node, &value) {
                    (toml::Value::Float(_), toml::Value::Integer(i)) => {
                        toml::Value::Float(*i as f64)
                    }
                    _ => value.clone(),
                };
            }
        }
        check_values(&root, "").map_err(|e| err(e.to_string()))?;
        let cfg: Self = root
            .try_into()
            .map_err(|e: toml::de::Error| err(e.to_string()))?;
        cfg.check().map_err(|e| err(e.to_string()))?;
        Ok(cfg)
    }
}

/// A bare decimal integer (sign, digits, `_` separators): what TOML would read as an integer
/// if it fitted, and what must not then be taken as a string.
fn looks_like_integer(raw: &str) -> bool {
    let digits = raw.strip_prefix(['+', '-']).unwrap_or(raw);
    !digits.is_empty()
        && digits.starts_with(|c: char| c.is_ascii_digit())
        && digits.chars().all(|c| c.is_ascii_digit() || c == '_')
}

fn merge_tables(base: &mut toml::Table, overlay: toml::Table, path: &str) -> Result<(), String> {
    for (k, v) in overlay {
        let full = if path.is_empty() {
            k.clone()
        } else {
            format!("{path}.{k}")
        };
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o, &full)?,
            (Some(slot), v) => *slot = v,
            (None, v) if OPTIONAL_KEYS.contains(&k.as_str()) => {
                base.insert(k, v);
            }
            (None, _) => return Err(format!("unknown key '{full}'")),
        }
    }
    Ok(())
}
