//! The CPU presets: the settings each method was tuned to, or shown to learn with, on a
//! 2-core CPU, as `--set` overrides layered over the paper presets of [`crate::presets`]
//! (`s2v compare --preset cpu`, the demo, `s2v bench e2e`, `configs/cpu/`). Each list is
//! the outcome of the tuning sweeps in `docs/benchmarks.md` ("The tuning sweeps"), run on
//! tuning seeds that no reported result uses; its sources are given per method below.
//!
//! They were tuned on DMC (cartpole) only, so other benchmarks get a clear error rather than
//! DMC's settings: a ManiSkill or Adroit CPU run passes its `--set`s itself.

use crate::runs::Method;
use s2v_envs::Suite;

/// Frames every visual policy sees on a CPU: 48x48 RGB, multisampled (`fast-aa`). At 32x32
/// cartpole's pole is one pixel wide and a student cannot see the small angles balancing
/// needs (docs/benchmarks.md, "The demo comparison").
pub const CPU_IMAGE: usize = 48;

/// The camera of cartpole's visual policies: `lookatcart` (dm_control's second camera, 2 m
/// from the cart and following it) shows the pole twice as large as the default `fixed`
/// camera; at 48x48 the fixed view leaves a student at two thirds of its teacher, this one
/// within a few percent (docs/benchmarks.md, "The demo, session 6").
pub fn cpu_camera(task: &str) -> Option<&'static str> {
    task.starts_with("dmc/cartpole-").then_some("lookatcart")
}

/// Cartpole's control interval on a CPU: action repeat 4 for every method (the paper's DMC
/// column uses DrQ's 8). Every CPU result on cartpole used 4: the demo's teachers (981-999),
/// AAC on swingup (96-100% of the teacher on 3 seeds) and DrQ-v2 on swingup. Other DMC
/// tasks keep their preset's.
fn cpu_action_repeat(task: &str) -> Option<u32> {
    task.starts_with("dmc/cartpole-").then_some(4)
}

/// `list` as owned `--set` strings.
fn owned(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

/// The CPU preset of `method` on `task` (a canonical id), as `--set` overrides in the order
/// they apply. Later overrides (a caller's own `--set`) win.
pub fn cpu_sets(method: Method, task: &str) -> Result<Vec<String>, String> {
    let suite = s2v_envs::suite_of(task)?;
    if suite != Suite::Dmc {
        return Err(format!(
            "no CPU preset for {task}: the CPU settings were tuned on DMC only \
             (docs/benchmarks.md, \"The tuning sweeps\"); use the paper presets with your own \
             --set-* overrides for it"
        ));
    }
    let repeat = cpu_action_repeat(task);
    let mut sets = match method {
        // The paper's state SAC (its DMC column) for 100k env steps; the swingup teacher
        // scored 849.4 with it (docs/benchmarks.md, issue 5).
        Method::Sac => owned(&["run.total_env_steps=100000"]),
        // No CPU tuning of a PPO teacher on DMC: its preset, at the CPU control interval.
        Method::Ppo => Vec::new(),
        // The demo's student (docs/benchmarks.md, the demo sessions 5-6): the 2-layer `tiny`
        // CNN, a 256x256 head, rounds of 500 env steps, batch 64, a 20k-frame buffer.
        Method::Dagger => owned(&[
            "student.encoder=tiny",
            "student.head.hidden=[256,256]",
            "env.num_envs=4",
            "dagger.n_collect=500",
            "dagger.batch_size=64",
            "dagger.buffer_size=20000",
            "dagger.learning_starts=500",
            "run.total_env_steps=100000",
        ]),
        // AAC as it reached 96-100% of the state teacher on cartpole-swingup on seeds
        // 1000-1002 (docs/results/2026-12-21-visual-rl-swingup/aac-run-seed.sh): batch 128,
        // UTD 0.5, 2x128 state critics, a 100k replay, 2,000 warm-up env steps.
        Method::Aac => owned(&[
            "actor.encoder=tiny",
            "actor.head.hidden=[256,256]",
            "critic.hidden=[128,128]",
            "env.num_envs=4",
            "sac.batch_size=128",
            "sac.buffer_size=100000",
            "sac.learning_starts=2000",
            "sac.utd=0.5",
            "run.total_env_steps=100000",
        ]),
        // DrQ-v2 with the official code's schedule on AAC's CPU frames and networks, as
        // tuned on seeds 1003 and 1000 (docs/results/2026-12-21-visual-rl-swingup/
        // drqv2-sched-run.sh): one update per 4 env steps, σ 1.0 → 0.1 over 200k env steps,
        // batch 256, 4,000 seed frames, a 2-pixel shift for 48x48 frames (4 for 84x84).
        Method::Drqv2 => owned(&[
            "actor.encoder=tiny",
            "actor.head.hidden=[256,256]",
            "critic.hidden=[256,256]",
            "env.num_envs=4",
            "drq.augment_pad=2",
            "drq.batch_size=256",
            "drq.buffer_size=100000",
            "drq.training_freq=16",
            "drq.utd=0.25",
            "drq.std_schedule_env_steps=200000",
            "drq.learning_starts=4000",
            "run.total_env_steps=150000",
        ]),
    };
    sets.push("eval.every=10000".into());
    if method.is_teacher() {
        sets.extend(repeat.map(|r| format!("env.action_repeat={r}")));
    } else {
        // The DAgger student follows its teacher's control interval (set there).
        if method != Method::Dagger {
            sets.extend(repeat.map(|r| format!("env.pixels.action_repeat={r}")));
        }
        sets.extend([
            format!("env.pixels.width={CPU_IMAGE}"),
            format!("env.pixels.height={CPU_IMAGE}"),
            "env.pixels.preset=\"fast-aa\"".to_string(),
        ]);
        sets.extend(cpu_camera(task).map(|c| format!("env.pixels.cameras=[\"{c}\"]")));
    }
    Ok(sets)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cartpole_gets_its_camera_and_control_interval_and_other_suites_an_error() {
        let aac = cpu_sets(Method::Aac, "dmc/cartpole-swingup").unwrap();
        assert!(aac.contains(&"env.pixels.cameras=[\"lookatcart\"]".to_string()));
        assert!(aac.contains(&"env.pixels.action_repeat=4".to_string()));
        let sac = cpu_sets(Method::Sac, "dmc/cartpole-balance").unwrap();
        assert!(sac.contains(&"env.action_repeat=4".to_string()));
        assert!(!sac.iter().any(|s| s.starts_with("env.pixels")));
        let finger = cpu_sets(Method::Drqv2, "dmc/finger-spin").unwrap();
        assert!(!finger
            .iter()
            .any(|s| s.contains("cameras") || s.contains("repeat")));
        let err = cpu_sets(Method::Aac, "maniskill/pick-cube-v1").unwrap_err();
        assert!(
            err.contains("maniskill/pick-cube-v1") && err.contains("DMC"),
            "{err}"
        );
    }
}
