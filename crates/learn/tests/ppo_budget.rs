//! PPO's learning-rate decay and the run's budget (issue 32 item 5), in a test binary of its
//! own: libtorch's random generator is global to the process, so runs compared for equality
//! must not share it with other tests running at the same time.

use s2v_learn::algos::ppo::{PpoConfig, PpoTeacher};
use s2v_learn::run_loop::{self, RunOptions};

mod common;
use common::reach::{reach_factory, toy_config, train};

/// A metrics row's env steps and losses (policy, value, approx KL).
type CurvePoint = (u64, Option<f64>, Option<f64>, Option<f64>);

/// The env steps and losses of each metrics row (timings aside).
fn curve(dir: &std::path::Path) -> Vec<CurvePoint> {
    let (rows, _) = s2v_learn::record::read_metrics(dir).unwrap();
    rows.iter()
        .map(|r| (r.env_steps, r.policy_loss, r.value_loss, r.approx_kl))
        .collect()
}

/// Issue 32 item 5: with `ppo.anneal_env_steps` set, a run's curve does not depend on its
/// budget; without it, the learning rate decays over the budget, so two budgets differ from
/// their first update (which is what made the README's sentence false).
/// The two checks run one after the other in one test (see the file's header).
#[test]
fn ppo_anneal_horizon_and_budget() {
    an_annealed_curve_does_not_depend_on_the_budget_once_its_horizon_is_set();
    extending_an_annealing_ppo_run_needs_a_horizon_that_covers_the_new_budget();
}

fn an_annealed_curve_does_not_depend_on_the_budget_once_its_horizon_is_set() {
    tch::set_num_threads(1);
    let rollout = 16 * 32;
    let run = |total: u64, horizon: Option<u64>| {
        let dir = tempfile::tempdir().unwrap();
        let mut cfg = toy_config(total);
        cfg.ppo.anneal_lr = true;
        cfg.ppo.anneal_env_steps = horizon;
        train(cfg, dir.path());
        curve(dir.path())
    };
    let short = run(2 * rollout, Some(4 * rollout));
    let long = run(4 * rollout, Some(4 * rollout));
    assert!(short.len() >= 2, "{short:?}");
    assert_eq!(short[..short.len() - 1], long[..short.len() - 1]);
    let short = run(2 * rollout, None);
    let long = run(4 * rollout, None);
    assert_ne!(
        short[1], long[1],
        "budget-tied decay: the second update differs"
    );
}

/// Extending an annealing run whose decay is tied to its budget is refused (it would raise
/// the learning rate again mid-run); with its own horizon it may grow up to that horizon.
fn extending_an_annealing_ppo_run_needs_a_horizon_that_covers_the_new_budget() {
    tch::set_num_threads(1);
    let rollout = 16 * 32;
    let resume = |dir: &std::path::Path, total: u64| {
        let mut o = RunOptions::<PpoConfig>::resume(dir);
        o.factory = Some(reach_factory());
        o.extend_budget = Some((total, 0.0));
        run_loop::run::<PpoTeacher>(o).map(|(s, _)| s)
    };
    let tied = tempfile::tempdir().unwrap();
    let mut cfg = toy_config(2 * rollout);
    cfg.ppo.anneal_lr = true;
    train(cfg.clone(), tied.path());
    let err = resume(tied.path(), 4 * rollout).err().unwrap().to_string();
    assert!(
        err.contains("ppo.anneal_env_steps") && err.contains("mid-run"),
        "{err}"
    );

    let own = tempfile::tempdir().unwrap();
    cfg.ppo.anneal_env_steps = Some(4 * rollout);
    train(cfg, own.path());
    let err = resume(own.path(), 8 * rollout).err().unwrap().to_string();
    assert!(err.contains("ppo.anneal_env_steps"), "{err}");
    let s = resume(own.path(), 4 * rollout).unwrap();
    assert_eq!(s.env_steps, 4 * rollout);
}
