//! Config layers, written once for `s2v train` and `s2v compare`: a method's preset, then a
//! TOML file, then the seed, then each `--set`, with the checks that keep the layers
//! consistent (the task the preset was chosen for, the seed given once). Also the dotted-key
//! differences between two config trees that a resumed or recorded run is checked with.

use std::path::Path;

use crate::config::ConfigError;
use crate::run_loop::TrainConfig;
use crate::toml_config::TomlConfig;

/// A config's task, from its TOML tree (every config has a top-level `task`).
pub fn task_of<C: TomlConfig>(cfg: &C) -> String {
    toml::Table::try_from(cfg)
        .ok()
        .and_then(|t| t.get("task").and_then(|v| v.as_str()).map(str::to_string))
        .unwrap_or_default()
}

/// The value at a dotted key of a config's TOML tree (`run.seed`), if there is one.
fn value_at<C: TomlConfig>(cfg: &C, key: &str) -> Option<toml::Value> {
    let mut node = toml::Value::Table(toml::Table::try_from(cfg).ok()?);
    for part in key.split('.') {
        node = node.as_table_mut()?.remove(part)?;
    }
    Some(node)
}

/// The file over the preset, then the seed, then the `--set`s; a task named by the file or
/// by `--set task=...` must be `--task`'s (the preset was chosen for it), and a `--set` may
/// not change the seed `--seed` gave: `--seed 0 --set run.seed=5` used to train seed 5 (and
/// write it where seed 0's run belongs); now it is an error naming both.
pub fn layer<C: TrainConfig>(
    mut cfg: C,
    task: &str,
    file: Option<&Path>,
    seed: Option<u64>,
    sets: &[String],
) -> Result<C, ConfigError> {
    if let Some(f) = file {
        cfg = cfg.merge_file(f)?;
        let file_task = task_of(&cfg);
        if file_task != task {
            return Err(ConfigError::Layer(format!(
                "--config {} sets task = \"{file_task}\" but --task is {task}; the preset, action \
                 repeat and budget follow --task, so make them agree (or drop the file's task line)",
                f.display()
            )));
        }
    }
    if let Some(s) = seed {
        cfg.run_mut().seed = s;
    }
    for s in sets {
        cfg = cfg.set(s)?;
        if let Some(flag) = seed {
            let now = value_at(&cfg, "run.seed");
            if now != Some(toml::Value::Integer(flag as i64)) {
                return Err(ConfigError::Layer(format!(
                    "--set {s} sets run.seed = {} but --seed is {flag}; give the seed once (with \
                     --seed, or with --set run.seed=N and no --seed)",
                    now.map(|v| v.to_string()).unwrap_or_else(|| "?".into())
                )));
            }
        }
        let set_task = task_of(&cfg);
        if set_task != task {
            s2v_envs::make(&set_task).map_err(|source| ConfigError::SetTask {
                assignment: s.clone(),
                source,
            })?;
            return Err(ConfigError::Layer(format!(
                "--set {s} names task {set_task} but --task is {task}; pass --task {set_task} \
                 instead (the preset depends on the task)"
            )));
        }
    }
    Ok(cfg)
}

/// Dotted keys whose values differ between two TOML trees, with both values.
pub fn differences(
    a: &toml::Value,
    b: &toml::Value,
    path: &str,
    out: &mut Vec<(String, String, String)>,
) {
    match (a, b) {
        (toml::Value::Table(x), toml::Value::Table(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            for k in keys {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                match (x.get(k), y.get(k)) {
                    (Some(u), Some(v)) => differences(u, v, &p, out),
                    (u, v) => out.push((
                        p,
                        u.map(|u| u.to_string()).unwrap_or_else(|| "(unset)".into()),
                        v.map(|v| v.to_string()).unwrap_or_else(|| "(unset)".into()),
                    )),
                }
            }
        }
        (x, y) if x != y => out.push((path.to_string(), x.to_string(), y.to_string())),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algos::sac::SacConfig;

    const TASK: &str = "dmc/cartpole-balance";

    fn sets(s: &[&str]) -> Vec<String> {
        s.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn layers_apply_in_order_and_refuse_a_second_seed_or_task() {
        let base = SacConfig::defaults(TASK);
        let cfg = layer(base.clone(), TASK, None, Some(3), &sets(&["sac.gamma=0.5"])).unwrap();
        assert_eq!((cfg.run.seed, cfg.sac.gamma), (3, 0.5));
        // A `--set run.seed` equal to `--seed` is not a conflict.
        assert!(layer(base.clone(), TASK, None, Some(3), &sets(&["run.seed=3"])).is_ok());
        let err = layer(base.clone(), TASK, None, Some(0), &sets(&["run.seed=5"]))
            .unwrap_err()
            .to_string();
        assert!(err.contains("sets run.seed = 5 but --seed is 0"), "{err}");
        let err = layer(
            base.clone(),
            TASK,
            None,
            None,
            &sets(&["task=dmc/cartpole-swingup"]),
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("names task dmc/cartpole-swingup but --task is dmc/cartpole-balance"),
            "{err}"
        );
        let err = layer(base, TASK, None, None, &sets(&["task=dmc/nope"])).unwrap_err();
        assert_eq!(err.to_string(), "--set task=dmc/nope");
        assert!(std::error::Error::source(&err).is_some());
    }

    #[test]
    fn differences_name_each_dotted_key() {
        let a = toml::Value::Table(toml::Table::try_from(SacConfig::defaults(TASK)).unwrap());
        let mut c = SacConfig::defaults(TASK);
        c.sac.gamma = 0.5;
        let b = toml::Value::Table(toml::Table::try_from(c).unwrap());
        let mut out = Vec::new();
        differences(&a, &b, "", &mut out);
        assert_eq!(out, vec![("sac.gamma".into(), "0.95".into(), "0.5".into())]);
    }
}
