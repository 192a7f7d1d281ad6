//! `train dagger --teacher scripted`: the DAgger teacher built from a task's scripted solution
//! labels the states a *student* visits. Along trajectories driven by someone else's actions
//! (noisy labels, random detours), the teacher that rode along gives each state exactly the
//! label a fresh script instance gives it — what makes a script usable as a DAgger teacher.
//! Scripts with phase memory, and students that do not act in the scripts' control mode, are
//! refused with the task named.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use s2v_envs::{
    make_with_task_options, scripted_policy as policy_for, ControlMode, Env, TaskOptions,
};
use s2v_learn::algos::dagger::Teacher;
use tch::{Device, Tensor};

const TASK: &str = "maniskill/pick-cube-v1";
/// Index of the cube's height in PickCube's state (obj_pose starts at 38).
const CUBE_Z: usize = 40;

fn pose_env(task: &str) -> Box<dyn Env> {
    make_with_task_options(
        task,
        None,
        &TaskOptions {
            control: Some(ControlMode::PdEeDeltaPose),
            ..TaskOptions::default()
        },
    )
    .unwrap()
}

#[test]
fn scripted_teacher_labels_student_states_like_a_fresh_script() {
    const ENVS: usize = 4;
    const STEPS: usize = 120;
    let mut envs: Vec<Box<dyn Env>> = (0..ENVS).map(|_| pose_env(TASK)).collect();
    let spec = envs[0].spec().clone();
    let mut teacher = Teacher::scripted(&spec).unwrap();
    assert_eq!(
        teacher.info.env_steps, 0,
        "a script costs no stage-1 env steps"
    );
    let mut states: Vec<Vec<f64>> = envs
        .iter_mut()
        .enumerate()
        .map(|(i, e)| e.reset(100 + i as u64).unwrap().obs.state)
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (mut compared, mut carried, mut successes) = (0, 0, 0);
    for t in 0..STEPS {
        // The batch as DAgger sees it: f32 states, one row per env.
        let flat: Vec<f32> = states.iter().flatten().map(|&v| v as f32).collect();
        let batch = Tensor::from_slice(&flat).reshape([ENVS as i64, spec.state_dim as i64]);
        let labels: Vec<f64> = Vec::try_from(
            teacher
                .label(&batch)
                .unwrap()
                .to_kind(tch::Kind::Double)
                .to_device(Device::Cpu)
                .flatten(0, -1),
        )
        .unwrap();
        assert_eq!(labels.len(), ENVS * spec.action_dim);
        for (i, env) in envs.iter_mut().enumerate() {
            let row: Vec<f64> = flat[i * spec.state_dim..(i + 1) * spec.state_dim]
                .iter()
                .map(|&v| f64::from(v))
                .collect();
            let mut fresh = policy_for(TASK).unwrap();
            fresh.reset();
            let want = fresh.act(&row);
            let got = &labels[i * spec.action_dim..(i + 1) * spec.action_dim];
            assert_eq!(
                got,
                &want[..],
                "env {i} step {t}: the label depends on the past"
            );
            compared += 1;
            let lifted = row[CUBE_Z] > 0.04;
            carried += usize::from(lifted && *got.last().unwrap() < 0.0);
            // The student: env 0 follows the labels with small noise, env 1 takes random
            // detours for its first 20 steps, env 2 flips the gripper on 15% of steps, env 3
            // follows the labels with large noise.
            let mut action: Vec<f64> = got.to_vec();
            match i {
                0 => action
                    .iter_mut()
                    .for_each(|a| *a += rng.gen_range(-0.1..0.1)),
                1 if t < 20 => action
                    .iter_mut()
                    .for_each(|a| *a = rng.gen_range(-1.0..1.0)),
                2 if rng.gen_bool(0.15) => *action.last_mut().unwrap() *= -1.0,
                3 => action
                    .iter_mut()
                    .for_each(|a| *a += rng.gen_range(-0.4..0.4)),
                _ => {}
            }
            let ts = env.step_state_only(&action).unwrap();
            successes += usize::from(ts.success == Some(true));
            states[i] = if ts.done() {
                env.reset(1000 + (t * ENVS + i) as u64).unwrap().obs.state
            } else {
                ts.obs.state
            };
        }
    }
    assert_eq!(compared, ENVS * STEPS);
    // The comparison covered the carrying phase, not only the approach.
    assert!(
        carried >= 10,
        "only {carried} states carried the cube: the later phases were not compared"
    );
    println!("compared {compared} labels, {carried} while carrying, {successes} successes");
}

#[test]
fn scripted_teacher_refuses_stateful_scripts_and_other_control_modes() {
    let faucet = "maniskill/turn-faucet-v0";
    assert!(
        !policy_for(faucet).unwrap().is_state_function(),
        "the test needs a stateful script"
    );
    let err = Teacher::scripted(pose_env(faucet).spec())
        .err()
        .expect("a stateful script is refused")
        .to_string();
    assert!(
        err.contains(faucet) && err.contains("phase memory"),
        "unclear error: {err}"
    );

    // The task's default control (pd_ee_delta_pos, 4 dims) is not what the scripts act in.
    let default_env = s2v_envs::make(TASK).unwrap();
    let err = Teacher::scripted(default_env.spec())
        .err()
        .expect("a 4-dim student is refused")
        .to_string();
    assert!(
        err.contains(TASK) && err.contains("pd_ee_delta_pose"),
        "unclear error: {err}"
    );

    let err = Teacher::scripted(s2v_envs::make("dmc/cartpole-swingup").unwrap().spec())
        .err()
        .expect("a task without a script is refused")
        .to_string();
    assert!(
        err.contains("dmc/cartpole-swingup") && err.contains("no scripted solution"),
        "{err}"
    );
}
