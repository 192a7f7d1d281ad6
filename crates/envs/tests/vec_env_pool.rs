//! The thread pool behind `VecEnv`: many envs per thread, the asynchronous mode (first M of
//! N envs), and a worker that dies.

use std::sync::Arc;
use std::time::Duration;

use s2v_envs::{
    episode_seed, make_with, Env, EnvError, EnvFactory, EnvOptions, Observation, PhysicsState,
    Pixels, TaskSpec, TimeStep, VecEnv,
};

const TASK: &str = "dmc/cartpole-swingup";

/// Action repeat 8: cartpole episodes are 125 agent steps, so short runs cross auto-resets.
fn options() -> EnvOptions {
    EnvOptions {
        action_repeat: 8,
        ..Default::default()
    }
}

/// The policy: a function of the env's own history only (its id, how many actions it has
/// taken, and the observation it acts on).
fn policy(env: usize, k: usize, state: &[f32]) -> f64 {
    ((env * 31 + k * 7) as f64 * 0.37).sin() * 0.8 - 0.2 * state[0] as f64
}

/// Cartpole that takes a different time per env and step, so that threads finish out of order,
/// and that panics at step `panic_at` if set.
struct Uneven {
    inner: Box<dyn Env>,
    index: usize,
    steps: usize,
    panic_at: Option<usize>,
}

impl Env for Uneven {
    fn spec(&self) -> &TaskSpec {
        self.inner.spec()
    }
    fn reset(&mut self, seed: u64) -> Result<TimeStep, EnvError> {
        self.inner.reset(seed)
    }
    fn step_state_only(&mut self, action: &[f64]) -> Result<TimeStep, EnvError> {
        self.steps += 1;
        if self.panic_at == Some(self.steps) {
            panic!("test env {} gives up", self.index);
        }
        std::thread::sleep(Duration::from_micros(
            ((self.index * 13 + self.steps * 7) % 5) as u64 * 40,
        ));
        self.inner.step_state_only(action)
    }
    fn render(&mut self) -> Result<Option<Pixels>, EnvError> {
        self.inner.render()
    }
    fn physics_state(&self) -> PhysicsState {
        self.inner.physics_state()
    }
    fn task_state(&self) -> serde_json::Value {
        self.inner.task_state()
    }
}

fn uneven_factory(panic: Option<(usize, usize)>) -> EnvFactory {
    Arc::new(move |i| {
        Ok(Box::new(Uneven {
            inner: make_with(TASK, &options())?,
            index: i,
            steps: 0,
            panic_at: panic.filter(|p| p.0 == i).map(|p| p.1),
        }) as Box<dyn Env>)
    })
}

/// What one env saw at one step.
#[derive(Debug, PartialEq)]
struct Row {
    state: Vec<f32>,
    reward: f64,
    truncated: bool,
    final_obs: Option<Observation>,
}

/// Env `i` alone for `steps` actions of [`policy`], seeded and auto-reset as `VecEnv` promises.
fn sequential(i: usize, base: u64, steps: usize) -> Vec<Row> {
    let mut env = make_with(TASK, &options()).unwrap();
    let mut episode = 0;
    let first = env.reset(episode_seed(base, i, episode)).unwrap();
    let to_f32 = |s: &[f64]| s.iter().map(|&x| x as f32).collect::<Vec<f32>>();
    let mut rows = vec![Row {
        state: to_f32(&first.obs.state),
        reward: 0.0,
        truncated: false,
        final_obs: None,
    }];
    for k in 0..steps {
        let a = policy(i, k, &rows[k].state);
        let ts = env.step(&[a]).unwrap();
        let mut row = Row {
            state: to_f32(&ts.obs.state),
            reward: ts.reward,
            truncated: ts.truncated,
            final_obs: None,
        };
        if ts.done() {
            episode += 1;
            let next = env.reset(episode_seed(base, i, episode)).unwrap();
            row.state = to_f32(&next.obs.state);
            row.final_obs = Some(ts.obs);
        }
        rows.push(row);
    }
    rows
}

#[test]
fn async_mode_keeps_every_env_trajectory_whatever_the_timing() {
    let (n, m, base, steps) = (5, 2, 11, 130);
    let reference: Vec<Vec<Row>> = (0..n).map(|i| sequential(i, base, steps)).collect();
    for threads in [1, 2, 3] {
        let mut venv = VecEnv::new_async(uneven_factory(None), n, m, threads, base).unwrap();
        assert_eq!(venv.batch_size(), m);
        let mut seen: Vec<Vec<Row>> = (0..n).map(|_| Vec::new()).collect();
        let mut batch = venv.reset().unwrap();
        let mut episodes = 0;
        // Until every env has taken `steps` actions (the envs that got there keep going).
        while seen.iter().any(|rows| rows.len() <= steps) {
            assert_eq!(batch.env_ids.len(), m, "threads {threads}");
            assert!(
                batch.env_ids.windows(2).all(|w| w[0] < w[1]),
                "distinct, ascending ids: {:?}",
                batch.env_ids
            );
            let mut actions = Vec::new();
            for (r, &i) in batch.env_ids.iter().enumerate() {
                let state = batch.states[r * 5..(r + 1) * 5].to_vec();
                let k = seen[i].len();
                actions.push(policy(i, k, &state));
                seen[i].push(Row {
                    state,
                    reward: batch.rewards[r],
                    truncated: batch.truncated[r],
                    final_obs: batch.final_obs[r].clone(),
                });
            }
            episodes += batch.episodes.len();
            batch = venv.step(&actions).unwrap();
        }
        assert!(
            episodes >= n,
            "every env crossed an auto-reset ({episodes})"
        );
        for (i, rows) in seen.iter().enumerate() {
            let k = rows.len().min(steps + 1);
            assert_eq!(&rows[..k], &reference[i][..k], "threads {threads} env {i}");
            assert!(rows[125].final_obs.is_some() && rows[125].truncated);
        }
    }
}

#[test]
fn async_reset_waits_for_running_steps_and_rejects_bad_batches() {
    let mut venv = VecEnv::new_async(uneven_factory(None), 4, 3, 2, 0).unwrap();
    assert!(matches!(
        venv.step(&[0.0; 3]),
        Err(EnvError::NotReset { .. })
    ));
    let b = venv.reset().unwrap();
    assert_eq!(b.env_ids.len(), 3);
    assert!(matches!(
        venv.step(&[0.0; 4]),
        Err(EnvError::InvalidAction { .. })
    ));
    venv.step(&[0.1; 3]).unwrap();
    // A second reset while a step is still queued: every env starts a fresh episode.
    let b = venv.reset().unwrap();
    assert_eq!(b.rewards, vec![0.0; 3]);
    let err = VecEnv::new_async(uneven_factory(None), 4, 5, 2, 0)
        .err()
        .unwrap();
    assert!(err.to_string().contains("batch size 5"), "{err}");
}

#[test]
fn many_envs_per_thread_equal_sequential_envs() {
    let (n, base, steps) = (7, 3, 130);
    let reference: Vec<Vec<Row>> = (0..n).map(|i| sequential(i, base, steps)).collect();
    for threads in [3, 16] {
        let mut venv = VecEnv::new(uneven_factory(None), n, threads, base).unwrap();
        assert_eq!(venv.threads(), threads.min(n));
        let mut batch = venv.reset().unwrap();
        for k in 0..=steps {
            assert_eq!(batch.env_ids, (0..n).collect::<Vec<_>>());
            let mut actions = Vec::new();
            for (i, rows) in reference.iter().enumerate() {
                let r = &rows[k];
                assert_eq!(
                    batch.states[i * 5..(i + 1) * 5],
                    r.state[..],
                    "env {i} step {k}"
                );
                assert_eq!(batch.rewards[i], r.reward);
                assert_eq!(batch.final_obs[i], r.final_obs);
                actions.push(policy(i, k, &r.state));
            }
            if k < steps {
                batch = venv.step(&actions).unwrap();
            }
        }
    }
}

#[test]
fn a_worker_that_panics_is_reported_not_waited_for() {
    for asynchronous in [false, true] {
        // Env 3 of 4 lives on a worker (never on the caller's thread) and panics at step 2.
        let factory = uneven_factory(Some((3, 2)));
        let mut venv = if asynchronous {
            VecEnv::new_async(factory, 4, 4, 2, 0).unwrap()
        } else {
            VecEnv::new(factory, 4, 2, 0).unwrap()
        };
        venv.reset().unwrap();
        venv.step(&[0.0; 4]).unwrap();
        let err = venv.step(&[0.0; 4]).err().unwrap();
        assert!(matches!(err, EnvError::WorkerDied(_)), "{err}");
    }
}
