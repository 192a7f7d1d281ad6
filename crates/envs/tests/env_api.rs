//! The environment contract, exercised on dm_control's cartpole.

use std::cell::Cell;
use std::rc::Rc;
use std::sync::Arc;

use s2v_envs::{
    episode_seed, make, make_with, ActionRepeat, Env, EnvError, EnvFactory, EnvOptions, FrameStack,
    PhysicsState, PixelConfig, Pixels, TaskSpec, TimeStep, VecEnv,
};
use s2v_sim::VisualPreset;

const TASK: &str = "dmc/cartpole-swingup";

fn pixels(size: usize) -> PixelConfig {
    PixelConfig {
        width: size,
        height: size,
        cameras: vec![],
        depth: false,
        preset: VisualPreset::Fast,
    }
}

/// A deterministic, seed-free action sequence.
fn action(t: usize, dim: usize) -> Vec<f64> {
    (0..dim)
        .map(|i| ((t * 7 + i * 3) as f64 * 0.37).sin())
        .collect()
}

#[test]
fn spec_matches_dm_control() {
    let env = make(TASK).unwrap();
    let spec = env.spec();
    assert_eq!(
        (spec.state_dim, spec.action_dim, spec.episode_len),
        (5, 1, 1000)
    );
    assert_eq!(
        (spec.action_low.clone(), spec.action_high.clone()),
        (vec![-1.0], vec![1.0])
    );
    assert!((spec.control_timestep - 0.01).abs() < 1e-12);
    assert!(!spec.reports_success);
    assert_eq!(spec.cameras[0].name, "fixed");
}

#[test]
fn unknown_task_lists_known_ones() {
    let err = make("dmc/nope").err().unwrap().to_string();
    assert!(err.contains("dmc/nope") && err.contains(TASK), "{err}");
}

#[test]
fn bad_actions_are_rejected_with_the_task_named() {
    let mut env = make(TASK).unwrap();
    let err = env.step(&[0.0]).unwrap_err();
    assert!(matches!(err, EnvError::NotReset { .. }), "{err}");
    env.reset(0).unwrap();
    for bad in [vec![], vec![0.0, 0.0], vec![f64::NAN], vec![f64::INFINITY]] {
        let err = env.step(&bad).unwrap_err();
        assert!(
            matches!(err, EnvError::InvalidAction { .. }),
            "{bad:?}: {err}"
        );
        assert!(err.to_string().contains(TASK));
    }
    // The env is still usable after a rejected action.
    assert!(env.step(&[0.5]).is_ok());
}

#[test]
fn same_seed_same_trajectory_and_pixels_other_seed_differs() {
    let run = |seed: u64| {
        let mut env = make_with(
            TASK,
            &EnvOptions {
                pixels: Some(pixels(32)),
                ..Default::default()
            },
        )
        .unwrap();
        let mut out = vec![env.reset(seed).unwrap()];
        for t in 0..20 {
            out.push(env.step(&action(t, 1)).unwrap());
        }
        out
    };
    let a = run(3);
    assert_eq!(a, run(3));
    let b = run(4);
    assert_ne!(a[0].obs.state, b[0].obs.state);
    let p = a[20].obs.pixels.as_ref().unwrap();
    assert_eq!((p.width, p.height, p.rgb.len()), (32, 32, 3 * 32 * 32));
}

#[test]
fn state_only_env_renders_nothing() {
    let mut env = make(TASK).unwrap();
    assert!(env.reset(0).unwrap().obs.pixels.is_none());
    assert!(env.step(&[0.1]).unwrap().obs.pixels.is_none());
    assert!(env.render().unwrap().is_none());
}

#[test]
fn episodes_truncate_at_the_time_limit_and_never_terminate() {
    let mut env = make(TASK).unwrap();
    env.reset(1).unwrap();
    for t in 0..1000 {
        let ts = env.step(&action(t, 1)).unwrap();
        assert!(!ts.terminated);
        assert_eq!(ts.truncated, t == 999, "step {t}");
        assert!(ts.reward >= 0.0 && ts.reward <= 1.0);
    }
    assert!(matches!(env.step(&[0.0]), Err(EnvError::NotReset { .. })));
}

/// Counts what a wrapper asks of the env below it.
struct Probe {
    spec: TaskSpec,
    t: usize,
    end_at: usize,
    inner_steps: Rc<Cell<usize>>,
    renders: Rc<Cell<usize>>,
}

impl Env for Probe {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }
    fn reset(&mut self, _seed: u64) -> Result<TimeStep, EnvError> {
        self.t = 0;
        let pixels = self.render()?;
        Ok(TimeStep {
            obs: s2v_envs::Observation {
                state: vec![0.0],
                pixels,
            },
            ..Default::default()
        })
    }
    fn step_state_only(&mut self, _a: &[f64]) -> Result<TimeStep, EnvError> {
        self.t += 1;
        self.inner_steps.set(self.inner_steps.get() + 1);
        Ok(TimeStep {
            obs: s2v_envs::Observation {
                state: vec![self.t as f64],
                pixels: None,
            },
            reward: 1.0,
            terminated: self.t == self.end_at,
            ..Default::default()
        })
    }
    fn render(&mut self) -> Result<Option<Pixels>, EnvError> {
        self.renders.set(self.renders.get() + 1);
        Ok(Some(Pixels {
            width: 1,
            height: 1,
            rgb: vec![self.t as u8; 3],
            depth_m: vec![],
        }))
    }
    fn physics_state(&self) -> PhysicsState {
        PhysicsState::default()
    }
    fn task_state(&self) -> serde_json::Value {
        serde_json::Value::Null
    }
}

fn probe(end_at: usize) -> (Probe, Rc<Cell<usize>>, Rc<Cell<usize>>) {
    let spec = make(TASK).unwrap().spec().clone();
    let (steps, renders) = (Rc::new(Cell::new(0)), Rc::new(Cell::new(0)));
    (
        Probe {
            spec,
            t: 0,
            end_at,
            inner_steps: steps.clone(),
            renders: renders.clone(),
        },
        steps,
        renders,
    )
}

#[test]
fn action_repeat_steps_k_times_renders_once_and_stops_at_termination() {
    let (p, steps, renders) = probe(10);
    let mut env = ActionRepeat::new(p, 4).unwrap();
    assert_eq!(env.spec().episode_len, 250);
    assert!((env.spec().control_timestep - 0.04).abs() < 1e-12);
    env.reset(0).unwrap();
    renders.set(0);
    let ts = env.step(&[0.0]).unwrap();
    assert_eq!((steps.get(), renders.get(), ts.reward), (4, 1, 4.0));
    assert_eq!(
        ts.obs.pixels.unwrap().rgb[0],
        4,
        "pixels show the state after the repeat"
    );
    env.step(&[0.0]).unwrap();
    // The episode terminates at inner step 10: the third agent step stops after 2 repeats.
    let ts = env.step(&[0.0]).unwrap();
    assert!(ts.terminated);
    assert_eq!((steps.get(), renders.get(), ts.reward), (10, 3, 2.0));
}

#[test]
fn action_repeat_on_cartpole_equals_manual_repetition() {
    let mut plain = make(TASK).unwrap();
    let mut repeated = make_with(
        TASK,
        &EnvOptions {
            action_repeat: 8,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(repeated.spec().episode_len, 125);
    plain.reset(5).unwrap();
    repeated.reset(5).unwrap();
    for t in 0..125 {
        let a = action(t, 1);
        let mut reward = 0.0;
        let mut last = TimeStep::default();
        for _ in 0..8 {
            last = plain.step(&a).unwrap();
            reward += last.reward;
        }
        let ts = repeated.step(&a).unwrap();
        assert_eq!(ts.obs.state, last.obs.state);
        assert!((ts.reward - reward).abs() < 1e-12);
        assert_eq!(ts.truncated, t == 124);
    }
}

#[test]
fn frame_stack_fills_at_reset_then_shifts_oldest_first() {
    let (p, _, _) = probe(1000);
    let mut env = FrameStack::new(p, 3).unwrap();
    let first = env.reset(0).unwrap().obs.pixels.unwrap();
    assert_eq!(first.rgb, vec![0; 9], "reset repeats the first frame");
    let after_one = env.step(&[0.0]).unwrap().obs.pixels.unwrap();
    assert_eq!(after_one.rgb, vec![0, 0, 0, 0, 0, 0, 1, 1, 1]);
    env.step(&[0.0]).unwrap();
    let after_three = env.step(&[0.0]).unwrap().obs.pixels.unwrap();
    assert_eq!(after_three.rgb, vec![1, 1, 1, 2, 2, 2, 3, 3, 3]);
    assert_eq!(after_three.rgb_channels(), 9);
}

#[test]
fn frame_stack_on_cartpole_concatenates_the_rendered_frames() {
    let opts = EnvOptions {
        pixels: Some(pixels(16)),
        ..Default::default()
    };
    let mut single = make_with(TASK, &opts).unwrap();
    let mut stacked = make_with(
        TASK,
        &EnvOptions {
            frame_stack: 3,
            ..opts
        },
    )
    .unwrap();
    let mut frames = vec![single.reset(2).unwrap().obs.pixels.unwrap().rgb];
    let s0 = stacked.reset(2).unwrap().obs.pixels.unwrap();
    assert_eq!(
        s0.rgb,
        [frames[0].clone(), frames[0].clone(), frames[0].clone()].concat()
    );
    for t in 0..4 {
        frames.push(single.step(&action(t, 1)).unwrap().obs.pixels.unwrap().rgb);
        let s = stacked.step(&action(t, 1)).unwrap().obs.pixels.unwrap();
        // The newest three frames, the first one repeated while fewer exist.
        let n = frames.len() as isize;
        let expect: Vec<u8> = (n - 3..n)
            .flat_map(|k| frames[k.max(0) as usize].clone())
            .collect();
        assert_eq!(s.rgb, expect, "step {t}");
    }
}

fn cartpole_factory(options: EnvOptions) -> EnvFactory {
    Arc::new(move |_i| make_with(TASK, &options))
}

/// N sequential envs, seeded and auto-reset exactly as `VecEnv` promises.
fn sequential_reference(
    options: &EnvOptions,
    n: usize,
    base: u64,
    steps: usize,
) -> Vec<Vec<TimeStep>> {
    (0..n)
        .map(|i| {
            let mut env = make_with(TASK, options).unwrap();
            let mut episode = 0;
            let mut out = vec![env.reset(episode_seed(base, i, episode)).unwrap()];
            for t in 0..steps {
                let mut ts = env.step(&action(t * n + i, 1)).unwrap();
                if ts.done() {
                    episode += 1;
                    let next = env.reset(episode_seed(base, i, episode)).unwrap();
                    ts.obs.state = next.obs.state; // the batch shows the new episode's first obs
                    ts.obs.pixels = next.obs.pixels;
                }
                out.push(ts);
            }
            out
        })
        .collect()
}

#[test]
fn vec_env_equals_sequential_envs_across_auto_resets_for_any_thread_count() {
    // Action repeat 8 makes episodes 125 agent steps, so 130 steps cross a boundary.
    let options = EnvOptions {
        action_repeat: 8,
        ..Default::default()
    };
    let (n, steps, base) = (3, 130, 42);
    let reference = sequential_reference(&options, n, base, steps);
    for threads in [1, 2] {
        let mut venv = VecEnv::new(cartpole_factory(options.clone()), n, threads, base).unwrap();
        let reset = venv.reset().unwrap();
        for (i, episode) in reference.iter().enumerate() {
            let row: Vec<f32> = episode[0].obs.state.iter().map(|&x| x as f32).collect();
            assert_eq!(&reset.states[i * 5..(i + 1) * 5], row.as_slice());
        }
        let mut finished = 0;
        for t in 0..steps {
            let actions: Vec<f64> = (0..n).flat_map(|i| action(t * n + i, 1)).collect();
            let batch = venv.step(&actions).unwrap();
            for (i, episode) in reference.iter().enumerate() {
                let r = &episode[t + 1];
                let row: Vec<f32> = r.obs.state.iter().map(|&x| x as f32).collect();
                assert_eq!(
                    &batch.states[i * 5..(i + 1) * 5],
                    row.as_slice(),
                    "threads {threads} env {i} step {t}"
                );
                assert_eq!(batch.rewards[i], r.reward);
                assert_eq!(batch.truncated[i], r.truncated);
                assert_eq!(batch.final_obs[i].is_some(), r.truncated);
            }
            finished += batch.episodes.len();
            for e in &batch.episodes {
                assert_eq!(e.length, 125);
            }
        }
        assert_eq!(finished, n, "each env finished exactly one episode");
    }
}

#[test]
fn vec_env_with_pixels_on_two_threads_matches_one_thread() {
    let options = EnvOptions {
        pixels: Some(pixels(16)),
        frame_stack: 2,
        ..Default::default()
    };
    let mut runs = Vec::new();
    for threads in [1, 2] {
        let mut venv = VecEnv::new(cartpole_factory(options.clone()), 2, threads, 7).unwrap();
        let mut frames = vec![venv.reset().unwrap().pixels.unwrap()];
        for t in 0..5 {
            frames.push(
                venv.step(&[action(t, 1), action(t + 100, 1)].concat())
                    .unwrap()
                    .pixels
                    .unwrap(),
            );
        }
        runs.push(frames);
    }
    assert_eq!(runs[0], runs[1]);
    assert_eq!(runs[0][5][0].rgb.len(), 2 * 3 * 16 * 16);
}

#[test]
fn vec_env_rejects_a_wrong_batch_and_reports_env_errors() {
    let mut venv = VecEnv::new(cartpole_factory(EnvOptions::default()), 2, 2, 0).unwrap();
    venv.reset().unwrap();
    assert!(matches!(
        venv.step(&[0.0]),
        Err(EnvError::InvalidAction { .. })
    ));
    let err = venv.step(&[0.0, f64::NAN]).unwrap_err();
    assert!(err.to_string().contains("entry 0 is NaN"), "{err}");
}

#[test]
fn bad_pixel_options_are_refused() {
    let mut bad = pixels(16);
    bad.cameras = vec!["no_such_camera".into()];
    let err = make_with(
        TASK,
        &EnvOptions {
            pixels: Some(bad),
            ..Default::default()
        },
    )
    .err()
    .unwrap();
    assert!(err.to_string().contains("no_such_camera"), "{err}");
    let err = make_with(
        TASK,
        &EnvOptions {
            pixels: Some(pixels(0)),
            ..Default::default()
        },
    )
    .err()
    .unwrap();
    assert!(err.to_string().contains("0x0"), "{err}");
    let err = make_with(
        TASK,
        &EnvOptions {
            frame_stack: 3,
            ..Default::default()
        },
    )
    .err()
    .unwrap();
    assert!(err.to_string().contains("needs pixels"), "{err}");
}

#[test]
fn vec_env_reports_time_in_envs_and_in_rendering() {
    let mut state_only = VecEnv::new(cartpole_factory(EnvOptions::default()), 2, 1, 0).unwrap();
    state_only.reset().unwrap();
    let b = state_only.step(&[0.0, 0.0]).unwrap();
    assert!(b.env_seconds > 0.0 && b.render_seconds == 0.0);
    let options = EnvOptions {
        pixels: Some(pixels(16)),
        ..Default::default()
    };
    let mut with_pixels = VecEnv::new(cartpole_factory(options), 2, 2, 0).unwrap();
    with_pixels.reset().unwrap();
    let b = with_pixels.step(&[0.0, 0.0]).unwrap();
    assert!(
        b.render_seconds > 0.0 && b.render_seconds <= b.env_seconds,
        "{} / {}",
        b.render_seconds,
        b.env_seconds
    );
}
