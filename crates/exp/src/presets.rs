//! Per-benchmark presets of every method (SAC and PPO teachers, DAgger students, AAC, DrQ-v2), chosen
//! by the task's suite and facts as its registry entry declares them ([`s2v_envs::TaskEntry`]). Values come from the paper's tables and the released code
//! (see each function); anything a preset does not set keeps the method's `defaults` (the
//! released Adroit code's).

use s2v_envs::{RewardMode, Suite as Benchmark, TaskEntry, TaskSpec};
use s2v_learn::algos::aac::AacConfig;
use s2v_learn::algos::dagger::DaggerConfig;
use s2v_learn::algos::drqv2::DrqV2Config;
use s2v_learn::algos::ppo::{BootstrapAtDone, PpoNetwork, PpoParams};
use s2v_learn::algos::ppo::{PpoConfig, PpoEnvConfig};
use s2v_learn::algos::sac::SacConfig;
use s2v_learn::config::EvalConfig;
use s2v_learn::nets::encoders::EncoderKind;
use s2v_learn::nets::{Activation, MlpConfig};

/// The registry entry of a task (its suite, name within it, mobile base).
fn entry(task: &str) -> Result<&'static TaskEntry, String> {
    s2v_envs::lookup(task).map_err(|e| e.to_string())
}

/// The benchmark suite a task belongs to, as its registry entry says.
fn benchmark(task: &str) -> Result<Benchmark, String> {
    s2v_envs::suite_of(task)
}

/// Episodes of every evaluation, the final one included: 10 on DMC (returns), 20 where the
/// metric is a success rate (Adroit, ManiSkill), the least a reported final evaluation may
/// rest on (a success rate from 10 episodes moves in steps of 10%).
pub fn eval_episodes(task: &str) -> Result<usize, String> {
    Ok(match benchmark(task)? {
        Benchmark::Dmc => 10,
        Benchmark::Adroit | Benchmark::ManiSkill => 20,
    })
}

/// Evaluations inside the asymptotic window (the last 3% of env steps), the final one
/// included: the asymptote is their mean, the paper's rule, rather than one noisy point.
pub const FINAL_EVAL_POINTS: usize = 3;

/// The protocol's evaluation of every preset: [`eval_episodes`] episodes each time and
/// [`FINAL_EVAL_POINTS`] evaluations in the asymptotic window.
fn protocol_eval(eval: &mut EvalConfig, task: &str) -> Result<(), String> {
    eval.episodes = eval_episodes(task)?;
    eval.final_points = FINAL_EVAL_POINTS;
    Ok(())
}

/// The stage-1 (state SAC) preset for `task`, an id or alias; the config holds the canonical id.
pub fn sac_preset(task: &str) -> Result<SacConfig, String> {
    let task = s2v_envs::canonical_id(task).map_err(|e| e.to_string())?;
    let mut cfg = SacConfig::defaults(task);
    match benchmark(task)? {
        Benchmark::Adroit => adroit(&mut cfg, task),
        Benchmark::ManiSkill => maniskill(&mut cfg, task)?,
        Benchmark::Dmc => dmc(&mut cfg, drq_action_repeat(task)?),
    }
    protocol_eval(&mut cfg.eval, task)?;
    Ok(cfg)
}

/// Released Adroit code: gamma 0.95, tau 0.01, batch 1024, learning starts 4000, lr 3e-4,
/// 16 envs, 16 updates per 64 env steps, buffer = all steps, reward scale 0.1, 3x256 ReLU,
/// 20M steps (relocate: 80M and reward scale 1).
fn adroit(cfg: &mut SacConfig, task: &str) {
    cfg.run.total_env_steps = 20_000_000;
    cfg.sac.buffer_size = 20_000_000;
    if entry(task).is_ok_and(|e| e.name == "relocate") {
        cfg.run.total_env_steps = 80_000_000;
        cfg.sac.buffer_size = 80_000_000;
        cfg.sac.reward_scale = 1.0;
    }
    cfg.eval.every = 200_000;
    cfg.run.checkpoint_every = 1_000_000;
}

/// The first author's ManiSkill2 SAC recipe: gamma 0.8 (PegInsertion 0.9, TurnFaucet and
/// OpenCabinetDrawer 0.95), UTD 0.5, batch 1024, 16 envs; the rest as the Adroit code.
fn maniskill(cfg: &mut SacConfig, task: &str) -> Result<(), String> {
    cfg.sac.gamma = match entry(task)?.name {
        "peg-insertion-side" => 0.9,
        "turn-faucet" | "open-cabinet-drawer" => 0.95,
        _ => 0.8,
    };
    cfg.sac.utd = 0.5;
    cfg.sac.reward_scale = 1.0;
    cfg.run.total_env_steps = 5_000_000;
    cfg.sac.buffer_size = 1_000_000;
    cfg.eval.every = 100_000;
    cfg.run.checkpoint_every = 500_000;
    Ok(())
}

/// DrQ's action repeat for a DMC task (cartpole 8; reacher, cheetah, ball_in_cup 4; the rest 2),
/// which the task's pixel spec carries.
fn drq_action_repeat(task: &str) -> Result<usize, String> {
    let env = s2v_envs::make(task).map_err(|e| e.to_string())?;
    Ok(env.spec().default_image.action_repeat.max(1))
}

/// DMC: the paper gives DMC's discount (0.99) and UTD (0.25) in its AAC table and says the
/// action repeat is DrQ's, so the teacher acts at the same control interval as the visual
/// learners that follow it (and its labels are actions for that interval); the rest follows
/// the SAC literature for DMC states (2x256 MLPs, tau 0.005, batch 256, reward scale 1), with
/// the update schedule of the released code (an update burst every 64 env steps; env steps
/// count control steps, so UTD 0.25 at repeat 8 is 2 updates per agent step). The temperature
/// starts at 0.1 (as pytorch_sac for DMC): DMC rewards are at most 1 per step, and alpha = 1
/// drowns them in entropy for many updates.
fn dmc(cfg: &mut SacConfig, action_repeat: usize) {
    let mlp = MlpConfig {
        hidden: vec![256, 256],
        activation: Activation::Relu,
        layer_norm: false,
    };
    cfg.network.actor = mlp.clone();
    cfg.network.critic = mlp;
    cfg.sac.gamma = 0.99;
    cfg.sac.tau = 0.005;
    cfg.sac.batch_size = 256;
    cfg.sac.reward_scale = 1.0;
    cfg.sac.utd = 0.25;
    cfg.sac.training_freq = 64;
    cfg.sac.learning_starts = 4_000;
    cfg.sac.buffer_size = 1_000_000;
    cfg.sac.init_alpha = 0.1;
    cfg.env.num_envs = 4;
    cfg.env.action_repeat = action_repeat;
    cfg.run.total_env_steps = 500_000;
    cfg.run.log_every = 5_000;
    cfg.run.checkpoint_every = 20_000;
    cfg.eval.every = 10_000;
    cfg.eval.episodes = 10;
}

/// The encoder the paper uses for a task's visual observation (`AacManiskill` for AAC on
/// ManiSkill's 64x64 RGBD, see [`aac_preset`]).
fn paper_encoder(spec: &TaskSpec) -> EncoderKind {
    let img = &spec.default_image;
    match benchmark(&spec.id) {
        Ok(Benchmark::Dmc) => EncoderKind::Dmc84,
        Ok(Benchmark::Adroit) => EncoderKind::Adroit128,
        _ if img.height == 50 => EncoderKind::ManiskillPanoramic,
        _ => EncoderKind::ManiskillRgbd64,
    }
}

/// `spec` with its id canonical (an env's spec already is; one written by hand may hold an
/// alias), so the visual configs hold the canonical id too.
fn canonical_spec(spec: &TaskSpec) -> Result<TaskSpec, String> {
    let id = s2v_envs::canonical_id(&spec.id).map_err(|e| e.to_string())?;
    Ok(TaskSpec {
        id: id.to_string(),
        ..spec.clone()
    })
}

/// Stage 2 (DAgger) preset: the paper's table (buffer, lr, N_collect, batch, UTD, BC
/// threshold per benchmark), the released code's 4000 learning-start steps, the paper's
/// encoder on the benchmark's image, a 256x256 policy head.
pub fn dagger_preset(spec: &TaskSpec) -> Result<DaggerConfig, String> {
    let spec = &canonical_spec(spec)?;
    let mut cfg = DaggerConfig::defaults(spec);
    let d = &mut cfg.dagger;
    match benchmark(&spec.id)? {
        Benchmark::ManiSkill => {
            let mobile = entry(&spec.id)?.mobile;
            d.buffer_size = if mobile { 60_000 } else { 300_000 };
            (d.n_collect, d.batch_size, d.utd, d.bc_threshold) =
                (64, if mobile { 64 } else { 128 }, 1.0, 0.01);
            cfg.run.total_env_steps = 5_000_000;
            // ManiSkill's rgbd observations keep the agent state and the goal beside the
            // images; the student reads them where the port exposes them.
            cfg.student.state_input = spec.visual_state_dim > 0;
        }
        Benchmark::Dmc => {
            d.buffer_size = 500_000;
            (d.n_collect, d.batch_size, d.utd, d.bc_threshold) = (2000, 100, 1.0, 0.025);
            cfg.run.total_env_steps = 1_000_000;
        }
        Benchmark::Adroit => {
            d.buffer_size = 500_000;
            (d.n_collect, d.batch_size, d.utd, d.bc_threshold) = (64, 512, 0.5, 0.1);
            cfg.run.total_env_steps = 5_000_000;
        }
    }
    d.lr = 3e-4;
    d.learning_starts = 4_000;
    cfg.student.encoder = paper_encoder(spec);
    protocol_eval(&mut cfg.eval, &spec.id)?;
    Ok(cfg)
}

/// AAC preset: the paper's table (buffer, discount, batch 512, lr 3e-4, UTD, autotuned
/// entropy), the paper's AAC encoder, 256x256 actor head and 3x256 state critics.
pub fn aac_preset(spec: &TaskSpec) -> Result<AacConfig, String> {
    let spec = &canonical_spec(spec)?;
    let mut cfg = AacConfig::defaults(spec);
    let s = &mut cfg.sac;
    (
        s.batch_size,
        s.lr_actor,
        s.lr_critic,
        s.lr_alpha,
        s.autotune,
    ) = (512, 3e-4, 3e-4, 3e-4, true);
    match benchmark(&spec.id)? {
        Benchmark::ManiSkill => {
            s.buffer_size = if entry(&spec.id)?.mobile {
                200_000
            } else {
                500_000
            };
            (s.gamma, s.utd) = (0.8, 0.25);
            // As the student: the rgbd mode's agent state and goal beside the images.
            cfg.actor.state_input = spec.visual_state_dim > 0;
            cfg.actor.encoder = if spec.default_image.height == 50 {
                EncoderKind::ManiskillPanoramic
            } else {
                EncoderKind::AacManiskill
            };
            cfg.run.total_env_steps = 5_000_000;
        }
        Benchmark::Dmc => {
            s.buffer_size = 500_000;
            (s.gamma, s.utd, s.tau, s.init_alpha) = (0.99, 0.25, 0.005, 0.1);
            cfg.actor.encoder = EncoderKind::Dmc84;
            cfg.run.total_env_steps = 3_000_000;
        }
        Benchmark::Adroit => {
            s.buffer_size = 500_000;
            (s.gamma, s.utd) = (0.95, 0.125);
            cfg.actor.encoder = EncoderKind::Adroit128;
            cfg.run.total_env_steps = 10_000_000;
        }
    }
    protocol_eval(&mut cfg.eval, &spec.id)?;
    Ok(cfg)
}

/// DrQ-v2's difficulty tier of a DMC task (facebookresearch/drqv2 `cfgs/task/*.yaml`):
/// its frame budget, exploration schedule and, for the hard (humanoid) tasks, lr and
/// feature width.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum DrqTier {
    Easy,
    Medium,
    Hard,
}

fn drq_tier(task: &str) -> DrqTier {
    let name = entry(task).map_or(task, |e| e.name);
    const EASY: [&str; 9] = [
        "cartpole-balance",
        "cartpole-balance-sparse",
        "cartpole-swingup",
        "ball-in-cup-catch",
        "finger-spin",
        "hopper-stand",
        "pendulum-swingup",
        "walker-stand",
        "walker-walk",
    ];
    if name.starts_with("humanoid") || name.starts_with("dog") {
        DrqTier::Hard
    } else if EASY.contains(&name) {
        DrqTier::Easy
    } else {
        DrqTier::Medium
    }
}

/// DrQ-v2 preset. DMC: the published settings (facebookresearch/drqv2 `cfgs/config.yaml`:
/// lr 1e-4, batch 256, replay 1M, n-step 3, γ 0.99, τ 0.01, feature_dim 50, hidden 1024,
/// 4000 seed frames, update every 2 agent steps, action repeat 2, frame stack 3, 84x84,
/// σ clip 0.3, pad 4), with the task tier's frames and σ schedule (`cfgs/task/easy.yaml`
/// 1.1M frames / `linear(1.0,0.1,100000)`, `medium.yaml` 3.1M / 500000, `hard.yaml` 30.1M /
/// 2000000, lr 8e-5, feature_dim 100). The schedule's duration is in agent steps there
/// (`train.py` passes `global_step`), so it is ×2 (the action repeat) in env steps here.
/// walker-run uses batch 512 and n-step 1 (`cfgs/task/walker_run.yaml`).
/// Adroit and ManiSkill: DrQ-v2 publishes no settings; s2v keeps DMC's learning settings on
/// the benchmark's own images, action repeat and discount (the paper's AAC table: 0.95 and
/// 0.8) and AAC's env-step budget — a choice of s2v's, to be tuned like the others.
pub fn drqv2_preset(spec: &TaskSpec) -> Result<DrqV2Config, String> {
    let spec = &canonical_spec(spec)?;
    let mut cfg = DrqV2Config::defaults(spec);
    match benchmark(&spec.id)? {
        Benchmark::Dmc => {
            let (frames, schedule_agent_steps) = match drq_tier(&spec.id) {
                DrqTier::Easy => (1_100_000, 100_000),
                DrqTier::Medium => (3_100_000, 500_000),
                DrqTier::Hard => (30_100_000, 2_000_000),
            };
            let repeat = cfg.env.pixels.action_repeat as u64;
            cfg.run.total_env_steps = frames;
            cfg.drq.std_schedule_env_steps = schedule_agent_steps * repeat;
            if drq_tier(&spec.id) == DrqTier::Hard {
                cfg.drq.lr = 8e-5;
                cfg.actor.trunk = Some(100);
                cfg.critic_features = 100;
            }
            if spec.id == "dmc/walker-run" {
                cfg.drq.batch_size = 512;
                cfg.drq.n_step = 1;
            }
        }
        Benchmark::Adroit | Benchmark::ManiSkill => {
            let aac = aac_preset(spec)?;
            cfg.env.pixels = aac.env.pixels.clone();
            cfg.drq.gamma = aac.sac.gamma;
            cfg.run.total_env_steps = aac.run.total_env_steps;
        }
    }
    cfg.run.log_every = 5_000;
    cfg.eval.every = 20_000;
    protocol_eval(&mut cfg.eval, &spec.id)?;
    Ok(cfg)
}

/// The stage-1 PPO preset for `task` (`s2v train ppo`). What the preset does not say about
/// the env (action repeat, control mode) comes from the env config as for SAC.
pub fn ppo_preset(task: &str) -> Result<PpoParams, String> {
    let params = match benchmark(task)? {
        Benchmark::ManiSkill => ppo_maniskill(),
        Benchmark::Adroit => ppo_adroit(),
        Benchmark::Dmc => ppo_dmc(),
    };
    params.validate().map_err(|e| e.to_string())?;
    Ok(params)
}

/// The whole `s2v train ppo` config for `task`: [`ppo_preset`]'s PPO, the run, action repeat and
/// evaluation of the task's SAC preset, and a checkpoint schedule rounded up to whole rollouts.
pub fn ppo_config(task: &str) -> Result<PpoConfig, String> {
    let sac = sac_preset(task)?;
    let mut cfg = PpoConfig {
        task: sac.task.clone(),
        run: sac.run,
        env: ppo_env(task, sac.env.action_repeat)?,
        ppo: ppo_preset(&sac.task)?,
        eval: sac.eval,
    };
    // The replay-free learner has nothing to save besides its networks.
    cfg.run.save_buffer = false;
    let rollout = cfg.rollout_env_steps();
    cfg.run.checkpoint_every = cfg.run.checkpoint_every.div_ceil(rollout) * rollout;
    Ok(cfg)
}

/// The PPO env options per benchmark. ManiSkill follows ManiSkill3's PPO baseline where its
/// PickCube-v1 differs from our ManiSkill2 port: `normalized_dense` rewards (ManiSkill3's
/// default reward mode, dense / 5, so a success is worth 1 and the value targets stay near
/// the scale its gamma 0.8, 0.5 value coefficient and joint gradient clipping were tuned for)
/// and 50-step episodes (PickCube-v1's `max_episode_steps`; the port keeps ManiSkill2's 200),
/// so more of the collected steps are early, varied starts. The control mode stays the task's
/// default (`pd_ee_delta_pos`, not the baseline's `pd_joint_delta_pos`) so that the teacher
/// acts in the students' action space. Adroit and DMC: the task's own env.
fn ppo_env(task: &str, action_repeat: usize) -> Result<PpoEnvConfig, String> {
    let mut env = PpoEnvConfig {
        action_repeat,
        ..PpoEnvConfig::default()
    };
    if benchmark(task)? == Benchmark::ManiSkill {
        env.reward_mode = Some(RewardMode::NormalizedDense);
        env.time_limit = maniskill3_episode_steps(task);
    }
    Ok(env)
}

/// ManiSkill3's `max_episode_steps` of the tasks it has (PickCube-v1, StackCube-v1 50,
/// PegInsertionSide-v1 100); `None`: keep the port's 200.
fn maniskill3_episode_steps(task: &str) -> Option<usize> {
    match entry(task).ok()?.name {
        "pick-cube" | "stack-cube" => Some(50),
        "peg-insertion-side" => Some(100),
        _ => None,
    }
}

fn tanh_mlp(hidden: &[usize]) -> MlpConfig {
    MlpConfig {
        hidden: hidden.to_vec(),
        activation: Activation::Tanh,
        layer_norm: false,
    }
}

/// ManiSkill3's state PPO baseline (`examples/baselines/ppo/ppo.py` defaults, haosulab/ManiSkill):
/// gamma 0.8, gae_lambda 0.9, clip 0.2, no value clipping, ent_coef 0, vf_coef 0.5,
/// max_grad_norm 0.5, lr 3e-4 without annealing, advantage normalisation, target_kl 0.1, no
/// observation or reward normalisation, actor and critic 3x256 tanh, log-std starting at -0.5,
/// and its bootstrap at *every* done: `final_values` come from the final observation whether
/// the episode was truncated or terminated by success (`bootstrap_at_done = always`; without
/// it a success, which ends the episode, is worth less than hovering next to the goal, see
/// docs/benchmarks.md, session 6). Its trainer uses `pd_joint_delta_pos`.
///
/// **The update follows its CPU-simulation recipe** (`examples/baselines/ppo/ppo_cpu.py`, its
/// PickCube-v1 command: 16 envs x 200 steps, 8 epochs, 8 minibatches): 3200 transitions per
/// rollout, here from 64 envs x 50 steps (more episodes in flight, the same batch), in 8
/// minibatches of 400 for 8 epochs. With the bootstrap above this reached the plateau of
/// session 5's best run (eval return about 20 of 50, 670k env steps) in 384k. Neither the
/// preset nor ManiSkill3's env options (`env.goal_max_height`, `env.grasp_min_force`,
/// `env.control_mode`) has reached a success on this port yet (docs/benchmarks.md).
fn ppo_maniskill() -> PpoParams {
    PpoParams {
        num_envs: 64,
        rollout_steps: 50,
        gamma: 0.8,
        gae_lambda: 0.9,
        clip_coef: 0.2,
        clip_vloss: false,
        ent_coef: 0.0,
        vf_coef: 0.5,
        max_grad_norm: 0.5,
        update_epochs: 8,
        num_minibatches: 8,
        lr: 3e-4,
        anneal_lr: false,
        anneal_env_steps: None,
        norm_adv: true,
        norm_obs: false,
        norm_reward: false,
        target_kl: Some(0.1),
        bootstrap_at_done: BootstrapAtDone::Always,
        network: PpoNetwork {
            actor: tanh_mlp(&[256, 256, 256]),
            critic: tanh_mlp(&[256, 256, 256]),
            init_log_std: -0.5,
            actor_out_scale: 0.01,
        },
    }
}

/// DMC: CleanRL's `ppo_continuous_action.py` defaults, which it tunes for MuJoCo locomotion:
/// gamma 0.99, gae_lambda 0.95, clip 0.2 with value clipping, ent_coef 0, vf_coef 0.5,
/// max_grad_norm 0.5, 10 epochs of 32 minibatches over 2048-transition rollouts, lr 3e-4
/// annealed to 0, observation and reward normalisation, 2x64 tanh, log-std starting at 0,
/// no KL stop. **CPU choice**: the 2048 transitions come from 16 envs x 128 steps instead of
/// 1 env x 2048 (same batch and minibatch size, more envs in flight). The teacher acts at
/// DrQ's action repeat (env config), as the SAC preset, so its labels suit the students.
fn ppo_dmc() -> PpoParams {
    PpoParams {
        num_envs: 16,
        rollout_steps: 128,
        gamma: 0.99,
        gae_lambda: 0.95,
        clip_coef: 0.2,
        clip_vloss: true,
        ent_coef: 0.0,
        vf_coef: 0.5,
        max_grad_norm: 0.5,
        update_epochs: 10,
        num_minibatches: 32,
        lr: 3e-4,
        anneal_lr: true,
        anneal_env_steps: None,
        norm_adv: true,
        norm_obs: true,
        norm_reward: true,
        target_kl: None,
        bootstrap_at_done: BootstrapAtDone::Truncated,
        network: PpoNetwork {
            actor: tanh_mlp(&[64, 64]),
            critic: tanh_mlp(&[64, 64]),
            init_log_std: 0.0,
            actor_out_scale: 0.01,
        },
    }
}

/// Adroit (our choice; neither the paper nor its code trains Adroit with PPO): CleanRL's
/// MuJoCo settings for the return (gamma 0.99, gae_lambda 0.95: 100–200-step episodes with
/// a reward every step), clip 0.2, max_grad_norm 0.5, observation and reward normalisation
/// (rewards reach tens per step and the hand's joint velocities are unscaled), combined with
/// ManiSkill3's network (3x256 tanh, log-std -0.5: 24–30 action dims in [-1, 1] saturate
/// often at std 1) and its KL stop 0.1. 64 envs x 64 steps = 4096 transitions, 5 epochs of
/// 16 minibatches of 256; no annealing (the budget is often wall-clock).
fn ppo_adroit() -> PpoParams {
    PpoParams {
        num_envs: 64,
        rollout_steps: 64,
        gamma: 0.99,
        gae_lambda: 0.95,
        clip_coef: 0.2,
        clip_vloss: false,
        ent_coef: 0.0,
        vf_coef: 0.5,
        max_grad_norm: 0.5,
        update_epochs: 5,
        num_minibatches: 16,
        lr: 3e-4,
        anneal_lr: false,
        anneal_env_steps: None,
        norm_adv: true,
        norm_obs: true,
        norm_reward: true,
        target_kl: Some(0.1),
        bootstrap_at_done: BootstrapAtDone::Truncated,
        network: PpoNetwork {
            actor: tanh_mlp(&[256, 256, 256]),
            critic: tanh_mlp(&[256, 256, 256]),
            init_log_std: -0.5,
            actor_out_scale: 0.01,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_follow_the_task_prefix() {
        let cartpole = sac_preset("dmc/cartpole-swingup").unwrap();
        assert_eq!((cartpole.sac.gamma, cartpole.env.action_repeat), (0.99, 8));
        assert_eq!(sac_preset("dmc/walker-walk").unwrap().env.action_repeat, 2);
        assert_eq!(sac_preset("dmc/cheetah-run").unwrap().env.action_repeat, 4);
        assert!(sac_preset("dmc/no-such-task").is_err());
        let adroit = sac_preset("adroit/hammer").unwrap();
        assert_eq!((adroit.sac.gamma, adroit.sac.batch_size), (0.95, 1024));
        assert_eq!(adroit.sac.updates_per_burst(), 16);
        assert_eq!(sac_preset("adroit/relocate").unwrap().sac.reward_scale, 1.0);
        assert_eq!(
            sac_preset("maniskill/peg-insertion-side-v1")
                .unwrap()
                .sac
                .gamma,
            0.9
        );
        assert_eq!(
            sac_preset("maniskill/turn-faucet-v0").unwrap().sac.gamma,
            0.95
        );
        assert_eq!(sac_preset("maniskill/pick-cube-v1").unwrap().sac.gamma, 0.8);
        assert!(sac_preset("gym/whatever")
            .unwrap_err()
            .contains("unknown task 'gym/whatever'"));
        // ManiSkill2's own names are not ids: a clear error, not a silent default gamma.
        assert!(sac_preset("maniskill/PegInsertionSide").is_err());
    }

    #[test]
    fn presets_hold_the_canonical_id_of_an_alias() {
        assert_eq!(
            sac_preset("adroit/hammer").unwrap().task,
            "adroit/hammer-v1"
        );
        let mut spec = s2v_envs::make("adroit/pen").unwrap().spec().clone();
        assert_eq!(spec.id, "adroit/pen-v1");
        spec.id = "adroit/pen".into();
        assert_eq!(dagger_preset(&spec).unwrap().task, "adroit/pen-v1");
        assert_eq!(aac_preset(&spec).unwrap().task, "adroit/pen-v1");
        spec.id = "adroit/pne".into();
        assert!(dagger_preset(&spec)
            .unwrap_err()
            .contains("did you mean 'adroit/pen-v1'"));
    }

    #[test]
    fn visual_presets_follow_the_paper_tables() {
        let spec = |id: &str| s2v_envs::make(id).unwrap().spec().clone();
        let walker = spec("dmc/walker-run");
        let d = dagger_preset(&walker).unwrap();
        assert_eq!(
            (
                d.dagger.n_collect,
                d.dagger.batch_size,
                d.dagger.bc_threshold
            ),
            (2000, 100, 0.025)
        );
        assert_eq!(d.student.encoder, EncoderKind::Dmc84);
        assert_eq!((d.env.pixels.width, d.env.pixels.frame_stack), (84, 3));
        let a = aac_preset(&walker).unwrap();
        assert_eq!(
            (a.sac.gamma, a.sac.batch_size, a.sac.utd),
            (0.99, 512, 0.25)
        );
        let hammer = spec("adroit/hammer-v1");
        let d = dagger_preset(&hammer).unwrap();
        assert_eq!(
            (d.dagger.batch_size, d.dagger.utd, d.dagger.bc_threshold),
            (512, 0.5, 0.1)
        );
        assert_eq!(aac_preset(&hammer).unwrap().sac.utd, 0.125);
        let drawer = spec("maniskill/open-cabinet-drawer-v1");
        let d = dagger_preset(&drawer).unwrap();
        assert_eq!((d.dagger.buffer_size, d.dagger.batch_size), (60_000, 64));
        assert_eq!(d.student.encoder, EncoderKind::ManiskillPanoramic);
        // The mobile tasks' image modes give no state prefix: images only.
        assert!(!d.student.state_input && !aac_preset(&drawer).unwrap().actor.state_input);
        let cube = spec("maniskill/pick-cube-v1");
        let d = dagger_preset(&cube).unwrap();
        assert_eq!(d.student.encoder, EncoderKind::ManiskillRgbd64);
        assert!(
            d.student.state_input,
            "ManiSkill's rgbd state beside the images"
        );
        let a = aac_preset(&cube).unwrap();
        assert_eq!(
            (a.sac.gamma, a.sac.buffer_size, a.actor.encoder),
            (0.8, 500_000, EncoderKind::AacManiskill)
        );
        assert!(a.actor.state_input);
        assert!(!aac_preset(&walker).unwrap().actor.state_input);
        assert!(!dagger_preset(&hammer).unwrap().student.state_input);
    }
}

#[cfg(test)]
mod ppo_tests {
    use super::*;

    #[test]
    fn ppo_presets_follow_the_benchmark() {
        let ms = ppo_preset("maniskill/pick-cube-v1").unwrap();
        assert_eq!(
            (ms.gamma, ms.gae_lambda, ms.target_kl),
            (0.8, 0.9, Some(0.1))
        );
        assert_eq!(ms.minibatch_size(), 400, "ppo_cpu.py's 16 x 200 / 8");
        assert_eq!((ms.batch_size(), ms.update_epochs), (3200, 8));
        assert_eq!(ms.bootstrap_at_done, BootstrapAtDone::Always);
        assert_eq!(
            ppo_preset("adroit/door-v1").unwrap().bootstrap_at_done,
            BootstrapAtDone::Truncated
        );
        let dmc = ppo_preset("dmc/cartpole-balance").unwrap();
        assert_eq!((dmc.batch_size(), dmc.minibatch_size()), (2048, 64));
        assert!(dmc.norm_obs && dmc.norm_reward && dmc.anneal_lr);
        let adroit = ppo_preset("adroit/door-v1").unwrap();
        assert_eq!(adroit.gamma, 0.99);
        // ManiSkill3's episode lengths and normalised rewards; the task's own control mode.
        let pick = ppo_config("maniskill/pick-cube-v1").unwrap().env;
        assert_eq!(
            (pick.reward_mode, pick.time_limit, pick.control_mode),
            (Some(RewardMode::NormalizedDense), Some(50), None)
        );
        let peg = ppo_config("maniskill/peg-insertion-side-v1").unwrap().env;
        assert_eq!(peg.time_limit, Some(100));
        let faucet = ppo_config("maniskill/turn-faucet-v0").unwrap().env;
        assert_eq!(faucet.time_limit, None);
        let cartpole = ppo_config("dmc/cartpole-balance").unwrap().env;
        assert_eq!((cartpole.reward_mode, cartpole.time_limit), (None, None));
        let mut wrong = ppo_config("dmc/cartpole-balance").unwrap();
        wrong.env.reward_mode = Some(RewardMode::Sparse);
        let err = s2v_learn::toml_config::TomlConfig::validate(&wrong)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("env.reward_mode") && err.contains("dmc/cartpole-balance"),
            "{err}"
        );
        assert!(ppo_preset("gym/whatever").unwrap_err().contains("prefix"));
    }

    #[test]
    fn drqv2_presets_follow_the_published_tiers() {
        let spec = |id: &str| s2v_envs::make(id).unwrap().spec().clone();
        let swingup = drqv2_preset(&spec("dmc/cartpole-swingup")).unwrap();
        assert_eq!(swingup.env.pixels.action_repeat, 2);
        assert_eq!(swingup.env.pixels.frame_stack, 3);
        assert_eq!(
            (swingup.env.pixels.width, swingup.env.pixels.height),
            (84, 84)
        );
        // easy: 1.1M frames, sigma over 100k agent steps = 200k env steps at repeat 2.
        assert_eq!(swingup.run.total_env_steps, 1_100_000);
        assert_eq!(swingup.drq.std_schedule_env_steps, 200_000);
        assert_eq!((swingup.drq.n_step, swingup.drq.batch_size), (3, 256));
        let walker = drqv2_preset(&spec("dmc/walker-run")).unwrap();
        assert_eq!((walker.drq.n_step, walker.drq.batch_size), (1, 512));
        assert_eq!(walker.drq.std_schedule_env_steps, 1_000_000);
        let humanoid = drqv2_preset(&spec("dmc/humanoid-walk")).unwrap();
        assert_eq!((humanoid.drq.lr, humanoid.actor.trunk), (8e-5, Some(100)));
        assert_eq!(humanoid.critic_features, 100);
        let pen = drqv2_preset(&spec("adroit/pen-v1")).unwrap();
        assert_eq!(pen.drq.gamma, 0.95);
        assert_eq!(
            pen.env.pixels,
            aac_preset(&spec("adroit/pen-v1")).unwrap().env.pixels
        );
        for p in [&swingup, &walker, &humanoid, &pen] {
            s2v_learn::toml_config::TomlConfig::validate(p).unwrap();
        }
    }

    #[test]
    fn every_preset_evaluates_on_enough_episodes_and_points_in_the_asymptotic_window() {
        let spec = |id: &str| s2v_envs::make(id).unwrap().spec().clone();
        for (task, want) in [
            ("dmc/cartpole-swingup", 10),
            ("adroit/door-v1", 20),
            ("maniskill/pick-cube-v1", 20),
        ] {
            let s = spec(task);
            let evals = [
                sac_preset(task).unwrap().eval,
                ppo_config(task).unwrap().eval,
                dagger_preset(&s).unwrap().eval,
                aac_preset(&s).unwrap().eval,
                drqv2_preset(&s).unwrap().eval,
            ];
            let got: Vec<(usize, usize)> =
                evals.iter().map(|e| (e.episodes, e.final_points)).collect();
            assert_eq!(got, [(want, FINAL_EVAL_POINTS); 5], "{task}");
        }
    }
}
