//! Every config file shipped in `configs/` resolves over its task's preset and validates, so
//! the commands in `docs/benchmarks.md` keep working as the config types change.

use std::path::{Path, PathBuf};

use s2v_exp::presets::{aac_preset, dagger_preset, sac_preset};
use s2v_learn::toml_config::TomlConfig;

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

#[test]
fn every_shipped_config_resolves_over_its_preset() {
    let files = shipped_configs();
    assert!(
        files.len() >= 3,
        "expected the CPU benchmark configs, found {files:?}"
    );
    for path in files {
        let table: toml::Table = toml::from_str(&std::fs::read_to_string(&path).unwrap())
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let task = table["task"]
            .as_str()
            .unwrap_or_else(|| panic!("{}: no task", path.display()));
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        let spec = s2v_envs::make(task).unwrap().spec().clone();
        let steps = if name.ends_with("-sac") {
            let c = sac_preset(task).unwrap().merge_file(&path).unwrap();
            c.run.total_env_steps
        } else if name.ends_with("-dagger") {
            let c = dagger_preset(&spec).unwrap().merge_file(&path).unwrap();
            c.run.total_env_steps
        } else if name.ends_with("-aac") {
            let c = aac_preset(&spec).unwrap().merge_file(&path).unwrap();
            c.run.total_env_steps
        } else {
            panic!("{name}: the file name must end in -sac, -dagger or -aac");
        };
        assert!(steps > 0, "{name}");
    }
}
