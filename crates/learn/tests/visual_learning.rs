//! Stage 2 and AAC on tiny images and tiny networks.

use std::path::Path;

use s2v_envs::{Env, TaskSpec, VecEnv};
use s2v_learn::algos::aac::{train_aac, Aac, AacConfig};
use s2v_learn::algos::dagger::{train_dagger, BufferMode, DaggerConfig};
use s2v_learn::algos::sac::SacConfig;
use s2v_learn::checkpoint::{self, CheckpointKind, PolicySpec, Sidecar};
use s2v_learn::nets::encoders::EncoderKind;
use s2v_learn::nets::visual::{observations_to_input, VisualInput};
use s2v_learn::nets::NetworkConfig;
use s2v_learn::nets::{init_rng, Activation, GaussianActor, MlpConfig};
use s2v_learn::policy::PolicyCheckpoint;
use s2v_learn::policy::VisualCheckpoint;
use s2v_learn::run_loop::RunOptions;
use tch::{Device, Kind, Tensor};

const TASK: &str = "dmc/cartpole-swingup";

fn spec() -> TaskSpec {
    s2v_envs::make(TASK).unwrap().spec().clone()
}

/// A teacher whose action is tanh(2·cart_x): a fixed function of what the camera sees.
fn write_teacher(dir: &Path, task: &TaskSpec) -> std::path::PathBuf {
    let net = MlpConfig {
        hidden: vec![4],
        activation: Activation::Relu,
        layer_norm: false,
    };
    let actor = GaussianActor::new(
        task.state_dim,
        &task.action_low,
        &task.action_high,
        &net,
        (-5.0, 2.0),
        &mut init_rng(0, "t"),
        Device::Cpu,
    );
    tch::no_grad(|| {
        for (name, t) in actor.params.named() {
            let mut t = t.shallow_clone();
            let _ = t.zero_();
            match name.as_str() {
                // hidden unit 0 = relu(x0 + 1), x0 = cart position.
                "actor.0.weight" => {
                    let _ = t.get(0).get(0).fill_(1.0);
                }
                "actor.0.bias" => {
                    let _ = t.get(0).fill_(1.0);
                }
                // mean = 2 (h0 - 1) = 2 x0.
                "actor.1.weight" => {
                    let _ = t.get(0).get(0).fill_(2.0);
                }
                "actor.1.bias" => {
                    let _ = t.get(0).fill_(-2.0);
                }
                _ => {}
            }
        }
    });
    let mut sidecar = Sidecar::new(
        CheckpointKind::SacTeacher,
        task,
        1,
        PolicySpec::StateSac {
            network: NetworkConfig {
                actor: net.clone(),
                critic: net,
                log_std_min: -5.0,
                log_std_max: 2.0,
            },
        },
    );
    sidecar.env_steps = 1000;
    let named: Vec<(String, Tensor)> = actor
        .params
        .named()
        .iter()
        .map(|(n, t)| (n.clone(), t.shallow_clone()))
        .collect();
    checkpoint::write(&dir.join("checkpoints"), sidecar, &named, None).unwrap()
}

fn tiny_dagger(task: &TaskSpec, steps: u64) -> DaggerConfig {
    let mut cfg = DaggerConfig::defaults(task);
    cfg.run.total_env_steps = steps;
    cfg.run.progress = false;
    cfg.run.threads = 1;
    cfg.run.env_threads = 1;
    cfg.run.log_every = 200;
    cfg.run.checkpoint_every = 0;
    cfg.env.num_envs = 2;
    cfg.env.pixels.width = 32;
    cfg.env.pixels.height = 32;
    cfg.env.pixels.frame_stack = 2;
    cfg.env.pixels.action_repeat = 4;
    cfg.student.encoder = EncoderKind::Tiny;
    cfg.student.head = MlpConfig {
        hidden: vec![64],
        activation: Activation::Relu,
        layer_norm: false,
    };
    cfg.dagger.n_collect = 64;
    cfg.dagger.batch_size = 64;
    cfg.dagger.utd = 1.0;
    cfg.dagger.lr = 1e-3;
    cfg.dagger.learning_starts = 64;
    cfg.dagger.bc_threshold = 0.002;
    cfg.dagger.buffer_size = 5000;
    cfg.eval.every = 0;
    cfg.eval.episodes = 2;
    cfg
}

fn with_teacher(mut cfg: DaggerConfig, teacher: &Path) -> DaggerConfig {
    cfg.teacher = teacher.display().to_string();
    cfg
}

fn rounds(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("rounds.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn dagger_student_learns_to_copy_a_fixed_teacher() {
    let tmp = tempfile::tempdir().unwrap();
    let task = spec();
    let teacher = write_teacher(&tmp.path().join("teacher"), &task);
    let out = tmp.path().join("dagger");
    let cfg = tiny_dagger(&task, 2400);
    let summary = train_dagger(RunOptions::new(
        with_teacher(cfg.clone(), &teacher),
        out.clone(),
    ))
    .unwrap();
    assert!(
        summary.1.last_bc_loss.is_some_and(|l| l < 0.02),
        "final BC loss {:?}",
        summary.1.last_bc_loss
    );

    // Held-out states: a fresh rollout of the student, labelled by the teacher.
    let student = VisualCheckpoint::load(&out.join("checkpoints"), Device::Cpu).unwrap();
    let teacher = PolicyCheckpoint::load(&teacher, Device::Cpu).unwrap();
    let mut venv = VecEnv::new(cfg.env.pixels.factory(TASK), 4, 1, 999).unwrap();
    let mut batch = venv.reset().unwrap();
    let mut errors = Vec::new();
    for _ in 0..30 {
        let a = student.act(&batch);
        let t = teacher.act(&Tensor::from_slice(&batch.states).reshape([4, 5]));
        errors.push((&a - &t).square().mean(Kind::Float).double_value(&[]));
        let actions: Vec<f64> = Vec::try_from(a.to_kind(Kind::Double).flatten(0, -1)).unwrap();
        batch = venv.step(&actions).unwrap();
    }
    let mse = errors.iter().sum::<f64>() / errors.len() as f64;
    assert!(
        mse < 0.03,
        "student vs teacher MSE on held-out states {mse}"
    );

    let meta = s2v_learn::record::RunMeta::read(&out).unwrap();
    assert_eq!(meta.method, s2v_learn::record::Method::Dagger);
    assert_eq!(meta.teacher.unwrap().env_steps, 1000);
    assert!(std::fs::read_to_string(out.join("config.toml"))
        .unwrap()
        .contains("bc_threshold"));
}

#[test]
fn early_stop_fires_under_the_threshold_and_never_before_one_update() {
    let tmp = tempfile::tempdir().unwrap();
    let task = spec();
    let teacher = write_teacher(&tmp.path().join("teacher"), &task);
    // A threshold every loss is under: each round stops after exactly one update.
    let mut cfg = tiny_dagger(&task, 640);
    cfg.dagger.bc_threshold = 1e9;
    let out = tmp.path().join("stop");
    train_dagger(RunOptions::new(
        with_teacher(cfg.clone(), &teacher),
        out.clone(),
    ))
    .unwrap();
    let r = rounds(&out);
    assert!(!r.is_empty());
    assert!(r.iter().all(|x| x["updates_taken"] == 1), "{r:?}");
    // A threshold no loss reaches: every round uses all its updates; so does early_stop = false.
    for (threshold, early_stop, name) in [(0.0, true, "never"), (1e9, false, "off")] {
        let mut cfg = tiny_dagger(&task, 640);
        cfg.dagger.bc_threshold = threshold;
        cfg.dagger.early_stop = early_stop;
        cfg.dagger.buffer = BufferMode::OnPolicy;
        let out = tmp.path().join(name);
        train_dagger(RunOptions::new(
            with_teacher(cfg.clone(), &teacher),
            out.clone(),
        ))
        .unwrap();
        let r = rounds(&out);
        assert!(
            r.iter()
                .all(|x| x["updates_taken"] == cfg.max_updates_per_round()),
            "{name}: {r:?}"
        );
    }
}

#[test]
fn dagger_refuses_a_teacher_for_another_task() {
    let tmp = tempfile::tempdir().unwrap();
    let other = s2v_envs::make("dmc/cartpole-balance")
        .unwrap()
        .spec()
        .clone();
    let teacher = write_teacher(&tmp.path().join("teacher"), &other);
    let cfg = with_teacher(tiny_dagger(&spec(), 64), &teacher);
    let err = train_dagger(RunOptions::new(cfg, tmp.path().join("x"))).unwrap_err();
    let text = format!("{err:#}");
    assert!(
        text.contains("dmc/cartpole-balance") && text.contains(TASK),
        "{text}"
    );
}

#[test]
fn aac_critic_sees_states_actor_sees_pixels_and_training_runs() {
    let task = spec();
    let mut cfg = AacConfig::defaults(&task);
    cfg.run.total_env_steps = 480;
    cfg.run.progress = false;
    cfg.run.threads = 1;
    cfg.run.env_threads = 1;
    cfg.run.log_every = 100;
    cfg.run.checkpoint_every = 0;
    cfg.env.num_envs = 2;
    cfg.env.pixels.width = 32;
    cfg.env.pixels.height = 32;
    cfg.env.pixels.frame_stack = 2;
    cfg.env.pixels.action_repeat = 4;
    cfg.actor.encoder = EncoderKind::Tiny;
    cfg.actor.head.hidden = vec![32];
    cfg.critic.hidden = vec![32];
    cfg.sac.batch_size = 16;
    cfg.sac.learning_starts = 32;
    cfg.sac.training_freq = 8;
    cfg.sac.utd = 0.5;
    cfg.sac.buffer_size = 1000;
    cfg.eval.every = 0;
    cfg.eval.episodes = 1;

    // By construction: the critics' first layer takes state + action, the encoder pixels.
    let agent = Aac::agent(&cfg, &task, Device::Cpu).unwrap();
    let q_in = agent.critic.q1.params.named()[0].1.size()[1] as usize;
    assert_eq!(
        q_in,
        task.state_dim + task.action_dim,
        "critic input is state + action, no pixels"
    );
    assert_eq!(
        agent.actor.policy.encoder.in_channels,
        3 * 2,
        "actor input is the stacked RGB frames"
    );
    assert!(agent
        .actor
        .policy
        .params
        .named()
        .iter()
        .all(|(n, _)| n.starts_with("encoder.") || n.starts_with("head.")));

    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("aac");
    let (s, last) = train_aac(RunOptions::new(cfg.clone(), out.clone())).unwrap();
    assert_eq!(s.env_steps, 480);
    assert!(s.updates > 0 && last.critic_loss.is_finite() && last.alpha > 0.0);
    assert!(s.last_eval.is_some(), "evaluated at the end");
    let ckpt = VisualCheckpoint::load(&out.join("checkpoints"), Device::Cpu).unwrap();
    assert_eq!(ckpt.sidecar.kind, CheckpointKind::AacActor);
    let mut env = s2v_envs::make_with(TASK, &cfg.env.pixels.env_options()).unwrap();
    let ts = env.reset(0).unwrap();
    let x = VisualInput {
        pixels: observations_to_input(&[ts.obs.pixels.unwrap()], Device::Cpu),
        state: None,
    };
    let a = ckpt.policy.act(&x);
    assert_eq!(a.size(), vec![1, 1]);
    let _ = SacConfig::defaults(TASK);
}

#[test]
fn the_last_round_is_cut_to_the_budget() {
    let tmp = tempfile::tempdir().unwrap();
    let task = spec();
    let teacher = write_teacher(&tmp.path().join("teacher"), &task);
    // Rounds of 2,000 env steps and a budget of 256: one shortened round, 256 env steps.
    let mut cfg = tiny_dagger(&task, 256);
    cfg.dagger.n_collect = 2000;
    let out = tmp.path().join("short");
    let (s, stats) =
        train_dagger(RunOptions::new(with_teacher(cfg, &teacher), out.clone())).unwrap();
    assert_eq!(s.env_steps, 256);
    assert_eq!(stats.rounds, 1);
    let r = rounds(&out);
    assert_eq!(r.len(), 1);
    assert_eq!(r[0]["env_steps"], 256);
}
