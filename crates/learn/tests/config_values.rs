//! Every float of every config is finite and every ranged key in range; errors name the key.

use s2v_learn::algos::aac::AacConfig;
use s2v_learn::algos::dagger::DaggerConfig;
use s2v_learn::algos::drqv2::DrqV2Config;
use s2v_learn::algos::sac::SacConfig;
use s2v_learn::toml_config::TomlConfig;

mod common;

fn spec() -> s2v_envs::TaskSpec {
    s2v_envs::make("dmc/cartpole-balance")
        .unwrap()
        .spec()
        .clone()
}

fn refused<C: TomlConfig>(cfg: &C, assignment: &str, key: &str) {
    let err = match cfg.set(assignment) {
        Ok(_) => panic!("--set {assignment} was accepted"),
        Err(e) => e.to_string(),
    };
    assert!(err.contains(key), "--set {assignment}: {err}");
}

#[test]
fn nan_and_infinite_values_are_refused_naming_the_key() {
    let sac = SacConfig::defaults("dmc/cartpole-balance");
    for (a, k) in [
        ("sac.lr_actor=nan", "sac.lr_actor"),
        ("sac.init_alpha=nan", "sac.init_alpha"),
        ("sac.reward_scale=inf", "sac.reward_scale"),
        ("sac.gamma=-inf", "sac.gamma"),
        ("sac.target_entropy=nan", "sac.target_entropy"),
        ("network.log_std_max=inf", "network.log_std_max"),
        ("run.max_wall_s=nan", "run.max_wall_s"),
    ] {
        refused(&sac, a, k);
    }
    let aac = AacConfig::defaults(&spec());
    for (a, k) in [
        ("sac.lr_critic=nan", "sac.lr_critic"),
        ("sac.reward_scale=inf", "sac.reward_scale"),
        ("log_std_min=-inf", "log_std_min"),
    ] {
        refused(&aac, a, k);
    }
    let dagger = DaggerConfig::defaults(&spec());
    for (a, k) in [
        ("dagger.lr=nan", "dagger.lr"),
        ("dagger.bc_threshold=inf", "dagger.bc_threshold"),
    ] {
        refused(&dagger, a, k);
    }
}

#[test]
fn out_of_range_values_are_refused_naming_the_key() {
    let sac = SacConfig::defaults("dmc/cartpole-balance");
    for (a, k) in [
        ("sac.lr_actor=0", "sac.lr_actor"),
        ("sac.lr_alpha=-1e-3", "sac.lr_alpha"),
        ("sac.init_alpha=-1", "sac.init_alpha"),
        ("sac.reward_scale=-1", "sac.reward_scale"),
        ("sac.tau=1.5", "sac.tau"),
        ("run.total_env_steps=0", "run.total_env_steps"),
    ] {
        refused(&sac, a, k);
    }
    let aac = AacConfig::defaults(&spec());
    refused(&aac, "sac.lr_actor=0", "sac.lr_actor");
    refused(&aac, "run.total_env_steps=0", "run.total_env_steps");
    refused(&aac, "env.pixels.width=0", "env.pixels.width");
    let dagger = DaggerConfig::defaults(&spec());
    refused(&dagger, "dagger.lr=0", "dagger.lr");
    refused(&dagger, "run.total_env_steps=0", "run.total_env_steps");
    // Good values still pass.
    sac.set("sac.lr_actor=1e-3").unwrap();
    dagger.set("dagger.lr=1e-4").unwrap();
}

#[test]
fn files_are_checked_too() {
    let sac = SacConfig::defaults("dmc/cartpole-balance");
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("bad.toml");
    std::fs::write(&file, "[sac]\nreward_scale = inf\n").unwrap();
    let err = sac.merge_file(&file).unwrap_err().to_string();
    assert!(
        err.contains("sac.reward_scale") && err.contains("bad.toml"),
        "{err}"
    );
    let text = sac.to_toml().replace("lr_actor = 0.0003", "lr_actor = nan");
    assert!(text.contains("lr_actor = nan"));
    let err = SacConfig::from_toml(&text, "x/config.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("sac.lr_actor") && err.contains("x/config.toml"),
        "{err}"
    );
    // The sample round-trips.
    SacConfig::from_toml(&sac.to_toml(), "ok").unwrap();
}

/// Every numeric leaf of a config tree (`a.b`, and `a.c[0]` for a numeric array's first entry).
fn numeric_keys(v: &toml::Value, path: &str, out: &mut Vec<String>) {
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let key = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                numeric_keys(v, &key, out);
            }
        }
        toml::Value::Array(a) => {
            if let Some(first) = a.first() {
                numeric_keys(first, &format!("{path}[0]"), out);
            }
        }
        toml::Value::Integer(_) | toml::Value::Float(_) => out.push(path.to_string()),
        _ => {}
    }
}

/// Walks every numeric key of `cfg`: each must have a declared range in the one table
/// (`RANGES`), and an out-of-range value of each ranged key must be refused by `--set`,
/// naming the key.
fn walk_every_key<C: TomlConfig>(name: &str, cfg: &C) -> usize {
    cfg.check()
        .unwrap_or_else(|e| panic!("{name}: defaults refused: {e}"));
    let mut keys = Vec::new();
    numeric_keys(
        &toml::Value::Table(toml::Table::try_from(cfg).unwrap()),
        "",
        &mut keys,
    );
    let mut refused_count = 0;
    for key in &keys {
        let range = s2v_learn::toml_config::range_of(key).unwrap_or_else(|| {
            panic!("{name}: key {key} has no range in toml_config::RANGES (declare one, or Any)")
        });
        let Some(bad) = range.violation() else {
            continue;
        };
        // An array entry is set through its array.
        let assignment = match key.strip_suffix("[0]") {
            Some(array) => format!("{array}=[{bad}]"),
            None => format!("{key}={bad}"),
        };
        let shown = key.strip_suffix("[0]").unwrap_or(key);
        refused(cfg, &assignment, shown);
        refused_count += 1;
    }
    refused_count
}

#[test]
fn every_key_of_every_method_config_has_a_range_and_out_of_range_values_are_refused() {
    let spec = spec();
    let mut sac = SacConfig::defaults("dmc/cartpole-balance");
    sac.sac.target_entropy = Some(-1.0);
    let dagger = DaggerConfig::defaults(&spec);
    let aac = AacConfig::defaults(&spec);
    let drqv2 = DrqV2Config::defaults(&spec);
    let pick = s2v_envs::make("maniskill/pick-cube-v1")
        .unwrap()
        .spec()
        .clone();
    let mut ppo = ppo_config(&pick.id);
    // The optional keys too.
    ppo.ppo.target_kl = Some(0.02);
    ppo.ppo.anneal_env_steps = Some(ppo.run.total_env_steps);
    ppo.env.time_limit = Some(50);
    ppo.env.goal_max_height = Some(0.3);
    ppo.env.grasp_min_force = Some(0.5);
    let counts = [
        walk_every_key("sac", &sac),
        walk_every_key("dagger", &dagger),
        walk_every_key("aac", &aac),
        walk_every_key("ppo", &ppo),
        walk_every_key("drqv2", &drqv2),
    ];
    // Not vacuous: each config has ranged keys, and the two bugs of issue 28/32 are among them.
    assert!(counts.iter().all(|&n| n >= 10), "{counts:?}");
    refused(&aac, "sac.actor_update_every=0", "sac.actor_update_every");
    refused(&aac, "sac.target_update_every=0", "sac.target_update_every");
    refused(&sac, "network.actor.hidden=[0]", "network.actor.hidden");
    refused(
        &ppo,
        "ppo.network.critic.hidden=[64, 0]",
        "ppo.network.critic.hidden",
    );
    refused(&dagger, "student.head.hidden=[0]", "student.head.hidden");
    refused(&drqv2, "drq.n_step=0", "drq.n_step");
    refused(&drqv2, "actor.state_input=true", "actor.state_input");
}

/// A PPO config on `task` with every field set (the presets live in s2v-exp).
fn ppo_config(task: &str) -> s2v_learn::algos::ppo::PpoConfig {
    let mut cfg = common::reach::toy_config(SacConfig::defaults(task).run.total_env_steps);
    cfg.task = task.into();
    cfg
}

#[test]
fn sac_init_alpha_zero_is_refused_with_autotune_and_allowed_without() {
    let sac = SacConfig::defaults("dmc/cartpole-balance");
    assert!(sac.sac.autotune);
    refused(&sac, "sac.init_alpha=0", "sac.init_alpha");
    let aac = AacConfig::defaults(&spec());
    refused(&aac, "sac.init_alpha=0.0", "sac.init_alpha");
    let off = sac.set("sac.autotune=false").unwrap();
    off.set("sac.init_alpha=0").unwrap();
}

#[test]
fn an_integer_too_large_for_toml_is_out_of_range_not_a_string() {
    let sac = SacConfig::defaults("dmc/cartpole-balance");
    let err = sac
        .set("run.total_env_steps=99999999999999999999")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("out of range") && err.contains("9223372036854775807"),
        "{err}"
    );
    assert!(!err.contains("invalid type"), "{err}");
    // A string-valued key still takes plain words.
    sac.set("run.device=cpu").unwrap();
}

#[test]
fn ppo_anneal_horizon_must_cover_the_budget_and_needs_anneal_lr() {
    let mut ppo = ppo_config("dmc/cartpole-balance");
    let total = ppo.run.total_env_steps;
    ppo.check().unwrap();
    refused(
        &ppo,
        &format!("ppo.anneal_env_steps={}", total - 1),
        "ppo.anneal_env_steps",
    );
    ppo.set(&format!("ppo.anneal_env_steps={total}")).unwrap();
    ppo.ppo.anneal_lr = false;
    refused(
        &ppo,
        &format!("ppo.anneal_env_steps={total}"),
        "ppo.anneal_env_steps",
    );
}
