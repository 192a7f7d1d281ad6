//! The toy reaching task PPO learns in seconds, its config and a run-loop trainer (shared by
//! `ppo_math.rs` and `ppo_budget.rs`).

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use s2v_envs::{
    CameraInfo, Env, EnvError, EnvFactory, ImageSpec, Observation, PhysicsState, Pixels, TaskSpec,
    TimeStep,
};
use s2v_learn::algos::ppo::{BootstrapAtDone, PpoAgent, PpoNetwork, PpoParams};
use s2v_learn::algos::ppo::{PpoConfig, PpoEnvConfig, PpoTeacher};
use s2v_learn::algos::sac::AgentShape;
use s2v_learn::nets::{Activation, MlpConfig};
use s2v_learn::run_loop::{self, RunOptions, RunSummary};

pub const EPISODE: usize = 20;

/// State (x, g): position and goal, both drawn from U(−1, 1) at reset. x ← clamp(x + 0.25 a,
/// ±1.5); reward −|x − g|; terminated once |x − g| < 0.05 (so reaching early saves the
/// penalties that would follow); truncated after 20 steps. Standing still returns about
/// −20 · E|x − g| ≈ −13; moving straight to the goal about −1.5.
struct Reach {
    spec: TaskSpec,
    x: f64,
    g: f64,
    t: usize,
}

pub fn reach_spec() -> TaskSpec {
    TaskSpec {
        id: "test/reach-1d".into(),
        state_dim: 2,
        action_dim: 1,
        action_low: vec![-1.0],
        action_high: vec![1.0],
        episode_len: EPISODE,
        control_timestep: 0.01,
        substeps: 1,
        cameras: vec![CameraInfo {
            name: "none".into(),
            index: 0,
        }],
        default_image: ImageSpec {
            width: 1,
            height: 1,
            cameras: vec![],
            depth: false,
            frame_stack: 1,
            action_repeat: 1,
        },
        reports_success: false,
        visual_state_dim: 0,
        description: "1-D reaching toy".into(),
    }
}

impl Reach {
    fn obs(&self) -> Observation {
        Observation {
            state: vec![self.x, self.g],
            pixels: None,
        }
    }
}

impl Env for Reach {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }
    fn reset(&mut self, seed: u64) -> Result<TimeStep, EnvError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.x = rng.gen_range(-1.0..1.0);
        self.g = rng.gen_range(-1.0..1.0);
        self.t = 0;
        Ok(TimeStep {
            obs: self.obs(),
            ..Default::default()
        })
    }
    fn step_state_only(&mut self, action: &[f64]) -> Result<TimeStep, EnvError> {
        self.x = (self.x + 0.25 * action[0].clamp(-1.0, 1.0)).clamp(-1.5, 1.5);
        self.t += 1;
        let dist = (self.x - self.g).abs();
        let terminated = dist < 0.05;
        Ok(TimeStep {
            obs: self.obs(),
            reward: -dist,
            terminated,
            truncated: !terminated && self.t >= EPISODE,
            success: None,
        })
    }
    fn render(&mut self) -> Result<Option<Pixels>, EnvError> {
        Ok(None)
    }
    fn physics_state(&self) -> PhysicsState {
        PhysicsState::default()
    }
    fn task_state(&self) -> serde_json::Value {
        serde_json::Value::Null
    }
}

pub fn reach_factory() -> EnvFactory {
    Arc::new(|_| {
        Ok(Box::new(Reach {
            spec: reach_spec(),
            x: 0.0,
            g: 0.0,
            t: 0,
        }) as Box<dyn Env>)
    })
}

pub fn toy_params() -> PpoParams {
    let mlp = MlpConfig {
        hidden: vec![32, 32],
        activation: Activation::Tanh,
        layer_norm: false,
    };
    PpoParams {
        num_envs: 16,
        rollout_steps: 32,
        gamma: 0.9,
        gae_lambda: 0.95,
        clip_coef: 0.2,
        clip_vloss: true,
        ent_coef: 0.0,
        vf_coef: 0.5,
        max_grad_norm: 0.5,
        update_epochs: 4,
        num_minibatches: 4,
        lr: 3e-3,
        anneal_lr: true,
        anneal_env_steps: None,
        norm_adv: true,
        norm_obs: true,
        norm_reward: true,
        target_kl: None,
        bootstrap_at_done: BootstrapAtDone::Truncated,
        network: PpoNetwork {
            actor: mlp.clone(),
            critic: mlp,
            init_log_std: 0.0,
            actor_out_scale: 0.01,
        },
    }
}

pub fn shape() -> AgentShape {
    AgentShape {
        obs_dim: 2,
        action_low: vec![-1.0],
        action_high: vec![1.0],
    }
}

/// A PPO teacher config on the toy task, for the shared run loop.
pub fn toy_config(total_env_steps: u64) -> PpoConfig {
    let mut run = s2v_learn::config::RunConfig::defaults();
    run.total_env_steps = total_env_steps;
    run.threads = 1;
    run.env_threads = 1;
    run.progress = false;
    run.save_buffer = false;
    run.log_every = 512;
    run.checkpoint_every = 0;
    PpoConfig {
        task: "test/reach-1d".into(),
        run,
        env: PpoEnvConfig {
            action_repeat: 1,
            ..PpoEnvConfig::default()
        },
        ppo: toy_params(),
        eval: s2v_learn::config::EvalConfig {
            every: 0,
            episodes: 4,
            seed_offset: 1_000_000,
            final_points: 0,
            background: false,
        },
    }
}

/// Trains through the shared run loop (`s2v train ppo`'s path) and returns the agent.
pub fn train(cfg: PpoConfig, dir: &std::path::Path) -> (RunSummary, PpoAgent) {
    let mut o = RunOptions::new(cfg, dir);
    o.factory = Some(reach_factory());
    let (summary, teacher) = run_loop::run::<PpoTeacher>(o).unwrap();
    (summary, teacher.agent)
}
