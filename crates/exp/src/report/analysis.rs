//! From runs to per-task results and the aggregates over tasks.

use super::*;

pub(super) fn seed_result(r: &RunRecord, baseline: &Baseline) -> Option<SeedResult> {
    let a = asymptotic(&r.curve, r.total_env_steps, ASYMPTOTIC_WINDOW)?;
    let (env_steps, wall_s) = counted_total(r);
    let reach = time_to_fraction(&counted_curve(r), REACH_FRACTION, baseline.value);
    Some(SeedResult {
        seed: r.seed,
        asymptotic: a.value,
        normalised: a.value / task_maximum(r.reports_success),
        of_baseline: a.value / baseline.value,
        env_steps,
        wall_s,
        reach_env_steps: reach.map(|x| x.0),
        reach_wall_s: reach.map(|x| x.1),
        phases: counted_phases(r),
        window_fallback: a.points_in_window == 0,
    })
}

pub(super) fn method_result(method: Method, runs: &[&RunRecord], baseline: &Baseline) -> MethodResult {
    let per_seed: Vec<SeedResult> = runs
        .iter()
        .filter_map(|r| seed_result(r, baseline))
        .collect();
    let col = |f: fn(&SeedResult) -> f64| per_seed.iter().map(f).collect::<Vec<f64>>();
    let reach_wall: Vec<f64> = per_seed.iter().filter_map(|s| s.reach_wall_s).collect();
    let reach_steps: Vec<f64> = per_seed
        .iter()
        .filter_map(|s| s.reach_env_steps.map(|x| x as f64))
        .collect();
    let mut phases: BTreeMap<String, f64> = BTreeMap::new();
    for s in &per_seed {
        for (k, v) in &s.phases {
            *phases.entry(k.clone()).or_default() += v / per_seed.len() as f64;
        }
    }
    MethodResult {
        method,
        seeds: per_seed.len(),
        asymptotic: mean_ci95(&col(|s| s.asymptotic)),
        normalised: mean_ci95(&col(|s| s.normalised)),
        of_baseline: mean_ci95(&col(|s| s.of_baseline)),
        env_steps: mean(&col(|s| s.env_steps as f64)),
        wall_s: mean(&col(|s| s.wall_s)),
        reached: reach_wall.len(),
        reach_env_steps: (!reach_steps.is_empty()).then(|| mean_ci95(&reach_steps)),
        reach_wall_s: (!reach_wall.is_empty()).then(|| mean_ci95(&reach_wall)),
        phases,
        window_fallback: per_seed.iter().any(|s| s.window_fallback),
        scripted_teacher: runs.iter().any(|r| r.scripted_teacher),
        per_seed,
    }
}

/// Everything the report says about one task, from its runs (any methods, any seeds).
pub fn analyse_task(task: &str, runs: &[&RunRecord]) -> TaskResult {
    let mine: Vec<&RunRecord> = runs.iter().copied().filter(|r| r.task == task).collect();
    let mut by_method: BTreeMap<Method, Vec<&RunRecord>> = BTreeMap::new();
    for r in &mine {
        by_method.entry(r.method).or_default().push(r);
    }
    let reports_success = mine.first().is_some_and(|r| r.reports_success);
    let unit = if reports_success {
        "success rate (%)"
    } else {
        "return"
    }
    .to_string();
    // The state teachers of the task: SAC or PPO runs (whichever `compare --teacher` ran).
    let teachers: Vec<&RunRecord> = [Method::Sac, Method::Ppo]
        .iter()
        .filter_map(|m| by_method.get(m))
        .flatten()
        .copied()
        .collect();
    let teacher_final: Vec<f64> = teachers
        .iter()
        .filter_map(|t| asymptotic(&t.curve, t.total_env_steps, ASYMPTOTIC_WINDOW))
        .map(|a| a.value)
        .collect();
    let baseline = if !teacher_final.is_empty() && mean(&teacher_final) > 0.0 {
        Baseline {
            source: BaselineSource::Teacher,
            value: mean(&teacher_final),
        }
    } else {
        Baseline {
            source: BaselineSource::TaskMaximum,
            value: task_maximum(reports_success),
        }
    };
    let methods: Vec<MethodResult> = by_method
        .iter()
        .map(|(m, rs)| method_result(*m, rs, &baseline))
        .collect();
    let diff = teachers
        .iter()
        .map(|t| {
            let scale = task_maximum(t.reports_success);
            let norm: Vec<EvalPoint> = t
                .curve
                .iter()
                .map(|p| EvalPoint {
                    value: p.value / scale,
                    ..*p
                })
                .collect();
            difficulty(&norm, t.total_env_steps, EASY_THRESHOLD_STEPS)
        })
        .max_by_key(|d| match d {
            Difficulty::Hard => 2,
            Difficulty::Easy => 1,
            Difficulty::Undetermined => 0,
        })
        .unwrap_or(Difficulty::Undetermined);
    let find = |m: Method| methods.iter().find(|r| r.method == m);
    let equal_wall_clock = match (find(Method::Dagger), by_method.get(&Method::Aac)) {
        (Some(s), Some(aac)) if s.seeds > 0 => equal_wall_clock(s, aac, &baseline),
        _ => None,
    };
    let verdict = recommend(
        &baseline,
        find(Method::Dagger),
        find(Method::Aac),
        equal_wall_clock.as_ref(),
    );
    TaskResult {
        task: task.to_string(),
        benchmark: benchmark_of(task),
        unit,
        maximum: task_maximum(reports_success),
        difficulty: diff,
        baseline,
        threshold: REACH_FRACTION * baseline.value,
        methods,
        equal_wall_clock,
        verdict,
    }
}

/// AAC's runs read at S2V's total wall-clock (see [`EqualWallClock`]): AAC seed k at the
/// wall-clock of S2V seed k (paired, as both share the seed), at S2V's mean where seed k has
/// no S2V run.
pub(super) fn equal_wall_clock(
    s2v: &MethodResult,
    aac: &[&RunRecord],
    baseline: &Baseline,
) -> Option<EqualWallClock> {
    let per_seed: Vec<EqualWallSeed> = aac
        .iter()
        .filter_map(|r| {
            let own = s2v.per_seed.iter().find(|s| s.seed == r.seed);
            let wall_s = own.map_or(s2v.wall_s, |s| s.wall_s);
            let at = interpolate(&r.curve, wall_s, |p| p.wall_s)?;
            Some(EqualWallSeed {
                seed: r.seed,
                wall_s,
                s2v: own.map(|s| s.of_baseline),
                aac: at / baseline.value,
                aac_shorter: r.wall_s < wall_s,
            })
        })
        .collect();
    if per_seed.is_empty() {
        return None;
    }
    let aac_values: Vec<f64> = per_seed.iter().map(|s| s.aac).collect();
    Some(EqualWallClock {
        wall_s: s2v.wall_s,
        s2v: s2v.of_baseline,
        aac: mean_ci95(&aac_values),
        aac_shorter: per_seed.iter().filter(|s| s.aac_shorter).count(),
        per_seed,
    })
}

/// rliable's aggregates over the tasks with both S2V and AAC results.
pub fn aggregate(tasks: &[TaskResult]) -> Aggregates {
    let both: Vec<&TaskResult> = tasks
        .iter()
        .filter(|t| {
            [Method::Dagger, Method::Aac]
                .iter()
                .all(|m| t.method(*m).is_some_and(|r| !r.per_seed.is_empty()))
        })
        .collect();
    let scores = |m: Method, f: fn(&SeedResult) -> f64| -> Vec<Vec<f64>> {
        both.iter()
            .map(|t| t.method(m).unwrap().per_seed.iter().map(f).collect())
            .collect()
    };
    let taus = stats::tau_grid(0.0, 1.0, 101);
    let methods = [Method::Dagger, Method::Aac]
        .iter()
        .map(|&m| {
            let s = scores(m, |x| x.normalised);
            MethodAggregate {
                method: m,
                runs: s.iter().map(Vec::len).sum(),
                mean: stats::mean_ci(&s, BOOTSTRAP_REPS, BOOTSTRAP_SEED),
                iqm: stats::iqm_ci(&s, BOOTSTRAP_REPS, BOOTSTRAP_SEED),
                profile: stats::performance_profile_ci(&s, &taus, 2000, BOOTSTRAP_SEED),
            }
        })
        .collect();
    // Raw task units: P(X > Y) within a task does not depend on the normalisation.
    let p = stats::probability_of_improvement_ci(
        &scores(Method::Dagger, |x| x.asymptotic),
        &scores(Method::Aac, |x| x.asymptotic),
        BOOTSTRAP_REPS,
        BOOTSTRAP_SEED,
    );
    Aggregates {
        tasks: both.iter().map(|t| t.task.clone()).collect(),
        methods,
        p_s2v_over_aac: p,
        taus,
        bootstrap_reps: BOOTSTRAP_REPS,
        bootstrap_seed: BOOTSTRAP_SEED,
    }
}

/// Per-task results and aggregates of a set of runs (no files written).
pub fn analyse(runs: &[RunRecord]) -> (Vec<TaskResult>, Aggregates) {
    let mut by_task: BTreeMap<&str, Vec<&RunRecord>> = BTreeMap::new();
    for r in runs {
        by_task.entry(&r.task).or_default().push(r);
    }
    let tasks: Vec<TaskResult> = by_task
        .iter()
        .map(|(task, rs)| analyse_task(task, rs))
        .collect();
    let agg = aggregate(&tasks);
    (tasks, agg)
}
