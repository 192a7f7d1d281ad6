//! From runs to per-task results and the aggregates over tasks.

use super::*;

pub(super) fn seed_result(r: &RunRecord, baseline: &Baseline) -> Option<SeedResult> {
    let a = asymptotic(&r.curve, r.total_env_steps, ASYMPTOTIC_WINDOW)?;
    let (env_steps, wall_s) = counted_total(r);
    let reach = time_to_fraction(&counted_curve(r), REACH_FRACTION, baseline.value);
    let max = task_maximum(r.reports_success);
    Some(SeedResult {
        seed: r.seed,
        asymptotic: a.value,
        normalised: a.value / max,
        of_baseline: a.value / baseline.value,
        asymptote_points: a.points,
        asymptote_from_env_steps: a.from_env_steps,
        episodes: a.episodes,
        final_episodes: r
            .curve
            .iter()
            .max_by_key(|p| p.env_steps)
            .and_then(|p| p.episodes),
        rise: a.rise(),
        range: a.range,
        still_rising: a.still_rising(max),
        env_steps,
        wall_s,
        reach_env_steps: reach.map(|x| x.0),
        reach_wall_s: reach.map(|x| x.1),
        phases: counted_phases(r),
        unfinished: !r.status.is_finished(),
    })
}

/// The interval of a method's per-seed values in the task's unit: Wilson + bootstrap for a
/// success rate (percent), Student t for a return (see `stats`), cut to the range returns
/// can take where the task's suite fixes one (`Suite::return_range`).
pub(super) fn unit_interval(
    reports_success: bool,
    return_range: Option<(f64, f64)>,
    values: &[f64],
    episodes: &[Option<usize>],
) -> Interval {
    if reports_success {
        let rates: Vec<f64> = values.iter().map(|v| v / 100.0).collect();
        stats::success_rate_ci(&rates, episodes).scaled(100.0)
    } else {
        let ci = mean_ci95(values);
        match return_range {
            Some((lo, hi)) => ci.within(lo, hi),
            None => ci,
        }
    }
}

/// The return range of the runs' task (see [`unit_interval`]).
fn return_range_of(runs: &[&RunRecord]) -> Option<(f64, f64)> {
    let task = &runs.first()?.task;
    s2v_envs::suite_of(task).ok()?.return_range()
}

pub(super) fn method_result(
    method: Method,
    runs: &[&RunRecord],
    baseline: &Baseline,
    reports_success: bool,
) -> MethodResult {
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
    let episodes: Vec<Option<usize>> = per_seed.iter().map(|s| s.episodes).collect();
    let asym = unit_interval(
        reports_success,
        return_range_of(runs),
        &col(|s| s.asymptotic),
        &episodes,
    );
    let max = task_maximum(reports_success);
    let rises: Vec<f64> = per_seed.iter().filter_map(|s| s.rise).collect();
    let rise = (!rises.is_empty()).then(|| mean(&rises));
    let range = mean(&col(|s| s.range));
    let seeds_where = |f: fn(&SeedResult) -> bool| -> Vec<u64> {
        per_seed.iter().filter(|s| f(s)).map(|s| s.seed).collect()
    };
    MethodResult {
        method,
        seeds: per_seed.len(),
        asymptotic: asym,
        normalised: asym.scaled(1.0 / max),
        of_baseline: asym.scaled(1.0 / baseline.value),
        env_steps: mean(&col(|s| s.env_steps as f64)),
        wall_s: mean(&col(|s| s.wall_s)),
        reached: reach_wall.len(),
        reach_env_steps: (!reach_steps.is_empty()).then(|| stats::bootstrap_mean_ci(&reach_steps)),
        reach_wall_s: (!reach_wall.is_empty()).then(|| stats::bootstrap_mean_ci(&reach_wall)),
        phases,
        few_points_seeds: seeds_where(|s| s.asymptote_points < MIN_ASYMPTOTIC_POINTS),
        few_episodes_seeds: per_seed
            .iter()
            .filter_map(|s| {
                let n = s.final_episodes?;
                (n < min_final_episodes(reports_success)).then_some((s.seed, n))
            })
            .collect(),
        rise,
        still_rising: rise.is_some_and(|r| is_rising(r, range, max)),
        rising_seeds: seeds_where(|s| s.still_rising),
        unfinished_seeds: seeds_where(|s| s.unfinished),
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
    let teachers: Vec<&RunRecord> = Method::with_role(Role::Teacher)
        .filter_map(|m| by_method.get(&m))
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
        .map(|(m, rs)| method_result(*m, rs, &baseline, reports_success))
        .collect();
    // The paper's rule: does state RL (the teacher runs) converge within the budget?
    let teacher_convergence: Vec<(u64, Convergence)> = teachers
        .iter()
        .filter(|t| !t.curve.is_empty())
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
            (t.seed, convergence(&norm, t.total_env_steps))
        })
        .collect();
    let (diff, difficulty_reason) = difficulty(&teacher_convergence, EASY_THRESHOLD_STEPS);
    let find = |m: Method| methods.iter().find(|r| r.method == m);
    let comparisons: Vec<Comparison> = Method::visual_rl()
        .filter(|&m| is_listed(m, by_method.contains_key(&m)))
        .map(|m| {
            let equal_wall_clock = match (find(Method::student()), by_method.get(&m)) {
                (Some(s), Some(runs)) if s.seeds > 0 => {
                    equal_wall_clock(m, s, runs, &baseline, reports_success)
                }
                _ => None,
            };
            let verdict = recommend(
                &baseline,
                find(Method::student()),
                find(m),
                equal_wall_clock.as_ref(),
            );
            Comparison {
                visual: m,
                equal_wall_clock,
                verdict,
            }
        })
        .collect();
    TaskResult {
        task: task.to_string(),
        benchmark: benchmark_of(task),
        unit,
        maximum: task_maximum(reports_success),
        difficulty: diff,
        difficulty_reason,
        teacher_convergence,
        baseline,
        threshold: REACH_FRACTION * baseline.value,
        methods,
        comparisons,
    }
}

/// A visual-RL method's runs read at S2V's total wall-clock (see [`EqualWallClock`]): its
/// seed k at the wall-clock of S2V seed k (paired, as both share the seed), at S2V's mean
/// where seed k has no S2V run.
pub(super) fn equal_wall_clock(
    method: Method,
    s2v: &MethodResult,
    runs: &[&RunRecord],
    baseline: &Baseline,
    reports_success: bool,
) -> Option<EqualWallClock> {
    let per_seed: Vec<EqualWallSeed> = runs
        .iter()
        .filter_map(|r| {
            let own = s2v.per_seed.iter().find(|s| s.seed == r.seed);
            let wall_s = own.map_or(s2v.wall_s, |s| s.wall_s);
            let at = interpolate(&r.curve, wall_s, |p| p.wall_s)?;
            Some(EqualWallSeed {
                seed: r.seed,
                wall_s,
                s2v: own.map(|s| s.of_baseline),
                visual: at / baseline.value,
                visual_wall_s: r.wall_s,
                visual_shorter: r.wall_s < wall_s,
                episodes: episodes_at(&r.curve, wall_s),
            })
        })
        .collect();
    if per_seed.is_empty() {
        return None;
    }
    let in_unit: Vec<f64> = per_seed.iter().map(|s| s.visual * baseline.value).collect();
    let episodes: Vec<Option<usize>> = per_seed.iter().map(|s| s.episodes).collect();
    Some(EqualWallClock {
        method,
        wall_s: s2v.wall_s,
        s2v: s2v.of_baseline,
        visual: unit_interval(reports_success, return_range_of(runs), &in_unit, &episodes)
            .scaled(1.0 / baseline.value),
        visual_shorter: per_seed.iter().filter(|s| s.visual_shorter).count(),
        per_seed,
    })
}

/// The episodes of the evaluation a reading at `wall_s` rests on: the first at or after it
/// (the last, past the curve's end).
fn episodes_at(curve: &[EvalPoint], wall_s: f64) -> Option<usize> {
    curve
        .iter()
        .filter(|p| p.wall_s >= wall_s)
        .min_by(|a, b| a.wall_s.total_cmp(&b.wall_s))
        .or_else(|| curve.iter().max_by(|a, b| a.wall_s.total_cmp(&b.wall_s)))
        .and_then(|p| p.episodes)
}

/// The visual-RL methods a report compares S2V with: AAC always (the paper's baseline, so
/// every report has its recommendation), the others where some task has their runs.
pub fn reported_visual_methods(tasks: &[TaskResult]) -> Vec<Method> {
    Method::visual_rl()
        .filter(|&m| is_listed(m, tasks.iter().any(|t| t.method(m).is_some())))
        .collect()
}

/// The one rule for which visual-RL methods a task or report lists.
fn is_listed(m: Method, has_runs: bool) -> bool {
    m == Method::Aac || has_runs
}

/// rliable's aggregates of S2V and the visual-RL method `visual` over the tasks with results
/// of both.
pub fn aggregate(tasks: &[TaskResult], visual: Method) -> Aggregates {
    let pair = [Method::student(), visual];
    let both: Vec<&TaskResult> = tasks
        .iter()
        .filter(|t| {
            pair.iter()
                .all(|m| t.method(*m).is_some_and(|r| !r.per_seed.is_empty()))
        })
        .collect();
    let scores = |m: Method, f: fn(&SeedResult) -> f64| -> Vec<Vec<f64>> {
        both.iter()
            .map(|t| t.method(m).unwrap().per_seed.iter().map(f).collect())
            .collect()
    };
    let taus = stats::tau_grid(0.0, 1.0, 101);
    let methods = pair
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
        &scores(Method::student(), |x| x.asymptotic),
        &scores(visual, |x| x.asymptotic),
        BOOTSTRAP_REPS,
        BOOTSTRAP_SEED,
    );
    Aggregates {
        visual,
        tasks: both.iter().map(|t| t.task.clone()).collect(),
        methods,
        p_s2v_over_visual: p,
        taus,
        bootstrap_reps: BOOTSTRAP_REPS,
        bootstrap_seed: BOOTSTRAP_SEED,
    }
}

/// Per-task results and aggregates of a set of runs (no files written).
pub fn analyse(runs: &[RunRecord]) -> (Vec<TaskResult>, Vec<Aggregates>) {
    let mut by_task: BTreeMap<&str, Vec<&RunRecord>> = BTreeMap::new();
    for r in runs {
        by_task.entry(&r.task).or_default().push(r);
    }
    let tasks: Vec<TaskResult> = by_task
        .iter()
        .map(|(task, rs)| analyse_task(task, rs))
        .collect();
    let agg = reported_visual_methods(&tasks)
        .into_iter()
        .map(|m| aggregate(&tasks, m))
        .collect();
    (tasks, agg)
}
