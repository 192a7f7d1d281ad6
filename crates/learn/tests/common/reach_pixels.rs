//! `test/reach-pixels`, the toy pixel task of the visual-RL learning checks
//! (`baseline_learning.rs` for AAC, `drqv2_learning.rs` for DrQ-v2): a point on a line, x in
//! [-1, 1], starts at a random place and moves by 0.25 · action each step; the reward is
//! 1 − |x| for 16 steps. The actor sees only a 16×16 image with one bright column at x, so to
//! score it must read the column's place and push toward the centre.

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use s2v_envs::{
    CameraInfo, Env, EnvError, EnvFactory, ImageSpec, Observation, PhysicsState, Pixels, TaskSpec,
    TimeStep,
};

pub const SIZE: usize = 16;
pub const EPISODE: usize = 16;

pub fn spec() -> TaskSpec {
    TaskSpec {
        id: "test/reach-pixels".into(),
        state_dim: 1,
        action_dim: 1,
        action_low: vec![-1.0],
        action_high: vec![1.0],
        episode_len: EPISODE,
        control_timestep: 0.01,
        substeps: 1,
        cameras: vec![CameraInfo {
            name: "line".into(),
            index: 0,
        }],
        default_image: ImageSpec {
            width: SIZE,
            height: SIZE,
            cameras: vec!["line".into()],
            depth: false,
            frame_stack: 1,
            action_repeat: 1,
        },
        reports_success: false,
        visual_state_dim: 0,
        description: "1-D reach seen as a bright column".into(),
    }
}

struct ReachPixels {
    spec: TaskSpec,
    x: f64,
    t: usize,
}

impl ReachPixels {
    fn obs(&self) -> Observation {
        Observation {
            state: vec![self.x],
            pixels: None,
        }
    }
}

impl Env for ReachPixels {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }
    fn reset(&mut self, seed: u64) -> Result<TimeStep, EnvError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        // Away from the centre, so that standing still scores poorly.
        let side = if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
        self.x = side * rng.gen_range(0.5..1.0);
        self.t = 0;
        let mut ts = TimeStep {
            obs: self.obs(),
            ..Default::default()
        };
        ts.obs.pixels = self.render()?;
        Ok(ts)
    }
    fn step_state_only(&mut self, action: &[f64]) -> Result<TimeStep, EnvError> {
        self.x = (self.x + 0.25 * action[0].clamp(-1.0, 1.0)).clamp(-1.0, 1.0);
        self.t += 1;
        Ok(TimeStep {
            obs: self.obs(),
            reward: 1.0 - self.x.abs(),
            terminated: false,
            truncated: self.t >= EPISODE,
            success: None,
        })
    }
    fn render(&mut self) -> Result<Option<Pixels>, EnvError> {
        let column = (((self.x + 1.0) / 2.0) * (SIZE - 1) as f64).round() as usize;
        let mut rgb = vec![0u8; 3 * SIZE * SIZE];
        for c in 0..3 {
            for row in 0..SIZE {
                rgb[c * SIZE * SIZE + row * SIZE + column] = 255;
            }
        }
        Ok(Some(Pixels {
            width: SIZE,
            height: SIZE,
            rgb,
            depth_m: vec![],
        }))
    }
    fn physics_state(&self) -> PhysicsState {
        PhysicsState::default()
    }
    fn task_state(&self) -> serde_json::Value {
        serde_json::json!({ "x": self.x })
    }
}

pub fn factory() -> EnvFactory {
    Arc::new(|_| {
        Ok(Box::new(ReachPixels {
            spec: spec(),
            x: 0.0,
            t: 0,
        }) as Box<dyn Env>)
    })
}

/// Mean return of uniform random actions over the evaluation episodes' seeds.
pub fn random_return(episodes: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let mut env = factory()(0).unwrap();
    let mut total = 0.0;
    for e in 0..episodes {
        env.reset(5_000 + e).unwrap();
        for _ in 0..EPISODE {
            total += env.step(&[rng.gen_range(-1.0..=1.0)]).unwrap().reward;
        }
    }
    total / episodes as f64
}
