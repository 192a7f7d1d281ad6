//! A scripted teacher for DAgger labels states the *student* visits, so its action must be a
//! function of the state: along trajectories driven by other actions (noisy labels, random
//! detours, a gripper that opens and closes at random), the script that rode along gives
//! exactly the label a fresh instance gives each state. A script with phase memory fails
//! this as soon as a detour moves the arm out of the phase it remembers.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use s2v_envs::maniskill::scripted::policy_for;
use s2v_envs::maniskill::{make_with_options, ControlMode, ManiSkillOptions};

/// How the arm is driven in an episode (the script labels every state either way).
#[derive(Clone, Copy, Debug)]
enum Driver {
    /// The script's label plus Gaussian noise on every dimension.
    Noisy,
    /// Uniform random actions for the first 25 steps, then the labels.
    DetourFirst,
    /// The labels, with the gripper command replaced by a random one on 15% of steps.
    GripperFlips,
}

struct Outcome {
    steps: usize,
    /// States where the object was off the table with the label holding it closed: the
    /// carrying phases were visited and compared, not only the approach.
    carried: usize,
    /// Episodes with `success` at some step: the later phases (grasp, carry, place) were
    /// visited and compared too.
    successes: usize,
}

/// `object_z`: index of the object's height in the state; `rest_z`: its height on the table
/// (for the peg, the half-width at index 40).
fn check(task: &str, episodes: u64, seed: u64, sigma: f64, object_z: usize) -> Outcome {
    let mut env = make_with_options(
        task,
        ManiSkillOptions {
            control: Some(ControlMode::PdEeDeltaPose),
            ..ManiSkillOptions::default()
        },
    )
    .unwrap();
    let mut riding = policy_for(task).unwrap();
    assert!(
        riding.is_state_function(),
        "{task}: script declares phase memory"
    );
    let noise = rand_distr::Normal::new(0.0, sigma).unwrap();
    let drivers = [Driver::Noisy, Driver::DetourFirst, Driver::GripperFlips];
    let mut out = Outcome {
        steps: 0,
        carried: 0,
        successes: 0,
    };
    for e in 0..episodes {
        let driver = drivers[e as usize % drivers.len()];
        let mut rng = ChaCha8Rng::seed_from_u64(seed + e);
        let mut ts = env.reset(seed + e).unwrap();
        let task_state = env.task_state();
        riding.reset();
        riding.observe_task(&task_state);
        let mut success = false;
        for t in 0.. {
            let label = riding.act(&ts.obs.state);
            let mut fresh = policy_for(task).unwrap();
            fresh.reset();
            fresh.observe_task(&task_state);
            let fresh_label = fresh.act(&ts.obs.state);
            assert_eq!(
                label, fresh_label,
                "{task} episode {e} ({driver:?}) step {t}: the label depends on the past"
            );
            let rest_z = if task.contains("peg") {
                ts.obs.state[40]
            } else {
                0.02
            };
            let lifted = ts.obs.state[object_z] > rest_z + 0.02;
            out.carried += usize::from(lifted && *label.last().unwrap() < 0.0);
            let mut action = label.clone();
            match driver {
                Driver::Noisy => {
                    for a in &mut action {
                        *a = (*a + rng.sample(noise)).clamp(-1.0, 1.0);
                    }
                }
                Driver::DetourFirst if t < 25 => {
                    for a in &mut action {
                        *a = rng.gen_range(-1.0..1.0);
                    }
                }
                Driver::GripperFlips if rng.gen_bool(0.15) => {
                    *action.last_mut().unwrap() = rng.gen_range(-1.0..1.0);
                }
                _ => {}
            }
            ts = env.step_state_only(&action).unwrap();
            out.steps += 1;
            success |= ts.success == Some(true);
            if ts.done() {
                break;
            }
        }
        out.successes += usize::from(success);
    }
    out
}

fn assert_state_function(task: &str, sigma: f64, object_z: usize, min_successes: usize) {
    let episodes = 6;
    let o = check(task, episodes, 500, sigma, object_z);
    eprintln!(
        "{task}: {} labels compared over {episodes} perturbed episodes, {} while carrying, \
         {} successes",
        o.steps, o.carried, o.successes
    );
    assert!(
        o.carried >= 20 && o.successes >= min_successes,
        "{task}: {} carrying states and {} of {episodes} successes: the later phases were \
         hardly compared",
        o.carried,
        o.successes
    );
}

#[test]
fn pick_cube_labels_are_a_function_of_the_state() {
    // The cube's z is at 40 (obj_pose at 38).
    assert_state_function("maniskill/pick-cube-v1", 0.3, 40, 3);
}

#[test]
fn stack_cube_labels_are_a_function_of_the_state() {
    // Cube A's z is at 34 (cubeA_pose at 32).
    assert_state_function("maniskill/stack-cube-v1", 0.3, 34, 2);
}

#[test]
fn peg_insertion_labels_are_a_function_of_the_state() {
    // The peg's z is at 34 (peg_pose at 32). Insertion needs millimetres, so smaller noise.
    assert_state_function("maniskill/peg-insertion-side-v1", 0.1, 34, 1);
}

#[test]
fn scripts_with_phase_memory_say_so() {
    // Scripts that still keep phases must not claim to be functions of the state, so a
    // DAgger run can refuse them as teachers.
    for task in [
        "maniskill/turn-faucet-v0",
        "maniskill/open-cabinet-drawer-v1",
    ] {
        let script = policy_for(task).unwrap();
        assert!(!script.is_state_function(), "{task}");
    }
    for task in [
        "maniskill/pick-cube-v1",
        "maniskill/stack-cube-v1",
        "maniskill/peg-insertion-side-v1",
    ] {
        assert!(policy_for(task).unwrap().is_state_function(), "{task}");
    }
}
