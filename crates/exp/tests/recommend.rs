//! The recommendation's branches, the aggregates and the CSV on constructed runs.
//!
//! Every run below has 21 evaluations at i/20 of 10 000 env steps and of its wall-clock. A
//! converged run rises linearly over the first half and then holds: value
//! `final × min(i, 10)/10`. Its asymptotic value (the last three points, as only the last lies
//! in the last 3% of steps) is its `final`, it is not still rising, and it first reaches a
//! threshold `x` at the first i with `final × i/10 ≥ x`. A rising run ([`rising`]) climbs to
//! the end instead: `final × i/20`.

use std::path::PathBuf;

use s2v_exp::metrics::EvalPoint;
use s2v_exp::report::{analyse, analyse_task, csv_text, BaselineSource, TaskResult, CSV_HEADER};
use s2v_exp::runs::{Method, RunRecord, RunStatus};

const TASK: &str = "dmc/cartpole-swingup";
const STEPS: u64 = 10_000;
/// Every S2V run's teacher: 10 000 env steps, 200 s.
const TEACHER: (u64, f64) = (10_000, 200.0);

/// The one place a constructed run is built: converged (see the module doc).
fn run(task: &str, method: Method, seed: u64, final_value: f64, wall: f64) -> RunRecord {
    shaped(task, method, seed, wall, |i| {
        final_value * i.min(10) as f64 / 10.0
    })
}

/// A run still rising at its end: linear to `final_value` at its last evaluation.
fn rising(task: &str, method: Method, seed: u64, final_value: f64, wall: f64) -> RunRecord {
    shaped(task, method, seed, wall, |i| final_value * i as f64 / 20.0)
}

fn shaped(
    task: &str,
    method: Method,
    seed: u64,
    wall: f64,
    value: impl Fn(u64) -> f64,
) -> RunRecord {
    let curve = (0..=20u64)
        .map(|i| EvalPoint {
            env_steps: STEPS * i / 20,
            wall_s: wall * i as f64 / 20.0,
            value: value(i),
            episodes: None,
        })
        .collect();
    RunRecord {
        path: PathBuf::from(format!("{task}/{method:?}/seed{seed}")),
        method,
        task: task.to_string(),
        seed,
        reports_success: false,
        curve,
        total_env_steps: STEPS,
        wall_s: wall,
        phases: [
            ("collect", 0.5 * wall),
            ("update", 0.3 * wall),
            ("checkpoint", 0.0),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect(),
        teacher_cost: (method == Method::Dagger).then_some(TEACHER),
        scripted_teacher: false,
        status: RunStatus::Finished,
    }
}

/// Teachers scoring 790, 800, 810 (baseline 800, threshold 720), then S2V (stage 2 lasting
/// `s2v_wall` s) and AAC (`aac_wall` s) with the given finals, one per seed.
fn task(s2v: &[f64], s2v_wall: f64, aac: &[f64], aac_wall: f64) -> (Vec<RunRecord>, TaskResult) {
    let mut runs = Vec::new();
    for (seed, v) in [790.0, 800.0, 810.0].iter().enumerate() {
        runs.push(run(TASK, Method::Sac, seed as u64, *v, 200.0));
    }
    for (seed, v) in s2v.iter().enumerate() {
        runs.push(run(TASK, Method::Dagger, seed as u64, *v, s2v_wall));
    }
    for (seed, v) in aac.iter().enumerate() {
        runs.push(run(TASK, Method::Aac, seed as u64, *v, aac_wall));
    }
    let refs: Vec<&RunRecord> = runs.iter().collect();
    let t = analyse_task(TASK, &refs);
    (runs, t)
}

#[test]
fn a_method_cut_after_two_evaluations_gets_no_final_performance_ranking() {
    // Without the cut, S2V {780, 790, 800} against AAC {300, 320, 340} is "higher final
    // performance" (the test below). Keep only AAC's last two evaluations, as a run stopped
    // early by its wall-clock budget has: its final value is no asymptote any more.
    let (mut runs, _) = task(&[780.0, 790.0, 800.0], 100.0, &[300.0, 320.0, 340.0], 300.0);
    for r in runs.iter_mut().filter(|r| r.method == Method::Aac) {
        r.curve.drain(..r.curve.len() - 2);
    }
    let refs: Vec<&RunRecord> = runs.iter().collect();
    let t = analyse_task(TASK, &refs);
    assert_eq!(t.method(Method::Aac).unwrap().few_points_seeds, [0, 1, 2]);
    assert!(!t.method(Method::Aac).unwrap().still_rising);
    assert_eq!(t.verdict().final_winner, None);
    let text = &t.verdict().text;
    assert!(
        text.contains("no final-performance ranking: AAC's final value is not an asymptote (seed(s) 0, 1, 2 stopped after fewer than 3 evaluations"),
        "{text}"
    );
    // The wall-clock reading is unaffected: S2V still reaches 90% and AAC does not.
    assert_eq!(t.verdict().faster, Some(Method::Dagger));
}

#[test]
fn s2v_wins_when_its_ci_lies_above() {
    let (_, t) = task(&[780.0, 790.0, 800.0], 100.0, &[300.0, 320.0, 340.0], 300.0);
    assert_eq!(t.baseline.source, BaselineSource::Teacher);
    assert!((t.baseline.value - 800.0).abs() < 1e-9);
    assert!((t.threshold - 720.0).abs() < 1e-9);
    let s = t.method(Method::Dagger).unwrap();
    // (780 + 790 + 800) / 3 / 800 = 0.9875 of the teacher.
    assert!((s.of_baseline.mean - 0.9875).abs() < 1e-12);
    // Final 800 reaches 720 at i = 9: 200 s of teacher + 100 × 9/20 = 245 s.
    let seed2 = s.per_seed.iter().find(|x| x.seed == 2).unwrap();
    assert_eq!(seed2.reach_wall_s, Some(245.0));
    assert_eq!(seed2.reach_env_steps, Some(10_000 + 4_500));
    assert_eq!(t.verdict().final_winner, Some(Method::Dagger));
    assert_eq!(t.verdict().faster, Some(Method::Dagger));
    let text = &t.verdict().text;
    assert!(text.starts_with("**S2V DAgger (stage 1 + 2)**:"), "{text}");
    assert!(
        text.contains("AAC never reaches 90% of the teacher's final performance (0/3 seeds)"),
        "{text}"
    );
    assert!(!text.contains("its own"), "{text}");
}

#[test]
fn aac_wins_when_its_ci_lies_above() {
    let (_, t) = task(&[300.0, 320.0, 340.0], 100.0, &[780.0, 790.0, 800.0], 300.0);
    assert_eq!(t.verdict().final_winner, Some(Method::Aac));
    assert_eq!(t.verdict().faster, Some(Method::Aac));
    let text = &t.verdict().text;
    assert!(text.starts_with("**Visual RL (AAC)**:"), "{text}");
    assert!(text.contains("S2V never reaches"), "{text}");
}

#[test]
fn overlapping_cis_are_no_significant_difference() {
    // Finals 760/800/840 vs 750/800/850: CIs overlap. Times to 720 (i = 10, 9, 9): S2V 250,
    // 245, 245 s (teacher included); AAC (540 s runs) 270, 243, 243 s: the bootstrap
    // intervals [245, 250] and [243, 270] overlap too.
    let (_, t) = task(&[760.0, 800.0, 840.0], 100.0, &[750.0, 800.0, 850.0], 540.0);
    let s = t.method(Method::Dagger).unwrap();
    let a = t.method(Method::Aac).unwrap();
    let times = |m: &s2v_exp::report::MethodResult| {
        m.per_seed
            .iter()
            .map(|x| x.reach_wall_s.unwrap())
            .collect::<Vec<_>>()
    };
    assert_eq!(times(s), vec![250.0, 245.0, 245.0]);
    assert_eq!(times(a), vec![270.0, 243.0, 243.0]);
    assert_eq!(t.verdict().final_winner, None);
    assert_eq!(t.verdict().faster, None);
    let text = &t.verdict().text;
    assert!(
        text.starts_with("**No significant difference at 3 seeds**"),
        "{text}"
    );
    assert!(text.contains("no significant difference in wall-clock to 90% of the teacher's final performance at 3 seeds"), "{text}");
}

#[test]
fn a_tie_in_final_performance_with_a_faster_s2v() {
    // As above but AAC runs last 2000 s: it reaches 720 at 1000, 900, 900 s.
    let (_, t) = task(
        &[760.0, 800.0, 840.0],
        100.0,
        &[750.0, 800.0, 850.0],
        2000.0,
    );
    assert_eq!(t.verdict().final_winner, None);
    assert_eq!(t.verdict().faster, Some(Method::Dagger));
    // At S2V's 300 s, AAC is at 3/10 of its final: S2V is ahead there.
    assert_eq!(t.verdict().at_equal_wall_clock, Some(Method::Dagger));
    let text = &t.verdict().text;
    assert!(
        text.starts_with("**S2V DAgger (stage 1 + 2) at equal wall-clock**"),
        "{text}"
    );
    assert!(
        text.contains("at S2V's wall-clock (300 s, stage 1 + 2) S2V 100% ["),
        "{text}"
    );
    assert!(text.contains("vs AAC 30% ["), "{text}");
    assert!(text.contains("(S2V ahead, 95% CIs separate)"), "{text}");
    assert!(
        text.contains("no significant difference in final performance at 3 seeds"),
        "{text}"
    );
}

#[test]
fn one_method_never_reaching_the_threshold() {
    // S2V 730/760/790 all reach 720; AAC 650/700/715 never do (a rising curve peaks at its
    // final). Final CIs: 760 ± 74.5 vs 688.3 ± 82.8: they overlap, so no final winner.
    let (_, t) = task(&[730.0, 760.0, 790.0], 100.0, &[650.0, 700.0, 715.0], 300.0);
    let a = t.method(Method::Aac).unwrap();
    assert_eq!((a.reached, a.seeds), (0, 3));
    assert!(a.reach_wall_s.is_none());
    assert_eq!(t.verdict().final_winner, None);
    assert_eq!(t.verdict().faster, Some(Method::Dagger));
    let text = &t.verdict().text;
    assert!(text.contains("AAC never reaches 90% of the teacher's final performance (0/3 seeds) while S2V does in all 3"), "{text}");
    // Partly reached: no wall-clock claim.
    let (_, t) = task(&[730.0, 760.0, 790.0], 100.0, &[650.0, 700.0, 760.0], 300.0);
    assert_eq!(t.verdict().faster, None);
    assert!(
        t.verdict()
            .text
            .contains("by AAC in 1/3: no wall-clock comparison"),
        "{}",
        t.verdict().text
    );
}

#[test]
fn aac_higher_in_the_end_but_behind_at_s2vs_wall_clock() {
    // S2V 600/620/640 (75-80% of the teacher, never 90%) in 300 s; AAC rises over 2000 s to
    // 750/800/850: final CIs [569.8, 669.7] vs [675.8, 924.2] separate for AAC, but at 300 s
    // AAC is at 3/10 of that (225-255), far below S2V.
    let (_, t) = task(
        &[600.0, 620.0, 640.0],
        100.0,
        &[750.0, 800.0, 850.0],
        2000.0,
    );
    assert_eq!(t.verdict().final_winner, Some(Method::Aac));
    assert_eq!(t.verdict().at_equal_wall_clock, Some(Method::Dagger));
    let text = &t.verdict().text;
    assert!(text.starts_with("**Visual RL (AAC)**:"), "{text}");
    assert!(text.contains("S2V 78% [71, 84] vs AAC 30% ["), "{text}");
    assert!(text.contains("(S2V ahead, 95% CIs separate)"), "{text}");
    // Equal finals and equal run lengths: no side at equal wall-clock either.
    let (_, t) = task(&[760.0, 800.0, 840.0], 100.0, &[750.0, 800.0, 850.0], 300.0);
    assert_eq!(t.verdict().at_equal_wall_clock, None);
    assert!(
        t.verdict().text.contains("(no significant difference)"),
        "{}",
        t.verdict().text
    );
}

#[test]
fn one_seed_never_names_a_winner_and_no_teacher_means_the_task_maximum() {
    let runs = [
        run(TASK, Method::Dagger, 0, 900.0, 100.0),
        run(TASK, Method::Aac, 0, 100.0, 300.0),
    ];
    let refs: Vec<&RunRecord> = runs.iter().collect();
    let t = analyse_task(TASK, &refs);
    assert_eq!(t.baseline.source, BaselineSource::TaskMaximum);
    assert!((t.threshold - 900.0).abs() < 1e-9);
    assert_eq!(t.verdict().final_winner, None);
    assert_eq!(t.verdict().faster, None);
    let text = &t.verdict().text;
    assert!(
        text.starts_with("**No significant difference at 1 seed**"),
        "{text}"
    );
    assert!(text.contains("of the task's maximum"), "{text}");
}

#[test]
fn aggregates_of_constructed_runs() {
    let (runs, _) = task(&[780.0, 790.0, 800.0], 100.0, &[300.0, 320.0, 340.0], 300.0);
    let (tasks, aggs) = analyse(&runs);
    assert_eq!(tasks.len(), 1);
    // Without DrQ-v2 runs, S2V is aggregated against AAC only.
    assert_eq!(aggs.len(), 1);
    let agg = &aggs[0];
    assert_eq!(agg.visual, Method::Aac);
    assert_eq!(agg.tasks, vec![TASK.to_string()]);
    // Every S2V run beats every AAC run: P = 1, in every resample too.
    let p = agg.p_s2v_over_visual.unwrap();
    assert_eq!((p.estimate, p.lo, p.hi), (1.0, 1.0, 1.0));
    // IQM of 0.78, 0.79, 0.80 (n = 3: nothing trimmed) = 0.79.
    let s2v = agg
        .methods
        .iter()
        .find(|m| m.method == Method::Dagger)
        .unwrap();
    assert!((s2v.iqm.unwrap().estimate - 0.79).abs() < 1e-12);
    assert_eq!(s2v.runs, 3);
    // Profile at τ = 0.5: all S2V runs above, no AAC run above.
    let at = agg
        .taus
        .iter()
        .position(|t| (t - 0.5).abs() < 1e-9)
        .unwrap();
    assert_eq!(s2v.profile.as_ref().unwrap()[at].estimate, 1.0);
    let aac = agg
        .methods
        .iter()
        .find(|m| m.method == Method::Aac)
        .unwrap();
    assert_eq!(aac.profile.as_ref().unwrap()[at].estimate, 0.0);
}

#[test]
fn each_visual_rl_method_gets_its_own_aggregates() {
    // S2V {780, 790, 800} against AAC {300, 320, 340} on the task, and against DrQ-v2 runs
    // that win two of three seeds: 850, 850, 700.
    let (mut runs, _) = task(&[780.0, 790.0, 800.0], 100.0, &[300.0, 320.0, 340.0], 300.0);
    for (seed, v) in [850.0, 850.0, 700.0].iter().enumerate() {
        runs.push(run(TASK, Method::Drqv2, seed as u64, *v, 300.0));
    }
    let (_, aggs) = analyse(&runs);
    let visual: Vec<Method> = aggs.iter().map(|a| a.visual).collect();
    assert_eq!(visual, [Method::Aac, Method::Drqv2]);
    let drq = &aggs[1];
    assert_eq!(drq.tasks, vec![TASK.to_string()]);
    let methods: Vec<Method> = drq.methods.iter().map(|m| m.method).collect();
    assert_eq!(methods, [Method::Dagger, Method::Drqv2]);
    // P(S2V > DrQ-v2) over the 9 seed pairs: each S2V run beats only the 700 run: 3/9.
    let p = drq.p_s2v_over_visual.unwrap();
    assert!((p.estimate - 1.0 / 3.0).abs() < 1e-12, "{p:?}");
    // AAC's aggregates are unchanged by the DrQ-v2 runs.
    assert_eq!(aggs[0].p_s2v_over_visual.unwrap().estimate, 1.0);
    // DrQ-v2's IQM of 0.70, 0.85, 0.85 (nothing trimmed at n = 3) = 0.8.
    assert!((drq.methods[1].iqm.unwrap().estimate - 0.8).abs() < 1e-12);
}

#[test]
fn csv_has_one_row_per_evaluation_point() {
    let (mut runs, _) = task(&[780.0], 100.0, &[300.0], 300.0);
    runs.push(run("dmc/odd,\"name\"", Method::Aac, 7, 500.0, 10.0));
    let (tasks, _) = analyse(&runs);
    let (text, rows) = csv_text(&runs, &tasks);
    let lines: Vec<&str> = text.lines().collect();
    // 3 teachers + 1 S2V + 1 AAC + 1 odd run, 21 points each.
    assert_eq!(rows, 6 * 21);
    assert_eq!(lines.len(), 1 + rows);
    assert_eq!(lines[0], CSV_HEADER.join(","));
    assert_eq!(
        lines[0],
        "task,benchmark,method,seed,env_steps,wall_s,run_env_steps,run_wall_s,value,unit,normalised,of_baseline"
    );
    // S2V's last point: counted 10 000 + 10 000 steps and 200 + 100 s; value 780 = 0.78 of
    // the task maximum and 780/800 = 0.975 of the teacher.
    assert!(
        lines.contains(
            &"dmc/cartpole-swingup,DMControl,S2V,0,20000,300,10000,100,780,return,0.78,0.975"
        ),
        "{}",
        lines.iter().rfind(|l| l.contains(",S2V,")).unwrap()
    );
    // Teacher rows are exported too, with their own clock.
    assert!(lines.contains(
        &"dmc/cartpole-swingup,DMControl,teacher,1,10000,200,10000,200,800,return,0.8,1"
    ));
    // A field with a comma and quotes is quoted, quotes doubled; without a teacher the
    // baseline is the task maximum (return 1000).
    assert!(
        lines.contains(
            &"\"dmc/odd,\"\"name\"\"\",DMControl,AAC,7,10000,10,10000,10,500,return,0.5,0.5"
        ),
        "{:?}",
        lines.last()
    );
}

#[test]
fn runs_without_evaluations_are_not_a_tie() {
    let mut empty = run(TASK, Method::Aac, 0, 500.0, 100.0);
    empty.curve.clear();
    let runs = [run(TASK, Method::Dagger, 0, 900.0, 100.0), empty];
    let refs: Vec<&RunRecord> = runs.iter().collect();
    let t = analyse_task(TASK, &refs);
    assert_eq!(t.method(Method::Aac).unwrap().seeds, 0);
    assert!(
        t.verdict()
            .text
            .starts_with("not enough runs: 1 S2V and 0 AAC seeds"),
        "{}",
        t.verdict().text
    );
}

#[test]
fn equal_wall_clock_reads_each_aac_seed_at_its_s2v_seeds_finish() {
    // S2V finishes at 200 + 100 = 300 s. AAC runs 2000 s rising to 750/800/850 by 1000 s: at
    // 300 s it is at 3/10 of its final (0.3 × 750 = 225, 240, 255).
    let (_, t) = task(
        &[760.0, 800.0, 840.0],
        100.0,
        &[750.0, 800.0, 850.0],
        2000.0,
    );
    let e = t.aac().equal_wall_clock.as_ref().expect("both methods ran");
    assert!((e.wall_s - 300.0).abs() < 1e-9, "{}", e.wall_s);
    let got: Vec<f64> = e.per_seed.iter().map(|s| s.visual * 800.0).collect();
    for (g, want) in got.iter().zip([225.0, 240.0, 255.0]) {
        assert!((g - want).abs() < 1e-9, "{got:?}");
    }
    assert!((e.visual.mean - 240.0 / 800.0).abs() < 1e-12);
    assert!(
        (e.s2v.mean - 1.0).abs() < 1e-12,
        "S2V at 800/800 of its teacher"
    );
    assert_eq!(e.visual_shorter, 0);
    // The per-seed table pairs each student with its own teacher (760/790, 800/800, 840/810)
    // and prints AAC at that wall-clock in the task's unit and as a share of the teacher.
    let table = s2v_exp::report::seed_table(&t);
    assert!(
        table.contains("| 0 | 790.0 | 760.0 | 96% | 300 s | 225.0 (28%) | 750.0 | 2000 s |"),
        "{table}"
    );
    assert!(table.contains("| 2 | 810.0 | 840.0 | 104% |"), "{table}");
    assert!(
        table
            .lines()
            .last()
            .unwrap()
            .starts_with("| mean [95% CI] | 800.0 ["),
        "{table}"
    );
    // An AAC shorter than S2V is read at its final value, counted and marked.
    let (_, short) = task(&[800.0, 800.0], 100.0, &[400.0, 500.0], 50.0);
    let e = short.aac().equal_wall_clock.as_ref().unwrap();
    assert_eq!(e.visual_shorter, 2);
    assert!((e.visual.mean - 450.0 / 800.0).abs() < 1e-12);
    let table = s2v_exp::report::seed_table(&short);
    assert!(
        table.contains("| 0 | 790.0 | 800.0 | 101% | 300 s | 400.0 (50%) ‡ |"),
        "{table}"
    );
}

#[test]
fn no_equal_wall_clock_verdict_where_aac_ran_shorter_than_s2v() {
    // S2V 780/800/820 in 200 + 100 = 300 s; AAC 300/320/340 in 250 s, 290 s and (seed 2) 400 s.
    // Read at its final value, AAC is far behind, which the old report called "S2V ahead at
    // equal wall-clock"; but seeds 0 and 1 never ran to S2V's 300 s.
    let mut runs = Vec::new();
    for (seed, v) in [790.0, 800.0, 810.0].iter().enumerate() {
        runs.push(run(TASK, Method::Sac, seed as u64, *v, 200.0));
    }
    for (seed, (s, (a, w))) in [780.0, 800.0, 820.0]
        .iter()
        .zip([(300.0, 250.0), (320.0, 290.0), (340.0, 400.0)])
        .enumerate()
    {
        runs.push(run(TASK, Method::Dagger, seed as u64, *s, 100.0));
        runs.push(run(TASK, Method::Aac, seed as u64, a, w));
    }
    let refs: Vec<&RunRecord> = runs.iter().collect();
    let t = analyse_task(TASK, &refs);
    let e = t.aac().equal_wall_clock.as_ref().unwrap();
    assert_eq!(e.visual_shorter, 2);
    assert_eq!(t.verdict().at_equal_wall_clock, None);
    let why = t.verdict().equal_wall_clock_refused.as_deref().unwrap();
    assert!(
        why.contains("AAC seed 0 ran 250 s, less than its S2V seed (300 s, stage 1 + 2)"),
        "{why}"
    );
    assert!(why.contains("AAC seed 1 ran 290 s"), "{why}");
    assert!(!why.contains("seed 2"), "{why}");
    let text = &t.verdict().text;
    assert!(
        text.contains("no verdict at equal wall-clock: AAC seed 0 ran 250 s"),
        "{text}"
    );
    assert!(!text.contains("S2V ahead, 95% CIs separate"), "{text}");
    // Final performance does not depend on equal time: S2V still wins there.
    assert_eq!(t.verdict().final_winner, Some(Method::Dagger));
    // With every AAC seed run at least as long, the same finals give the verdict.
    let (_, long) = task(&[780.0, 800.0, 820.0], 100.0, &[300.0, 320.0, 340.0], 300.0);
    assert_eq!(long.verdict().at_equal_wall_clock, Some(Method::Dagger));
    assert_eq!(long.verdict().equal_wall_clock_refused, None);
}

#[test]
fn a_method_still_rising_gets_no_final_performance_ranking() {
    // S2V converged at 780/790/800; AAC climbs to 300/320/340 at its last evaluation. The CIs
    // separate (the old verdict: "S2V, higher final performance"), but AAC's last window
    // (0.95 × final) is 0.125 × final above the stretch before it: still rising.
    let mut runs = Vec::new();
    for (seed, v) in [790.0, 800.0, 810.0].iter().enumerate() {
        runs.push(run(TASK, Method::Sac, seed as u64, *v, 200.0));
    }
    for (seed, (s, a)) in [780.0, 790.0, 800.0]
        .iter()
        .zip([300.0, 320.0, 340.0])
        .enumerate()
    {
        runs.push(run(TASK, Method::Dagger, seed as u64, *s, 100.0));
        runs.push(rising(TASK, Method::Aac, seed as u64, a, 300.0));
    }
    let refs: Vec<&RunRecord> = runs.iter().collect();
    let t = analyse_task(TASK, &refs);
    let a = t.method(Method::Aac).unwrap();
    assert!(a.still_rising);
    assert_eq!(a.rising_seeds, vec![0, 1, 2]);
    // The asymptote is the mean of the last three points: 0.95 × (300, 320, 340).
    assert!(
        (a.asymptotic.mean - 0.95 * 320.0).abs() < 1e-9,
        "{:?}",
        a.asymptotic
    );
    assert!(!t.method(Method::Dagger).unwrap().still_rising);
    assert_eq!(t.verdict().final_winner, None);
    assert_eq!(t.verdict().still_rising, vec![Method::Aac]);
    let text = &t.verdict().text;
    assert!(!text.contains("higher final performance"), "{text}");
    assert!(
        text.contains("no final-performance ranking: AAC is still rising at its budget's end"),
        "{text}"
    );
    // At S2V's 300 s AAC has run its whole 300 s: S2V is ahead at equal wall-clock.
    assert_eq!(t.verdict().at_equal_wall_clock, Some(Method::Dagger));
    assert!(
        text.starts_with("**S2V DAgger (stage 1 + 2) at equal wall-clock**"),
        "{text}"
    );
}
