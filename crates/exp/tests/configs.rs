//! Every config file shipped in `configs/` resolves over its task's preset and validates, so
//! the commands in `docs/benchmarks.md` keep working as the config types change.

use std::path::{Path, PathBuf};

use s2v_exp::cpu_presets::cpu_sets;
use s2v_exp::presets::{aac_preset, dagger_preset, drqv2_preset, sac_preset};
use s2v_exp::runs::Method;
use s2v_learn::layering::layer;
use s2v_learn::run_loop::TrainConfig;

fn shipped_configs() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let mut out = Vec::new();
    let mut stack = vec![root];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "toml") {
                out.push(path);
            }
        }
    }
    out.sort();
    out
}

/// The file's config and, for a DMC file, the CPU preset's (`s2v_exp::cpu_presets`) over the
/// same method preset, each as a TOML tree.
fn file_and_cpu_preset<C: TrainConfig>(
    preset: C,
    path: &Path,
    method: Method,
    task: &str,
) -> (toml::Value, Option<toml::Value>) {
    let tree = |c: &C| toml::Value::Table(toml::Table::try_from(c).unwrap());
    let from_file = layer(preset.clone(), task, Some(path), None, &[])
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let from_sets = task.starts_with("dmc/").then(|| {
        let sets = cpu_sets(method, task).unwrap();
        tree(&layer(preset, task, None, None, &sets).unwrap())
    });
    (tree(&from_file), from_sets)
}

#[test]
fn every_shipped_config_resolves_over_its_preset_and_dmc_ones_are_the_cpu_presets() {
    let files = shipped_configs();
    assert!(
        files.len() >= 3,
        "expected the CPU benchmark configs, found {files:?}"
    );
    let mut dmc = 0;
    for path in files {
        let table: toml::Table = toml::from_str(&std::fs::read_to_string(&path).unwrap())
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let task = table["task"]
            .as_str()
            .unwrap_or_else(|| panic!("{}: no task", path.display()));
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        let spec = s2v_envs::make(task).unwrap().spec().clone();
        let method = Method::parse(name.rsplit('-').next().unwrap()).unwrap_or_else(|| {
            panic!("{name}: the file name must end in -<method> (sac, dagger, aac, drqv2)")
        });
        let (file, cpu) = match method {
            Method::Sac => file_and_cpu_preset(sac_preset(task).unwrap(), &path, method, task),
            Method::Dagger => {
                file_and_cpu_preset(dagger_preset(&spec).unwrap(), &path, method, task)
            }
            Method::Aac => file_and_cpu_preset(aac_preset(&spec).unwrap(), &path, method, task),
            Method::Drqv2 => file_and_cpu_preset(drqv2_preset(&spec).unwrap(), &path, method, task),
            Method::Ppo => panic!("{name}: no PPO configs are shipped"),
        };
        let steps = file["run"]["total_env_steps"].as_integer().unwrap();
        assert!(steps > 0, "{name}");
        if let Some(cpu) = cpu {
            assert_eq!(
                file,
                cpu,
                "{}: the file and s2v_exp::cpu_presets disagree; change both",
                path.display()
            );
            dmc += 1;
        }
    }
    assert!(dmc >= 4, "expected the four DMC CPU presets, checked {dmc}");
}
