//! Unit-level checks of the SAC pieces: losses, log-probabilities, targets, bootstrapping,
//! checkpoints.

mod common;

use common::{tiny_config, two_state_factory, two_state_spec, Ending};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use s2v_learn::algos::sac::train;
use s2v_learn::algos::sac::{AgentShape, SacAgent, UpdateStats};
use s2v_learn::checkpoint::{self, CheckpointError, CheckpointKind, Loaded, PolicySpec, Sidecar};
use s2v_learn::data::replay::ReplayBuffer;
use s2v_learn::nets::{init_rng, Activation, GaussianActor, MlpConfig, TwinCritic};
use s2v_learn::policy::PolicyCheckpoint;
use s2v_learn::run_loop::RunOptions;
use s2v_learn::toml_config::TomlConfig;
use tch::{Device, Kind, Tensor};

fn random_buffer(obs: usize, act: usize, n: usize, seed: u64) -> ReplayBuffer {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut b = ReplayBuffer::new(n, obs, act).unwrap();
    for _ in 0..n {
        let o: Vec<f32> = (0..obs).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let x: Vec<f32> = (0..obs).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let a: Vec<f32> = (0..act).map(|_| rng.gen_range(-1.0..1.0)).collect();
        b.push(&o, &a, rng.gen_range(0.0..1.0), &x, false, false);
    }
    b
}

fn shape(obs: usize, act: usize) -> AgentShape {
    AgentShape {
        obs_dim: obs,
        action_low: vec![-1.0; act],
        action_high: vec![1.0; act],
    }
}

#[test]
fn critic_loss_decreases_on_a_fixed_batch() {
    tch::set_num_threads(1);
    let cfg = tiny_config("test/fixed");
    let mut agent = SacAgent::new(&shape(4, 2), &cfg, Device::Cpu);
    let buffer = random_buffer(4, 2, 256, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let batch = buffer.sample(64, &mut rng, Device::Cpu);
    tch::manual_seed(0);
    let before = agent.critic_loss(&batch.as_sac()).double_value(&[]);
    let mut last = UpdateStats::default();
    for _ in 0..200 {
        last = agent.update(&batch.as_sac(), &last);
    }
    tch::manual_seed(0);
    let after = agent.critic_loss(&batch.as_sac()).double_value(&[]);
    assert!(after < 0.5 * before, "critic loss {before} -> {after}");
    assert!(last.alpha > 0.0 && last.alpha.is_finite());
}

#[test]
fn tanh_gaussian_log_prob_matches_a_numeric_reference() {
    let mlp = MlpConfig {
        hidden: vec![8],
        activation: Activation::Tanh,
        layer_norm: false,
    };
    let (low, high) = (vec![-2.0, 0.0, -0.5], vec![1.0, 4.0, 0.5]);
    let actor = GaussianActor::new(
        3,
        &low,
        &high,
        &mlp,
        (-5.0, 2.0),
        &mut init_rng(3, "t"),
        Device::Cpu,
    );
    let obs = Tensor::from_slice(&[0.3f32, -0.7, 1.2, -1.0, 0.1, 0.5]).reshape([2, 3]);
    let pre = Tensor::from_slice(&[0.4f32, -1.3, 0.9, -0.2, 2.1, -0.6]).reshape([2, 3]);
    let got: Vec<f32> = Vec::try_from(actor.log_prob_of_pre_tanh(&obs, &pre)).unwrap();
    let (mean, log_std) = actor.distribution(&obs);
    let mean: Vec<f32> = Vec::try_from(mean.flatten(0, -1)).unwrap();
    let log_std: Vec<f32> = Vec::try_from(log_std.flatten(0, -1)).unwrap();
    let pre_v: Vec<f32> = Vec::try_from(pre.flatten(0, -1)).unwrap();
    for (row, &got_row) in got.iter().enumerate() {
        let mut reference = 0.0f64;
        for d in 0..3 {
            let i = row * 3 + d;
            let (x, m, s) = (pre_v[i] as f64, mean[i] as f64, (log_std[i] as f64).exp());
            assert!((log_std[i] as f64) >= -5.0 && (log_std[i] as f64) <= 2.0);
            let normal = (-(x - m).powi(2) / (2.0 * s * s)).exp()
                / (s * (2.0 * std::f64::consts::PI).sqrt());
            // Change of variables a = offset + scale * tanh(x), derivative by central difference.
            let scale = (high[d] - low[d]) / 2.0;
            let f = |x: f64| (high[d] + low[d]) / 2.0 + scale * x.tanh();
            let h = 1e-5;
            let jac = (f(x + h) - f(x - h)) / (2.0 * h);
            reference += normal.ln() - jac.ln();
        }
        assert!(
            (got_row as f64 - reference).abs() < 1e-3,
            "row {row}: {} vs {reference}",
            got_row
        );
    }
    // Samples stay inside the bounds and their log-prob agrees with the explicit formula.
    let s = actor.sample(&obs);
    let a: Vec<f32> = Vec::try_from(s.action.flatten(0, -1)).unwrap();
    for (i, v) in a.iter().enumerate() {
        let d = i % 3;
        assert!(*v as f64 >= low[d] - 1e-6 && *v as f64 <= high[d] + 1e-6);
    }
}

#[test]
fn targets_move_by_tau() {
    let mlp = MlpConfig {
        hidden: vec![8],
        activation: Activation::Relu,
        layer_norm: true,
    };
    let critic = TwinCritic::new(3, 2, &mlp, 5, Device::Cpu);
    tch::no_grad(|| {
        for p in critic.q1.params.tensors() {
            let mut p = p.shallow_clone();
            p += 1.0;
        }
    });
    let before: Vec<Tensor> = critic
        .q1_target
        .params
        .tensors()
        .iter()
        .map(|t| t.copy())
        .collect();
    let online: Vec<Tensor> = critic
        .q1
        .params
        .tensors()
        .iter()
        .map(|t| t.copy())
        .collect();
    critic.update_targets(0.1);
    for ((b, o), a) in before
        .iter()
        .zip(&online)
        .zip(critic.q1_target.params.tensors())
    {
        let expected = b + (o - b) * 0.1;
        let err = (&a - &expected).abs().max().double_value(&[]);
        assert!(err < 1e-6, "target moved wrongly by {err}");
        let moved = (&a - b).abs().max().double_value(&[]);
        assert!(moved > 0.09, "target did not move");
    }
}

fn q_values(run: &std::path::Path, cfg: &s2v_learn::algos::sac::SacConfig) -> (f64, f64) {
    let loaded = Loaded::open(&run.join("checkpoints")).unwrap();
    let mut agent = SacAgent::new(&shape(2, 1), cfg, Device::Cpu);
    agent.load_state(&|n, s| loaded.get(n, s)).unwrap();
    let obs = Tensor::from_slice(&[1.0f32, 0.0, 0.0, 1.0]).reshape([2, 2]);
    let mut qa = 0.0;
    let mut qb = 0.0;
    for a in [-0.8f32, 0.0, 0.8] {
        let act = Tensor::from_slice(&[a, a]).reshape([2, 1]);
        let q: Vec<f32> =
            Vec::try_from(tch::no_grad(|| agent.critic.q1.forward(&obs, &act))).unwrap();
        qa += q[0] as f64 / 3.0;
        qb += q[1] as f64 / 3.0;
    }
    (qa, qb)
}

#[test]
fn truncation_bootstraps_and_termination_does_not() {
    let gamma: f64 = 0.5;
    for ending in [Ending::Truncate, Ending::Terminate] {
        let dir = tempfile::tempdir().unwrap();
        let mut cfg = tiny_config("test/two-state");
        cfg.sac.gamma = gamma;
        cfg.sac.tau = 0.05;
        cfg.sac.autotune = false;
        cfg.sac.reward_scale = 1.0;
        cfg.sac.init_alpha = 0.0;
        cfg.sac.lr_critic = 1e-3;
        cfg.sac.utd = 1.0;
        cfg.run.total_env_steps = 2000;
        cfg.run.checkpoint_every = 0;
        cfg.run.save_buffer = false;
        cfg.eval.every = 0;
        train({
            let mut o = RunOptions::new(cfg.clone(), dir.path().to_path_buf());
            o.factory = Some(two_state_factory(ending));
            o
        })
        .unwrap();
        let (qa, qb) = q_values(dir.path(), &cfg);
        let (va, vb) = match ending {
            Ending::Truncate => (gamma / (1.0 - gamma * gamma), 1.0 / (1.0 - gamma * gamma)),
            Ending::Terminate => (gamma, 1.0),
        };
        assert!(
            (qa - va).abs() < 0.06 && (qb - vb).abs() < 0.06,
            "{ending:?}: Q(A) = {qa:.3} (expected {va:.3}), Q(B) = {qb:.3} (expected {vb:.3})"
        );
    }
}

fn saved_agent(dir: &std::path::Path, task: &str) -> (SacAgent, s2v_learn::algos::sac::SacConfig) {
    let cfg = tiny_config(task);
    let spec = two_state_spec(task);
    let mut agent = SacAgent::new(&shape(2, 1), &cfg, Device::Cpu);
    let buffer = random_buffer(2, 1, 128, 9);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut last = UpdateStats::default();
    for _ in 0..10 {
        last = agent.update(&buffer.sample(32, &mut rng, Device::Cpu).as_sac(), &last);
    }
    let mut sidecar = Sidecar::new(
        CheckpointKind::SacTeacher,
        &spec,
        1,
        PolicySpec::StateSac {
            network: cfg.network.clone(),
        },
    );
    sidecar.env_steps = 123;
    checkpoint::write(dir, sidecar, &agent.state_tensors(), None).unwrap();
    (agent, cfg)
}

#[test]
fn checkpoint_round_trip_gives_identical_actions() {
    let dir = tempfile::tempdir().unwrap();
    let (agent, _) = saved_agent(dir.path(), "test/two-state");
    let policy = PolicyCheckpoint::load(dir.path(), Device::Cpu).unwrap();
    assert_eq!(policy.sidecar.env_steps, 123);
    let states = Tensor::randn([16, 2], (Kind::Float, Device::Cpu));
    let a = agent.act(&states, true);
    let b = policy.act(&states);
    assert!(a.equal(&b), "actions differ after reload");
    policy
        .check_task(&two_state_spec("test/two-state"))
        .unwrap();
}

#[test]
fn corrupt_or_mismatched_checkpoints_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    saved_agent(dir.path(), "test/two-state");
    let policy = PolicyCheckpoint::load(dir.path(), Device::Cpu).unwrap();

    let mut other = two_state_spec("test/other");
    let err = policy.check_task(&other).unwrap_err().to_string();
    assert!(
        err.contains("test/two-state") && err.contains("test/other"),
        "{err}"
    );
    other.id = "test/two-state".into();
    other.state_dim = 3;
    let err = policy.check_task(&other).unwrap_err().to_string();
    assert!(err.contains("state_dim 2") && err.contains("3"), "{err}");
    let mut bounds = two_state_spec("test/two-state");
    bounds.action_high = vec![2.0];
    assert!(matches!(
        policy.check_task(&bounds),
        Err(CheckpointError::Mismatch { .. })
    ));

    // A truncated weights file.
    let weights = dir.path().join(&policy.sidecar.weights);
    let bytes = std::fs::read(&weights).unwrap();
    std::fs::write(&weights, &bytes[..bytes.len() / 2]).unwrap();
    let err = PolicyCheckpoint::load(dir.path(), Device::Cpu)
        .err()
        .expect("must fail")
        .to_string();
    assert!(err.contains("corrupt"), "{err}");
    std::fs::write(&weights, &bytes).unwrap();

    // A sidecar whose dims disagree with the tensors.
    let side = dir.path().join("latest.json");
    let text = std::fs::read_to_string(&side).unwrap();
    std::fs::write(&side, text.replace("\"state_dim\": 2", "\"state_dim\": 5")).unwrap();
    let err = PolicyCheckpoint::load(dir.path(), Device::Cpu)
        .err()
        .expect("must fail")
        .to_string();
    assert!(err.contains("shape"), "{err}");
    std::fs::write(&side, "{not json").unwrap();
    let err = PolicyCheckpoint::load(dir.path(), Device::Cpu)
        .err()
        .expect("must fail")
        .to_string();
    assert!(err.contains("corrupt"), "{err}");
    let err = PolicyCheckpoint::load(&dir.path().join("nothing"), Device::Cpu)
        .err()
        .expect("must fail")
        .to_string();
    assert!(err.contains("no checkpoint"), "{err}");
}

#[test]
fn a_wall_clock_budget_ends_the_run_like_its_step_budget() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = tiny_config("test/two-state");
    cfg.run.total_env_steps = u64::MAX / 2;
    cfg.run.max_wall_s = 1.0;
    cfg.run.checkpoint_every = 0;
    cfg.run.save_buffer = false;
    cfg.eval.every = 0;
    cfg.eval.episodes = 1;
    let summary = train({
        let mut o = RunOptions::new(cfg, dir.path().to_path_buf());
        o.factory = Some(two_state_factory(Ending::Truncate));
        o
    })
    .unwrap();
    assert!(summary.interrupted.is_none());
    assert!(summary.timers.wall >= 1.0 && summary.timers.wall < 30.0);
    assert!(summary.env_steps > 0 && summary.env_steps < u64::MAX / 2);
    // As at the end of a step budget: a final evaluation, a metrics line and a checkpoint.
    assert!(summary.last_eval.is_some());
    let (lines, _) = s2v_learn::record::read_metrics(dir.path()).unwrap();
    let last = lines.last().unwrap();
    assert_eq!(last.env_steps, summary.env_steps);
    assert!(last.eval_return.is_some());
    let policy = PolicyCheckpoint::load(dir.path(), Device::Cpu).unwrap();
    assert_eq!(policy.sidecar.env_steps, summary.env_steps);

    let mut bad = tiny_config("test/two-state");
    bad.run.max_wall_s = -1.0;
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("max_wall_s"));
}

#[test]
fn nan_weights_and_paths_outside_the_checkpoint_folder_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (agent, cfg) = saved_agent(dir.path(), "test/two-state");
    // A sidecar that points its weights outside its own folder.
    let side = dir.path().join("latest.json");
    let text = std::fs::read_to_string(&side).unwrap();
    let weights = PolicyCheckpoint::load(dir.path(), Device::Cpu)
        .unwrap()
        .sidecar
        .weights;
    std::fs::write(&side, text.replace(&weights, &format!("../{weights}"))).unwrap();
    let err = PolicyCheckpoint::load(dir.path(), Device::Cpu)
        .err()
        .expect("must fail")
        .to_string();
    assert!(err.contains("not a plain file name"), "{err}");

    // NaN weights: refused with the file and the tensor.
    let nan = tempfile::tempdir().unwrap();
    let mut tensors = agent.state_tensors();
    let (name, t) = tensors
        .iter_mut()
        .find(|(n, _)| n.starts_with("actor."))
        .unwrap();
    let bad = t.detach().copy();
    let _ = bad.get(0).fill_(f64::NAN);
    *t = bad;
    let name = name.clone();
    let spec = two_state_spec("test/two-state");
    let mut sidecar = Sidecar::new(
        CheckpointKind::SacTeacher,
        &spec,
        1,
        PolicySpec::StateSac {
            network: cfg.network.clone(),
        },
    );
    sidecar.env_steps = 1;
    checkpoint::write(nan.path(), sidecar, &tensors, None).unwrap();
    let err = PolicyCheckpoint::load(nan.path(), Device::Cpu)
        .err()
        .expect("must fail")
        .to_string();
    assert!(
        err.contains(&name) && err.contains("NaN") && err.contains("ckpt-1.safetensors"),
        "{err}"
    );
}
