//! Visual policies with state input (`student.state_input`, `actor.state_input`): the head
//! reads ManiSkill's rgbd-mode state (the first `visual_state_dim` state entries) beside the
//! encoder's features, never the privileged rest, on every path (acting, replayed updates,
//! evaluation, a reloaded checkpoint); a task without such state refuses the option.

use s2v_envs::ControlMode;
use s2v_envs::{TaskSpec, VecEnv};
use s2v_learn::algos::aac::{train_aac, AacConfig};
use s2v_learn::algos::dagger::{train_dagger, DaggerConfig, SCRIPTED_TEACHER};
use s2v_learn::nets::encoders::EncoderKind;
use s2v_learn::nets::visual::{VisualInput, VisualPolicy, VisualPolicyConfig};
use s2v_learn::nets::{Activation, MlpConfig};
use s2v_learn::policy::VisualCheckpoint;
use s2v_learn::run_loop::RunOptions;
use tch::{Device, Kind, Tensor};

const TASK: &str = "maniskill/pick-cube-v1";

fn spec() -> TaskSpec {
    s2v_envs::make(TASK).unwrap().spec().clone()
}

fn policy_config(state_input: bool) -> VisualPolicyConfig {
    VisualPolicyConfig {
        encoder: EncoderKind::Tiny,
        head: MlpConfig {
            hidden: vec![16],
            activation: Activation::Relu,
            layer_norm: false,
        },
        state_input,
        trunk: None,
    }
}

#[test]
fn the_head_reads_the_visual_state_and_nothing_privileged() {
    let spec = spec();
    let k = spec.visual_state_dim;
    assert!(k > 0 && k < spec.state_dim);
    let cfg = policy_config(true);
    assert_eq!(cfg.state_inputs(&spec, "student.state_input").unwrap(), k);
    let policy = VisualPolicy::new(
        &cfg,
        (8, 16, 16),
        k,
        &spec.action_low,
        &spec.action_high,
        false,
        0,
        Device::Cpu,
    )
    .unwrap();
    // The head's first layer takes the encoder's features plus the k state entries.
    let head_in = policy
        .params
        .named()
        .iter()
        .find(|(n, _)| n.starts_with("head.") && n.ends_with("weight"))
        .map(|(_, t)| t.size()[1] as usize)
        .unwrap();
    assert_eq!(head_in, policy.encoder.out_dim() + k);

    let pixels = Tensor::rand([2, 8, 16, 16], (Kind::Float, Device::Cpu));
    let states = Tensor::randn([2, spec.state_dim as i64], (Kind::Double, Device::Cpu));
    let act = |s: &Tensor| policy.act(&VisualInput::new(pixels.shallow_clone(), s, k));
    let base = act(&states);
    // The goal (inside the first k entries) moves the action...
    let goal_moved = states.copy();
    let _ = goal_moved.narrow(1, k as i64 - 1, 1).fill_(5.0);
    let moved = (act(&goal_moved) - &base).abs().max().double_value(&[]);
    assert!(
        moved > 1e-6,
        "the action ignores the visual state ({moved})"
    );
    // ...the privileged entries after them (the cube's pose) do not.
    let cube_moved = states.copy();
    let _ = cube_moved.narrow(1, k as i64, 3).fill_(5.0);
    assert_eq!(act(&cube_moved), base, "the policy reads privileged state");

    // Images-only policies get no state tensor at all.
    let none = VisualInput::new(pixels.shallow_clone(), &states, 0);
    assert!(none.state.is_none());
}

#[test]
fn state_input_is_refused_where_the_visual_mode_gives_no_state() {
    let cartpole = s2v_envs::make("dmc/cartpole-swingup")
        .unwrap()
        .spec()
        .clone();
    let err = policy_config(true)
        .state_inputs(&cartpole, "actor.state_input")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("actor.state_input") && err.contains("dmc/cartpole-swingup"),
        "{err}"
    );
    assert_eq!(
        policy_config(false)
            .state_inputs(&cartpole, "actor.state_input")
            .unwrap(),
        0
    );
}

fn tiny_pixels(cfg: &mut s2v_learn::config::VisualEnvConfig) {
    cfg.num_envs = 2;
    cfg.pixels.width = 16;
    cfg.pixels.height = 16;
    cfg.pixels.control_mode = Some(ControlMode::PdEeDeltaPose);
}

#[test]
fn dagger_and_aac_train_with_state_input_and_their_checkpoints_keep_it() {
    let spec = spec();
    let k = spec.visual_state_dim;
    let tmp = tempfile::tempdir().unwrap();

    let mut d = DaggerConfig::defaults(&spec);
    d.teacher = SCRIPTED_TEACHER.into();
    d.run.total_env_steps = 200;
    (d.run.progress, d.run.threads, d.run.env_threads) = (false, 1, 1);
    (d.run.log_every, d.run.checkpoint_every) = (100, 0);
    tiny_pixels(&mut d.env);
    d.student = policy_config(true);
    (d.dagger.n_collect, d.dagger.batch_size) = (50, 16);
    (d.dagger.learning_starts, d.dagger.buffer_size) = (50, 1000);
    (d.eval.every, d.eval.episodes) = (0, 1);
    let out = tmp.path().join("dagger");
    let (summary, stats) = train_dagger(RunOptions::new(d.clone(), out.clone())).unwrap();
    assert_eq!(summary.env_steps, 200);
    assert!(summary.updates > 0 && stats.last_bc_loss.is_some_and(f64::is_finite));

    let mut a = AacConfig::defaults(&spec);
    a.run.total_env_steps = 160;
    (a.run.progress, a.run.threads, a.run.env_threads) = (false, 1, 1);
    (a.run.log_every, a.run.checkpoint_every) = (100, 0);
    tiny_pixels(&mut a.env);
    a.actor = policy_config(true);
    a.critic.hidden = vec![16];
    (a.sac.batch_size, a.sac.learning_starts, a.sac.buffer_size) = (16, 32, 1000);
    (a.sac.training_freq, a.sac.utd) = (8, 0.5);
    (a.eval.every, a.eval.episodes) = (0, 1);
    let aac_out = tmp.path().join("aac");
    let (s, last) = train_aac(RunOptions::new(a.clone(), aac_out.clone())).unwrap();
    assert!(s.updates > 0 && last.actor_loss.is_finite());

    for (dir, pixels) in [(&out, &d.env.pixels), (&aac_out, &a.env.pixels)] {
        let ckpt = VisualCheckpoint::load(&dir.join("checkpoints"), Device::Cpu).unwrap();
        assert_eq!(ckpt.policy.state_inputs(), k, "{}", dir.display());
        let mut venv = VecEnv::new(pixels.factory(TASK), 2, 1, 7).unwrap();
        let batch = venv.reset().unwrap();
        let action = ckpt.act(&batch);
        assert_eq!(action.size(), vec![2, venv.spec().action_dim as i64]);
        // The reloaded policy acts on the visual state: a different goal, a different action.
        let mut other = batch.clone();
        for row in other.states.chunks_mut(spec.state_dim) {
            row[k - 1] += 0.5;
        }
        let moved = (ckpt.act(&other) - &action).abs().max().double_value(&[]);
        assert!(
            moved > 0.0,
            "{}: the reloaded policy ignores its state",
            dir.display()
        );
    }
}

#[test]
fn a_policy_of_the_tasks_default_cameras_reloads_with_its_training_input() {
    // `cameras = []` means the task's defaults: two on pick-cube. The loader must rebuild the
    // input the trainer used (both cameras' channels), not one camera's.
    let spec = spec();
    assert_eq!(spec.default_image.cameras.len(), 2);
    let tmp = tempfile::tempdir().unwrap();
    let mut a = AacConfig::defaults(&spec);
    a.run.total_env_steps = 80;
    (a.run.progress, a.run.threads, a.run.env_threads) = (false, 1, 1);
    (a.run.log_every, a.run.checkpoint_every) = (100, 0);
    tiny_pixels(&mut a.env);
    a.env.pixels.cameras.clear();
    a.actor = policy_config(false);
    a.critic.hidden = vec![16];
    (a.sac.batch_size, a.sac.learning_starts, a.sac.buffer_size) = (8, 32, 1000);
    (a.sac.training_freq, a.sac.utd) = (8, 0.5);
    (a.eval.every, a.eval.episodes) = (0, 1);
    let out = tmp.path().join("aac");
    train_aac(RunOptions::new(a.clone(), out.clone())).unwrap();
    let ckpt = VisualCheckpoint::load(&out.join("checkpoints"), Device::Cpu).unwrap();
    assert!(ckpt.pixels.cameras.is_empty());
    let (c, _, _) = a.env.pixels.input_shape(&spec);
    let per_camera = 3 + usize::from(a.env.pixels.depth);
    assert_eq!(c, 2 * per_camera * a.env.pixels.frame_stack);
    let mut venv = VecEnv::new(a.env.pixels.factory(TASK), 2, 1, 7).unwrap();
    let action = ckpt.act(&venv.reset().unwrap());
    assert_eq!(action.size(), vec![2, venv.spec().action_dim as i64]);
}
