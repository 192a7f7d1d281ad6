//! A learning check of the visual-RL baseline that can fail (issue 29 item 4): a tiny AAC run
//! on a toy pixel task, on fixed seeds, must end well above a random policy. "It trains"
//! (finite losses) would not catch an actor that stopped learning; this does — with
//! `sac.lr_actor` set to (nearly) 0 it fails.
//!
//! The task, `test/reach-pixels`: a point on a line, x in [-1, 1], starts at a random place
//! and moves by 0.25 · action each step; the reward is 1 − |x| for 16 steps. The actor sees
//! only a 16×16 image with one bright column at x (the critics see x), so to score it must
//! read the column's place and push toward the centre.

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use s2v_envs::{
    CameraInfo, Env, EnvError, EnvFactory, ImageSpec, Observation, PhysicsState, Pixels, TaskSpec,
    TimeStep,
};
use s2v_learn::aac::{train_aac, AacConfig};
use s2v_learn::encoders::EncoderKind;
use s2v_learn::run_loop::RunOptions;

const SIZE: usize = 16;
const EPISODE: usize = 16;

fn spec() -> TaskSpec {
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

fn factory() -> EnvFactory {
    Arc::new(|_| {
        Ok(Box::new(ReachPixels {
            spec: spec(),
            x: 0.0,
            t: 0,
        }) as Box<dyn Env>)
    })
}

/// Mean return of uniform random actions over the evaluation episodes' seeds.
fn random_return(episodes: u64) -> f64 {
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

fn config(seed: u64) -> AacConfig {
    let mut cfg = AacConfig::defaults(&spec());
    cfg.run.seed = seed;
    cfg.run.total_env_steps = 3_000;
    cfg.run.threads = 1;
    cfg.run.env_threads = 1;
    cfg.run.progress = false;
    cfg.run.checkpoint_every = 0;
    cfg.run.log_every = 1_000;
    cfg.env.num_envs = 4;
    cfg.actor.encoder = EncoderKind::Tiny;
    cfg.actor.head.hidden = vec![64];
    cfg.critic.hidden = vec![64, 64];
    cfg.sac.gamma = 0.9;
    cfg.sac.batch_size = 64;
    cfg.sac.buffer_size = 5_000;
    cfg.sac.learning_starts = 256;
    cfg.sac.training_freq = 4;
    cfg.sac.utd = 0.5;
    cfg.sac.lr_actor = 1e-3;
    cfg.sac.lr_critic = 1e-3;
    cfg.eval.every = 0;
    cfg.eval.episodes = 16;
    cfg
}

fn final_return(cfg: AacConfig) -> f64 {
    let tmp = tempfile::tempdir().unwrap();
    let mut o = RunOptions::new(cfg, tmp.path().join("aac"));
    o.factory = Some(factory());
    let (summary, _) = train_aac(o).unwrap();
    summary.last_eval.expect("a final evaluation").mean_return
}

#[test]
fn aac_learns_a_toy_pixel_task_well_above_random() {
    tch::set_num_threads(1);
    let random = random_return(16);
    // Reaching the centre in 2-4 steps and staying there scores about 12-13 of 16.
    let margin = 3.0;
    for seed in [0, 1] {
        let learned = final_return(config(seed));
        eprintln!("seed {seed}: AAC {learned:.2} vs random {random:.2}");
        assert!(
            learned > random + margin,
            "seed {seed}: AAC's final return {learned:.2} is not above random {random:.2} + {margin}"
        );
    }
}
