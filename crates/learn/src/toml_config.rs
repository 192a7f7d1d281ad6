//! What every typed run config can do: read and write TOML, merge a file over itself, take
//! `--set key.path=value` overrides, validate. One implementation for SAC, DAgger and AAC.

use std::path::Path;

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::config::ConfigError;

/// Keys that may be absent from a serialised config (optional fields: TOML has no `None`) yet
/// set by the user. A key set in the wrong section is still refused, by that section's
/// `deny_unknown_fields`.
const OPTIONAL_KEYS: [&str; 7] = [
    "target_entropy",
    "goal_max_height",
    "grasp_min_force",
    "target_kl",
    "control_mode",
    "reward_mode",
    "time_limit",
];

/// Where a number must lie (beyond being finite, which every float must be).
#[derive(Clone, Copy, Debug)]
enum Range {
    /// `> 0`.
    Positive,
    /// `>= 0`.
    NonNegative,
    /// `[0, 1]`.
    Unit,
    /// `>= 1` (sizes and counts).
    AtLeastOne,
}

/// Ranges of keys of every config (SAC, DAgger, AAC), by dotted path; keys a config lacks are
/// simply not there. Checked on the TOML tree, so every config gets them from one table.
const RANGES: [(&str, Range); 20] = [
    ("run.max_wall_s", Range::NonNegative),
    ("run.total_env_steps", Range::AtLeastOne),
    ("sac.gamma", Range::Unit),
    ("sac.tau", Range::Unit),
    ("sac.lr_actor", Range::Positive),
    ("sac.lr_critic", Range::Positive),
    ("sac.lr_alpha", Range::Positive),
    ("sac.reward_scale", Range::Positive),
    ("sac.utd", Range::Positive),
    // 0 with autotune off: no entropy term.
    ("sac.init_alpha", Range::NonNegative),
    ("sac.batch_size", Range::AtLeastOne),
    ("sac.buffer_size", Range::AtLeastOne),
    ("dagger.lr", Range::Positive),
    ("dagger.utd", Range::Positive),
    ("dagger.bc_threshold", Range::NonNegative),
    ("dagger.batch_size", Range::AtLeastOne),
    ("dagger.buffer_size", Range::AtLeastOne),
    ("env.pixels.width", Range::AtLeastOne),
    ("env.pixels.height", Range::AtLeastOne),
    ("eval.episodes", Range::AtLeastOne),
];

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
    let Some((_, range)) = RANGES.iter().find(|(k, _)| *k == path) else {
        return Ok(());
    };
    let (ok, want) = match range {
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
