//! PPO's pieces against hand-computed cases (GAE with a truncation and a termination, the
//! clipped surrogate, the value loss), exact save/restore of the normalisers and of the whole
//! agent, and a short learning run on a toy reaching task.

use std::collections::HashMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use s2v_envs::VecEnv;
use s2v_learn::algos::ppo::PpoConfig;
use s2v_learn::algos::ppo::{
    clipped_policy_loss, gae, value_loss, BootstrapAtDone, PpoAgent, PpoStats, Rollout,
    RolloutBuilder, RunningMeanStd,
};
use tch::{Device, Kind, Tensor};

mod common;
use common::reach::{reach_factory, shape, toy_config, toy_params, train};

fn t2(rows: &[[f32; 2]]) -> Tensor {
    let flat: Vec<f32> = rows.iter().flatten().copied().collect();
    Tensor::from_slice(&flat).reshape([rows.len() as i64, 2])
}

fn values_of(t: &Tensor) -> Vec<f32> {
    Vec::<f32>::try_from(t.flatten(0, -1)).unwrap()
}

fn assert_close(got: &[f32], want: &[f32], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() < 1e-5,
            "{what}[{i}]: got {g}, want {w} (all: {got:?})"
        );
    }
}

/// T = 3 steps of N = 2 envs (columns), gamma 0.5, lambda 0.5 (so γλ = 0.25).
///
/// env 0: r = [1, 1, 1], V = [1, 2, 3]; step 1 is *truncated* with V(final obs) = 4; the
///        last value (after step 2) is 2.
///   next values = [V1 = 2, V(final) = 4, last = 2]
///   δ0 = 1 + 0.5·2 − 1 = 1,  δ1 = 1 + 0.5·4 − 2 = 1,  δ2 = 1 + 0.5·2 − 3 = −1
///   A2 = −1;  A1 = δ1 = 1 (cut at the episode end);  A0 = 1 + 0.25·1 = 1.25
///   returns = A + V = [2.25, 3, 2]
/// env 1: r = [0, 2, 1], V = [1, 1, 1]; step 1 is *terminated* (its final value 10 must be
///        ignored); the last value is 4.
///   δ0 = 0 + 0.5·1 − 1 = −0.5,  δ1 = 2 − 1 = 1 (no bootstrap),  δ2 = 1 + 0.5·4 − 1 = 2
///   A2 = 2;  A1 = 1 (cut);  A0 = −0.5 + 0.25·1 = −0.25
///   returns = [0.75, 2, 3]
fn hand_rollout() -> Rollout {
    Rollout {
        obs: Tensor::zeros([3, 2, 1], (Kind::Float, Device::Cpu)),
        actions: Tensor::zeros([3, 2, 1], (Kind::Float, Device::Cpu)),
        log_probs: Tensor::zeros([3, 2], (Kind::Float, Device::Cpu)),
        values: t2(&[[1.0, 1.0], [2.0, 1.0], [3.0, 1.0]]),
        rewards: t2(&[[1.0, 0.0], [1.0, 2.0], [1.0, 1.0]]),
        terminated: t2(&[[0.0, 0.0], [0.0, 1.0], [0.0, 0.0]]),
        truncated: t2(&[[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]),
        final_values: t2(&[[0.0, 0.0], [4.0, 10.0], [0.0, 0.0]]),
        last_values: Tensor::from_slice(&[2.0f32, 4.0]),
    }
}

const WANT_ADV: [f32; 6] = [1.25, -0.25, 1.0, 1.0, -1.0, 2.0];
const WANT_RET: [f32; 6] = [2.25, 0.75, 3.0, 2.0, 2.0, 3.0];

#[test]
fn gae_matches_a_hand_computed_case_with_truncation_and_termination() {
    let r = hand_rollout();
    // The pure function, with next values written out by hand.
    let next_values = t2(&[[2.0, 1.0], [4.0, 10.0], [2.0, 4.0]]);
    let dones = t2(&[[0.0, 0.0], [1.0, 1.0], [0.0, 0.0]]);
    let (adv, ret) = gae(
        &r.rewards,
        &r.values,
        &next_values,
        &r.terminated,
        &dones,
        0.5,
        0.5,
    );
    assert_eq!(adv.size(), vec![3, 2]);
    assert_close(&values_of(&adv), &WANT_ADV, "advantages");
    assert_close(&values_of(&ret), &WANT_RET, "returns");

    // The rollout assembles the same next values from values / final values / last values.
    assert_close(
        &values_of(&r.next_values()),
        &values_of(&next_values),
        "next values",
    );
    let (adv2, ret2) = r.advantages(0.5, 0.5, BootstrapAtDone::Truncated);
    assert_close(&values_of(&adv2), &WANT_ADV, "rollout advantages");
    assert_close(&values_of(&ret2), &WANT_RET, "rollout returns");
}

/// The same rollout with `bootstrap_at_done = "always"` (ManiSkill3's PPO): env 1's
/// terminated step 1 now bootstraps from its final value 10; env 0 is unchanged.
///   δ1 = 2 + 0.5·10 − 1 = 6;  A1 = 6 (still cut: the next row is a new episode)
///   A0 = −0.5 + 0.25·6 = 1;  A2 = 2;  returns = [2, 7, 3]
#[test]
fn gae_bootstraps_terminated_episodes_when_asked() {
    let r = hand_rollout();
    let (adv, ret) = r.advantages(0.5, 0.5, BootstrapAtDone::Always);
    assert_close(
        &values_of(&adv),
        &[1.25, 1.0, 1.0, 6.0, -1.0, 2.0],
        "advantages (always)",
    );
    assert_close(
        &values_of(&ret),
        &[2.25, 2.0, 3.0, 7.0, 2.0, 3.0],
        "returns (always)",
    );
}

/// Six samples, clip 0.2, old log-probs 0 (so the ratio is exp(new_logp)):
///
/// | ratio | A  | −A·r | −A·clip(r) | max (taken) |
/// |  1.1  | +1 | −1.1 |   −1.1     | −1.1 (inside the range)        |
/// |  1.5  | +1 | −1.5 |   −1.2     | −1.2 (clipped: no gain past 1.2) |
/// |  0.5  | +1 | −0.5 |   −0.8     | −0.5 (unclipped: pessimistic)  |
/// |  1.5  | −2 | +3.0 |   +2.4     | +3.0 (unclipped: pessimistic)  |
/// |  0.5  | −2 | +1.0 |   +1.6     | +1.6 (clipped)                 |
/// |  0.9  | −2 | +1.8 |   +1.8     | +1.8 (inside)                  |
/// mean = (−1.1 − 1.2 − 0.5 + 3.0 + 1.6 + 1.8) / 6 = 0.6.
/// d loss / d new_logp_i = −A_i r_i / 6 where the unclipped term is taken, 0 where clipped.
#[test]
fn clipped_surrogate_on_a_constructed_batch() {
    let ratios = [1.1f64, 1.5, 0.5, 1.5, 0.5, 0.9];
    let adv = Tensor::from_slice(&[1.0f32, 1.0, 1.0, -2.0, -2.0, -2.0]);
    let logp: Vec<f32> = ratios.iter().map(|r| r.ln() as f32).collect();
    let new_logp = Tensor::from_slice(&logp).set_requires_grad(true);
    let old_logp = Tensor::zeros([6], (Kind::Float, Device::Cpu));
    let loss = clipped_policy_loss(&new_logp, &old_logp, &adv, 0.2);
    assert!((loss.double_value(&[]) - 0.6).abs() < 1e-6, "loss {loss}");
    loss.backward();
    let grad = values_of(&new_logp.grad());
    let want = [-1.1 / 6.0, 0.0, -0.5 / 6.0, 3.0 / 6.0, 0.0, 1.8 / 6.0];
    assert_close(&grad, &want, "gradient");
}

/// new V = [1, 3], old V = [2, 2], returns 0, clip 0.5.
/// Unclipped: 0.5 · mean(1, 9) = 2.5. Clipped values: 2 + clip(−1) = 1.5, 2 + clip(1) = 2.5,
/// squared 2.25 and 6.25; elementwise max with (1, 9) = (2.25, 9); 0.5 · mean = 2.8125.
#[test]
fn value_loss_unclipped_and_clipped() {
    let new_v = Tensor::from_slice(&[1.0f32, 3.0]);
    let old_v = Tensor::from_slice(&[2.0f32, 2.0]);
    let ret = Tensor::from_slice(&[0.0f32, 0.0]);
    let plain = value_loss(&new_v, &old_v, &ret, 0.5, false).double_value(&[]);
    let clipped = value_loss(&new_v, &old_v, &ret, 0.5, true).double_value(&[]);
    assert!((plain - 2.5).abs() < 1e-6, "unclipped {plain}");
    assert!((clipped - 2.8125).abs() < 1e-6, "clipped {clipped}");
}

#[test]
fn running_mean_std_merges_batches_like_the_whole_data() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let data: Vec<f64> = (0..3 * 500)
        .map(|i| rng.gen_range(-1.0..1.0) * (1 + i % 3) as f64 + (i % 3) as f64 * 5.0)
        .collect();
    let mut rms = RunningMeanStd::new(3);
    for chunk in data.chunks(3 * 37) {
        rms.update(chunk);
    }
    // Merging 14 batches equals one update with all the data (both include the prior:
    // count 1e-4 at mean 0, var 1) ...
    let mut once = RunningMeanStd::new(3);
    once.update(&data);
    for d in 0..3 {
        assert!((rms.mean[d] - once.mean[d]).abs() < 1e-12, "mean[{d}]");
        assert!((rms.var[d] - once.var[d]).abs() < 1e-12, "var[{d}]");
    }
    // ... and both are the plain mean and population variance (up to the prior's 2e-7 share).
    for d in 0..3 {
        let col: Vec<f64> = data.iter().skip(d).step_by(3).copied().collect();
        let mean = col.iter().sum::<f64>() / col.len() as f64;
        let var = col.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / col.len() as f64;
        assert!(
            (rms.mean[d] - mean).abs() < 1e-5,
            "mean[{d}] {} vs {mean}",
            rms.mean[d]
        );
        assert!(
            (rms.var[d] / var - 1.0).abs() < 1e-4,
            "var[{d}] {} vs {var}",
            rms.var[d]
        );
    }
    assert!((rms.count - 500.0).abs() < 1e-3);
}

// ---------------------------------------------------------------------------------------
// A toy task: reach a goal on a line
// ---------------------------------------------------------------------------------------

/// Mean return of the deterministic policy over 32 fixed episodes.
fn evaluate(agent: &PpoAgent) -> f64 {
    let make = reach_factory();
    let mut total = 0.0;
    for e in 0..32u64 {
        let mut env = make(0).unwrap();
        let mut ts = env.reset(10_000 + e).unwrap();
        loop {
            let s: Vec<f32> = ts.obs.state.iter().map(|&x| x as f32).collect();
            let a = agent.deterministic(&Tensor::from_slice(&s).reshape([1, 2]));
            let a = Vec::<f64>::try_from(a.to_kind(Kind::Double).flatten(0, -1)).unwrap();
            ts = env.step(&a).unwrap();
            total += ts.reward;
            if ts.done() {
                break;
            }
        }
    }
    total / 32.0
}

/// The agent API without the run loop (act, step, record; every `rollout_steps` steps close
/// the rollout and update), for the save/restore checks below.
fn train_directly(agent: &mut PpoAgent, iterations: usize, seed: u64) -> Vec<PpoStats> {
    let p = agent.cfg.clone();
    let mut envs = VecEnv::new(reach_factory(), p.num_envs, 1, seed).unwrap();
    let mut step = envs.reset().unwrap();
    let states = |s: &[f32]| Tensor::from_slice(s).reshape([p.num_envs as i64, 2]);
    let mut stats = Vec::new();
    for it in 0..iterations {
        agent.anneal_lr(it as f64 / iterations as f64);
        let mut rollout = RolloutBuilder::default();
        for _ in 0..p.rollout_steps {
            let act = agent.act(&states(&step.states));
            step = envs.step(&act.env_action).unwrap();
            agent.record(&mut rollout, &act, &step);
        }
        let rollout = agent.finish(rollout, &states(&step.states));
        stats.push(agent.update(&rollout));
    }
    stats
}

#[test]
fn ppo_learns_to_reach_on_a_toy_task() {
    tch::set_num_threads(1);
    tch::manual_seed(0);
    let fresh = PpoAgent::new(&shape(), &toy_params(), 0, Device::Cpu);
    let before = evaluate(&fresh);
    // 40 rollouts of 16 envs x 32 steps.
    let dir = tempfile::tempdir().unwrap();
    let (summary, agent) = train(toy_config(40 * 16 * 32), dir.path());
    let after = evaluate(&agent);
    let (rows, _) = s2v_learn::record::read_metrics(dir.path()).unwrap();
    eprintln!(
        "return {before:.2} -> {after:.2}; {} updates",
        summary.updates
    );
    assert!(
        rows.iter()
            .all(|r| r.policy_loss.is_some_and(f64::is_finite)
                && r.value_loss.is_some_and(f64::is_finite)),
        "non-finite losses"
    );
    // Standing still (the initial mean is ≈ 0) returns about −13, moving straight to the goal
    // about −1.5. A broken update (wrong sign, no bootstrap cut, no learning) stays far below.
    assert!(before < -8.0, "initial policy already good: {before}");
    assert!(
        after > before + 8.0 && after > -4.0,
        "PPO did not learn: {before:.2} -> {after:.2}"
    );
}

type Snapshot = HashMap<String, Tensor>;

fn snapshot(agent: &PpoAgent) -> Snapshot {
    agent
        .state_tensors()
        .into_iter()
        .map(|(n, t)| (n, t.detach().copy()))
        .collect()
}

fn restore(agent: &mut PpoAgent, snap: &Snapshot) {
    agent
        .load_state(&|name: &str, shape: &[i64]| {
            let t = snap.get(name).ok_or(format!("missing {name}"))?;
            if t.size() != shape {
                return Err(format!("{name}: shape {:?} vs {shape:?}", t.size()));
            }
            Ok(t.shallow_clone())
        })
        .unwrap();
}

#[test]
fn normaliser_statistics_restore_exactly_through_a_safetensors_file() {
    tch::set_num_threads(1);
    tch::manual_seed(1);
    let mut agent = PpoAgent::new(&shape(), &toy_params(), 7, Device::Cpu);
    train_directly(&mut agent, 2, 3);
    let rms = agent.obs_rms.clone().unwrap();
    assert!(rms.count > 100.0, "statistics were not updated");

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ppo.safetensors");
    Tensor::write_safetensors(&agent.state_tensors(), &path).unwrap();
    let loaded: Snapshot = Tensor::read_safetensors(&path)
        .unwrap()
        .into_iter()
        .collect();
    let mut fresh = PpoAgent::new(&shape(), &toy_params(), 99, Device::Cpu);
    assert_ne!(fresh.obs_rms.as_ref().unwrap(), &rms);
    restore(&mut fresh, &loaded);
    assert_eq!(fresh.obs_rms.as_ref().unwrap(), &rms, "f64 stats not exact");
    assert_eq!(
        fresh.reward_scaler, agent.reward_scaler,
        "reward stats not exact"
    );

    // Bit-identical normalised observations and teacher actions, including out-of-range
    // states that hit the ±10 clip.
    let probe = Tensor::from_slice(&[0.3f32, -0.7, 1e3, -1e3, -0.01, 0.99]).reshape([3, 2]);
    let a = values_of(&agent.normalize_obs(&probe));
    let b = values_of(&fresh.normalize_obs(&probe));
    assert_eq!(
        a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        b.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
    assert!(
        a.contains(&10.0) && a.contains(&-10.0),
        "clip not hit: {a:?}"
    );
    let da = values_of(&agent.deterministic(&probe));
    let db = values_of(&fresh.deterministic(&probe));
    assert_eq!(da, db);
}

#[test]
fn a_restored_agent_updates_exactly_like_the_original() {
    tch::set_num_threads(1);
    tch::manual_seed(2);
    let mut agent = PpoAgent::new(&shape(), &toy_params(), 5, Device::Cpu);
    train_directly(&mut agent, 3, 4);
    // One more rollout, collected once, then updated by the original and by a copy restored
    // from a snapshot taken before the update (a fresh agent built from another seed).
    let mut envs = VecEnv::new(reach_factory(), 16, 1, 9).unwrap();
    let step0 = envs.reset().unwrap();
    let mut rb = RolloutBuilder::default();
    let mut step = step0;
    for _ in 0..32 {
        let s = Tensor::from_slice(&step.states).reshape([16, 2]);
        let act = agent.act(&s);
        step = envs.step(&act.env_action).unwrap();
        agent.record(&mut rb, &act, &step);
    }
    let rollout = agent.finish(rb, &Tensor::from_slice(&step.states).reshape([16, 2]));
    let snap = snapshot(&agent);
    let mut copy = PpoAgent::new(&shape(), &toy_params(), 77, Device::Cpu);
    restore(&mut copy, &snap);
    let a = agent.update(&rollout);
    let b = copy.update(&rollout);
    assert_eq!(a, b, "update statistics differ after a restore");
    let after_a = snapshot(&agent);
    let after_b = snapshot(&copy);
    for (name, t) in &after_a {
        let u = &after_b[name];
        assert!(t.equal(u), "{name} differs after the update");
    }
}

/// `ppo.bootstrap_at_done` round-trips through the TOML a run records, an old config without
/// the key reads as `truncated`, and a value outside the two choices is refused by name.
#[test]
fn bootstrap_at_done_is_a_checked_config_choice() {
    use s2v_learn::toml_config::TomlConfig;
    let mut cfg = toy_config(1024);
    cfg.ppo.bootstrap_at_done = BootstrapAtDone::Always;
    let text = cfg.to_toml();
    assert!(text.contains("bootstrap_at_done = \"always\""), "{text}");
    assert_eq!(PpoConfig::from_toml(&text, "t.toml").unwrap(), cfg);

    let old = text.replace("bootstrap_at_done = \"always\"\n", "");
    assert_ne!(old, text);
    let read = PpoConfig::from_toml(&old, "old.toml").unwrap();
    assert_eq!(read.ppo.bootstrap_at_done, BootstrapAtDone::Truncated);

    let bad = text.replace("\"always\"", "\"sometimes\"");
    let err = PpoConfig::from_toml(&bad, "bad.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("bad.toml") && err.contains("sometimes") && err.contains("always"),
        "{err}"
    );
}

/// `--set env.control_mode=...` reaches the optional key (absent from the serialised preset),
/// is refused off ManiSkill and for a mode that does not exist, and only in its own section.
#[test]
fn control_mode_can_be_set_from_the_command_line() {
    use s2v_envs::ControlMode;
    use s2v_learn::toml_config::TomlConfig;
    let toy = toy_config(1024);
    let err = toy
        .set("env.control_mode=pd_joint_delta_pos")
        .unwrap_err()
        .to_string();
    assert!(err.contains("ManiSkill option"), "{err}");
    let mut pick = toy.clone();
    pick.task = "maniskill/pick-cube-v1".into();
    let set = pick.set("env.control_mode=pd_joint_delta_pos").unwrap();
    assert_eq!(set.env.control_mode, Some(ControlMode::PdJointDeltaPos));
    let err = pick
        .set("env.control_mode=pd_joint_speed")
        .unwrap_err()
        .to_string();
    assert!(err.contains("pd_joint_speed"), "{err}");
    let err = pick
        .set("run.control_mode=pd_joint_delta_pos")
        .unwrap_err()
        .to_string();
    assert!(err.contains("control_mode"), "{err}");
}

/// The pick-cube env options of a PPO run (`env.goal_max_height`, `env.grasp_min_force`):
/// settable from the command line, refused on other tasks and out of range, naming the key.
#[test]
fn pick_cube_env_options_are_checked() {
    use s2v_learn::toml_config::TomlConfig;
    let mut pick = toy_config(1024);
    pick.task = "maniskill/pick-cube-v1".into();
    let set = pick
        .set("env.goal_max_height=0.3")
        .and_then(|c| c.set("env.grasp_min_force=0.5"))
        .unwrap();
    assert_eq!(
        (set.env.goal_max_height, set.env.grasp_min_force),
        (Some(0.3), Some(0.5))
    );
    for bad in [
        "env.goal_max_height=0",
        "env.goal_max_height=0.9",
        "env.grasp_min_force=-1",
        "env.grasp_min_force=100",
    ] {
        let key = bad.split('=').next().unwrap();
        let err = pick.set(bad).unwrap_err().to_string();
        assert!(err.contains(key), "{bad}: {err}");
    }
    let mut stack = pick.clone();
    stack.task = "maniskill/stack-cube-v1".into();
    for a in ["env.goal_max_height=0.3", "env.grasp_min_force=0.5"] {
        let err = stack.set(a).unwrap_err().to_string();
        assert!(err.contains("pick-cube option"), "{a}: {err}");
    }
}
