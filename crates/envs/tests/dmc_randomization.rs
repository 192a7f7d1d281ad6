//! Episode randomisation cannot be bit-equal to numpy's, so its distribution is tested instead,
//! over many resets: dm_control's rules (`randomize_limited_and_rotational_joints` and the
//! per-task samplers) as ranges, spread and means. Also: task states round-trip.

use s2v_envs::dmc::{make_replayable, DmcReplay};
use s2v_envs::Env;
use std::f64::consts::PI;

const RESETS: u64 = 200;

/// qpos of every reset, one row per seed.
fn reset_qpos(env: &mut dyn DmcReplay) -> Vec<Vec<f64>> {
    (0..RESETS)
        .map(|seed| {
            env.reset(seed).unwrap();
            env.data().qpos().to_vec()
        })
        .collect()
}

/// Checks one coordinate's samples lie in `[lo, hi]`, cover most of it and centre on it.
fn assert_uniform(what: &str, samples: &[f64], lo: f64, hi: f64) {
    let width = hi - lo;
    let (min, max) = samples
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    assert!(
        min >= lo && max <= hi,
        "{what}: samples [{min}, {max}] leave [{lo}, {hi}]"
    );
    assert!(
        max - min >= 0.9 * width,
        "{what}: samples [{min}, {max}] cover too little of [{lo}, {hi}]"
    );
    let mean = samples.iter().sum::<f64>() / samples.len() as f64;
    // The mean of 200 uniforms has a standard error of width/49; allow 5 of them.
    assert!(
        (mean - (lo + hi) / 2.0).abs() <= 0.1 * width,
        "{what}: mean {mean} is off the middle of [{lo}, {hi}]"
    );
}

/// dm_control's joint randomiser, checked joint by joint from the model.
fn check_joint_randomiser(task: &str) -> (Box<dyn DmcReplay>, Vec<Vec<f64>>) {
    let mut env = make_replayable(task, None).unwrap();
    let rows = reset_qpos(env.as_mut());
    let model = env.data().model().clone();
    for j in 0..model.njnt() {
        let adr = model.jnt_qposadr()[j] as usize;
        let name = format!("{task} joint {}", model.name_of(s2v_sim::ObjKind::Joint, j));
        let column = |k: usize| rows.iter().map(|r| r[adr + k]).collect::<Vec<_>>();
        let (lo, hi) = (model.jnt_range()[2 * j], model.jnt_range()[2 * j + 1]);
        match (model.jnt_type()[j], model.jnt_limited()[j]) {
            (2 | 3, true) => assert_uniform(&name, &column(0), lo, hi),
            (3, false) => assert_uniform(&name, &column(0), -PI, PI),
            (2, false) => assert!(
                column(0).iter().all(|&x| x == model.qpos0()[adr]),
                "{name}: unlimited slides are not randomised"
            ),
            (0, _) => {
                for row in &rows {
                    let q = &row[adr + 3..adr + 7];
                    let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
                    assert!((norm - 1.0).abs() < 1e-12, "{name}: quaternion norm {norm}");
                    assert!(
                        q.iter().all(|&x| x >= 0.0),
                        "{name}: from uniform [0, 1) numbers"
                    );
                    assert_eq!(
                        &row[adr..adr + 3],
                        &model.qpos0()[adr..adr + 3],
                        "{name}: position kept"
                    );
                }
                for k in 0..4 {
                    let c = column(3 + k);
                    let spread = c.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
                        - c.iter().cloned().fold(f64::INFINITY, f64::min);
                    assert!(
                        spread > 0.5,
                        "{name}: quaternion component {k} barely varies"
                    );
                }
            }
            other => panic!("{name}: unexpected joint kind {other:?}"),
        }
    }
    (env, rows)
}

#[test]
fn joint_randomiser_tasks_sample_every_joint_as_dm_control() {
    for task in [
        "dmc/walker-walk",
        "dmc/hopper-hop",
        "dmc/swimmer-swimmer6",
        "dmc/reacher-easy",
        "dmc/finger-spin",
        "dmc/point_mass-easy",
    ] {
        check_joint_randomiser(task);
    }
}

#[test]
fn humanoid_starts_without_contact_from_randomised_joints() {
    let (mut env, _) = check_joint_randomiser("dmc/humanoid-walk");
    for seed in 0..20 {
        env.reset(seed).unwrap();
        assert_eq!(env.data().ncon(), 0, "seed {seed} starts in contact");
    }
}

#[test]
fn finger_and_ball_in_cup_start_without_contact() {
    let mut finger = make_replayable("dmc/finger-spin", None).unwrap();
    let mut cup = make_replayable("dmc/ball_in_cup-catch", None).unwrap();
    let mut ball = (Vec::new(), Vec::new());
    for seed in 0..RESETS {
        finger.reset(seed).unwrap();
        assert_eq!(finger.data().ncon(), 0);
        cup.reset(seed).unwrap();
        assert_eq!(cup.data().ncon(), 0);
        ball.0.push(cup.data().qpos()[2]);
        ball.1.push(cup.data().qpos()[3]);
    }
    // Rejection sampling keeps the support; the cup removes little of it.
    assert!(ball.0.iter().all(|x| (-0.2..0.2).contains(x)));
    assert!(ball.1.iter().all(|z| (0.2..0.5).contains(z)));
    assert_uniform("ball_x", &ball.0, -0.2, 0.2);
}

#[test]
fn acrobot_and_pendulum_angles_are_uniform_on_the_circle() {
    let mut acrobot = make_replayable("dmc/acrobot-swingup", None).unwrap();
    let rows = reset_qpos(acrobot.as_mut());
    for k in 0..2 {
        assert_uniform(
            "acrobot",
            &rows.iter().map(|r| r[k]).collect::<Vec<_>>(),
            -PI,
            PI,
        );
    }
    let mut pendulum = make_replayable("dmc/pendulum-swingup", None).unwrap();
    let rows = reset_qpos(pendulum.as_mut());
    assert_uniform(
        "pendulum",
        &rows.iter().map(|r| r[0]).collect::<Vec<_>>(),
        -PI,
        PI,
    );
}

#[test]
fn reacher_targets_lie_on_the_annulus() {
    let mut env = make_replayable("dmc/reacher-hard", None).unwrap();
    let mut radii = Vec::new();
    let mut angles = Vec::new();
    for seed in 0..RESETS {
        env.reset(seed).unwrap();
        let t = env.task_state()["target"].clone();
        let (x, y) = (t[0].as_f64().unwrap(), t[1].as_f64().unwrap());
        radii.push(x.hypot(y));
        angles.push(x.atan2(y).rem_euclid(2.0 * PI));
    }
    assert_uniform("reacher radius", &radii, 0.05, 0.20);
    assert_uniform("reacher angle", &angles, 0.0, 2.0 * PI);
}

#[test]
fn swimmer_targets_are_close_a_fifth_of_the_time() {
    let mut env = make_replayable("dmc/swimmer-swimmer6", None).unwrap();
    let n = 1000;
    let mut close = 0;
    let mut xs = Vec::new();
    for seed in 0..n {
        env.reset(seed).unwrap();
        let t = env.task_state()["target"].clone();
        let (x, y) = (t[0].as_f64().unwrap(), t[1].as_f64().unwrap());
        assert!(x.abs() <= 2.0 && y.abs() <= 2.0);
        close += usize::from(x.abs() <= 0.3 && y.abs() <= 0.3);
        xs.push(x);
    }
    // P(inside the 0.3 box) = 0.2 + 0.8·(0.3/2)² = 0.218; sd over 1000 draws ≈ 0.013.
    let rate = close as f64 / n as f64;
    assert!((rate - 0.218).abs() < 0.05, "close-target rate {rate}");
    assert_uniform("swimmer target x", &xs, -2.0, 2.0);
}

#[test]
fn cheetah_settles_before_the_episode_and_reports_its_warm_start() {
    let mut env = make_replayable("dmc/cheetah-run", None).unwrap();
    env.reset(3).unwrap();
    assert_eq!(env.data().time(), 0.0, "time is reset after settling");
    let state = env.task_state();
    let warm: Vec<f64> = state["qacc_warmstart"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        warm.iter().any(|&w| w != 0.0),
        "settling leaves a warm start"
    );
    assert_eq!(warm, env.data().qacc_warmstart());
}

#[test]
fn cartpole_swingup_starts_hanging_down() {
    let mut env = make_replayable("dmc/cartpole-swingup", None).unwrap();
    let rows = reset_qpos(env.as_mut());
    let angles: Vec<f64> = rows.iter().map(|r| r[1]).collect();
    let mean = angles.iter().sum::<f64>() / angles.len() as f64;
    let sd = (angles.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / angles.len() as f64).sqrt();
    assert!(
        (mean - PI).abs() < 0.005 && (0.007..0.013).contains(&sd),
        "mean {mean}, sd {sd}"
    );
}

/// Copying physics and task state from one environment to another reproduces its episode.
#[test]
fn task_states_round_trip_into_a_fresh_environment() {
    for task in [
        "dmc/swimmer-swimmer6",
        "dmc/reacher-easy",
        "dmc/cheetah-run",
        "dmc/walker-run",
    ] {
        let mut source = make_replayable(task, None).unwrap();
        let mut copy = make_replayable(task, None).unwrap();
        let start = source.reset(11).unwrap();
        copy.reset(12).unwrap();
        copy.set_physics_state(&source.physics_state()).unwrap();
        let obs = copy.set_task_state(&source.task_state()).unwrap();
        assert_eq!(obs.state, start.obs.state, "{task}: initial observation");
        let action = vec![0.3; source.spec().action_dim];
        for _ in 0..50 {
            let a = source.step_state_only(&action).unwrap();
            let b = copy.step_state_only(&action).unwrap();
            assert_eq!(a.obs.state, b.obs.state, "{task}");
            assert_eq!(a.reward, b.reward, "{task}");
        }
    }
}

#[test]
fn malformed_task_states_are_rejected_with_the_reason() {
    let mut env = make_replayable("dmc/reacher-easy", None).unwrap();
    env.reset(0).unwrap();
    let err = env
        .set_task_state(&serde_json::json!({"target": [0.1]}))
        .unwrap_err()
        .to_string();
    assert!(err.contains("target") && err.contains("2 numbers"), "{err}");
    let mut walker = make_replayable("dmc/walker-run", None).unwrap();
    walker.reset(0).unwrap();
    let err = walker
        .set_task_state(&serde_json::json!({"target": [0.1, 0.2]}))
        .unwrap_err()
        .to_string();
    assert!(err.contains("no task state"), "{err}");
    assert!(make_replayable("dmc/walker-fly", None).is_err());
}

#[test]
fn swimmer_model_is_generated_with_six_links() {
    let xml = s2v_envs::dmc::swimmer::make_model_xml(6).unwrap();
    let env = make_replayable("dmc/swimmer-swimmer6", None).unwrap();
    let model = env.data().model();
    assert_eq!((model.nq(), model.nu()), (8, 5));
    for i in 0..5 {
        assert!(xml.contains(&format!("segment_{i}")));
        let j = model
            .id(s2v_sim::ObjKind::Joint, &format!("joint_{i}"))
            .unwrap();
        let range = &model.jnt_range()[2 * j..2 * j + 2];
        assert!(
            (range[0] + 60f64.to_radians()).abs() < 1e-12
                && (range[1] - 60f64.to_radians()).abs() < 1e-12
        );
    }
    assert!(s2v_envs::dmc::swimmer::make_model_xml(2).is_err());
}
