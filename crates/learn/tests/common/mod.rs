//! Shared pieces of the learning tests: a hand-built two-state MDP and tiny configs.

#![allow(dead_code)]

pub mod reach;
pub mod reach_pixels;

use std::sync::Arc;

use s2v_envs::{
    CameraInfo, Env, EnvError, EnvFactory, ImageSpec, Observation, PhysicsState, Pixels, TaskSpec,
    TimeStep,
};
use s2v_learn::algos::sac::SacConfig;
use s2v_learn::nets::{Activation, MlpConfig};

/// How the two-state MDP ends its episodes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Ending {
    Terminate,
    Truncate,
}

/// A -> B (reward 0), B -> A (reward 1), and the episode ends on leaving B. With truncation
/// the values are V(B) = 1 / (1 - g^2), V(A) = g V(B); with termination V(B) = 1, V(A) = g.
pub struct TwoState {
    spec: TaskSpec,
    at_b: bool,
    ending: Ending,
}

pub fn two_state_spec(id: &str) -> TaskSpec {
    TaskSpec {
        id: id.to_string(),
        state_dim: 2,
        action_dim: 1,
        action_low: vec![-1.0],
        action_high: vec![1.0],
        episode_len: 2,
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
        description: "two-state test MDP".into(),
    }
}

impl TwoState {
    pub fn new(ending: Ending) -> Self {
        Self {
            spec: two_state_spec("test/two-state"),
            at_b: false,
            ending,
        }
    }
    fn obs(&self) -> Observation {
        Observation {
            state: if self.at_b {
                vec![0.0, 1.0]
            } else {
                vec![1.0, 0.0]
            },
            pixels: None,
        }
    }
}

impl Env for TwoState {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }
    fn reset(&mut self, _seed: u64) -> Result<TimeStep, EnvError> {
        self.at_b = false;
        Ok(TimeStep {
            obs: self.obs(),
            ..Default::default()
        })
    }
    fn step_state_only(&mut self, _action: &[f64]) -> Result<TimeStep, EnvError> {
        let from_b = self.at_b;
        self.at_b = !self.at_b;
        Ok(TimeStep {
            obs: self.obs(),
            reward: if from_b { 1.0 } else { 0.0 },
            terminated: from_b && self.ending == Ending::Terminate,
            truncated: from_b && self.ending == Ending::Truncate,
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

pub fn two_state_factory(ending: Ending) -> EnvFactory {
    Arc::new(move |_| Ok(Box::new(TwoState::new(ending)) as Box<dyn Env>))
}

/// A small, fast config: tiny nets, one torch thread, no progress bar.
pub fn tiny_config(task: &str) -> SacConfig {
    let mut cfg = SacConfig::defaults(task);
    let mlp = MlpConfig {
        hidden: vec![32, 32],
        activation: Activation::Relu,
        layer_norm: false,
    };
    cfg.network.actor = mlp.clone();
    cfg.network.critic = mlp;
    cfg.run.threads = 1;
    cfg.run.env_threads = 1;
    cfg.run.progress = false;
    cfg.env.num_envs = 2;
    cfg.sac.batch_size = 32;
    cfg.sac.buffer_size = 10_000;
    cfg.sac.learning_starts = 100;
    cfg.sac.training_freq = 4;
    cfg.sac.utd = 0.5;
    cfg.eval.episodes = 2;
    cfg
}
