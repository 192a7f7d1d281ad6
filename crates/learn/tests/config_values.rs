//! Every float of every config is finite and every ranged key in range; errors name the key.

use s2v_learn::aac::AacConfig;
use s2v_learn::config::SacConfig;
use s2v_learn::dagger::DaggerConfig;
use s2v_learn::toml_config::TomlConfig;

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
