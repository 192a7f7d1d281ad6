//! The report from a small synthetic set of run directories.

use std::path::Path;

use s2v_exp::report::{write_csv, write_report, write_report_with, ReportOptions};
use s2v_exp::runs::{load_runs, LoadOptions, RunStatus};
use s2v_learn::record::{Method, MetricsRow, RunMeta, TeacherInfo};
use serde_json::json;

/// Writes a run whose evaluation value rises linearly to `final_value + seed` over the first
/// half of `steps` and then holds it (a converged run), through the typed records the
/// trainers write: 21 rows at i/20 of `steps`, each with an evaluation.
#[allow(clippy::too_many_arguments)]
fn write_run(
    dir: &Path,
    kind: &str,
    task: &str,
    success: bool,
    seed: u64,
    steps: u64,
    final_value: f64,
    teacher: Option<(u64, f64)>,
) {
    let shape = Shape {
        value: &|i| final_value * i.min(10) as f64 / 10.0 + seed as f64,
        rows: 21,
        episodes: None,
    };
    write_shaped(dir, kind, task, success, seed, steps, teacher, &shape);
}

/// A run's rows: row i (of `rows`, at i/20 of the budget) has the evaluation `value(i)`.
struct Shape<'a> {
    value: &'a dyn Fn(u64) -> f64,
    rows: u64,
    episodes: Option<usize>,
}

#[allow(clippy::too_many_arguments)]
fn write_shaped(
    dir: &Path,
    kind: &str,
    task: &str,
    success: bool,
    seed: u64,
    steps: u64,
    teacher: Option<(u64, f64)>,
    shape: &Shape,
) {
    std::fs::create_dir_all(dir).unwrap();
    let method = Method::parse(kind).unwrap();
    let mut spec = s2v_envs::make(task).unwrap().spec().clone();
    spec.reports_success = success;
    let meta = RunMeta {
        method,
        task: spec,
        seed,
        total_env_steps: steps,
        max_wall_s: 0.0,
        teacher: teacher.map(|(s, w)| TeacherInfo {
            checkpoint: "teacher".into(),
            method: Some(Method::Sac),
            task: task.into(),
            env_steps: s,
            wall_s: w,
        }),
        versions: json!({}),
        git_commit: "test".into(),
        machine: json!({}),
        real_assets: json!({}),
        runtime: json!({}),
        env_threads: 1,
        visual_preset: None,
        replay_bytes: 0,
        started_unix: 0,
    };
    std::fs::write(dir.join("meta.json"), serde_json::to_string(&meta).unwrap()).unwrap();
    let mut lines = String::new();
    for i in 0..shape.rows {
        let env_steps = steps * i / 20;
        let frac = i as f64 / 20.0;
        let value = (shape.value)(i);
        let mut row = MetricsRow {
            task: task.into(),
            method: Some(method),
            seed,
            env_steps,
            wall_s: env_steps as f64 / 50.0,
            time_collect_s: frac * 10.0,
            time_update_s: frac * 20.0,
            time_render_s: frac * 5.0,
            time_eval_s: frac,
            ..Default::default()
        };
        if success {
            row.eval_success = Some(value / 100.0);
        } else {
            row.eval_return = Some(value);
        }
        row.eval_episodes = shape.episodes;
        lines.push_str(&serde_json::to_string(&row).unwrap());
        lines.push('\n');
    }
    std::fs::write(dir.join("metrics.jsonl"), lines).unwrap();
}

#[test]
fn report_from_synthetic_runs_has_figures_table_and_metrics() {
    let root = tempfile::tempdir().unwrap();
    let r = root.path();
    for seed in 0..3 {
        write_run(
            &r.join(format!("cartpole/sac/seed{seed}")),
            "sac",
            "dmc/cartpole-swingup",
            false,
            seed,
            10_000,
            800.0,
            None,
        );
        write_run(
            &r.join(format!("cartpole/dagger/seed{seed}")),
            "dagger",
            "dmc/cartpole-swingup",
            false,
            seed,
            2_000,
            780.0,
            Some((10_000, 200.0)),
        );
        write_run(
            &r.join(format!("cartpole/aac/seed{seed}")),
            "aac",
            "dmc/cartpole-swingup",
            false,
            seed,
            10_000,
            300.0,
            None,
        );
        write_run(
            &r.join(format!("hammer/dagger/seed{seed}")),
            "dagger",
            "adroit/hammer-v1",
            true,
            seed,
            1_000,
            90.0,
            Some((5_000, 100.0)),
        );
        write_run(
            &r.join(format!("hammer/aac/seed{seed}")),
            "aac",
            "adroit/hammer-v1",
            true,
            seed,
            5_000,
            85.0,
            None,
        );
    }
    let out = r.join("report");
    let summary = write_report(
        r,
        &out,
        &ReportOptions {
            title: "Test report".into(),
            scale_note: "tiny".into(),
        },
    )
    .unwrap();
    assert_eq!(summary.runs, 15);
    assert_eq!(summary.tasks.len(), 2);

    for name in [
        "overview",
        "wallclock_breakdown",
        "performance_profile_aac",
        "aggregates_aac",
        "curves_steps_dmc_cartpole-swingup",
        "curves_wall_adroit_hammer-v1",
    ] {
        let png = std::fs::read(out.join(format!("{name}.png"))).unwrap();
        assert!(
            png.len() > 2000 && png.starts_with(b"\x89PNG"),
            "{name}.png"
        );
        // IHDR width and height: twice the SVG's 720 x 450.
        let dim = |at: usize| u32::from_be_bytes(png[at..at + 4].try_into().unwrap());
        assert_eq!((dim(16), dim(20)), (1440, 900), "{name}.png at 2x");
        let svg = std::fs::read_to_string(out.join(format!("{name}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.len() > 2000, "{name}.svg");
        let pdf = std::fs::read(out.join(format!("{name}.pdf"))).unwrap();
        assert!(pdf.starts_with(b"%PDF") && pdf.len() > 2000, "{name}.pdf");
    }
    let curves =
        std::fs::read_to_string(out.join("curves_steps_dmc_cartpole-swingup.svg")).unwrap();
    assert!(
        curves.contains("environment steps") && curves.contains("S2V DAgger"),
        "axis label and legend"
    );
    // One task per benchmark: a benchmark group and its difficulty group are one group.
    let overview = std::fs::read_to_string(out.join("overview.svg")).unwrap();
    assert_eq!(
        overview.matches("DMControl").count(),
        1,
        "DMControl drawn once"
    );
    assert!(overview.contains("DMControl · easy"), "merged label");
    // The breakdown names stage 1 and leaves out the phase no run timed (checkpoint).
    let breakdown = std::fs::read_to_string(out.join("wallclock_breakdown.svg")).unwrap();
    assert!(breakdown.contains("stage 1 (teacher)") && breakdown.contains("total per seed"));
    assert!(!breakdown.contains("checkpoint"), "zero phase left out");

    // Asymptotic: the last three points (only the last lies in the last 3%): final + seed.
    let cart = &summary
        .tasks
        .iter()
        .find(|t| t.task == "dmc/cartpole-swingup")
        .unwrap();
    let aac = cart.method(Method::Aac).unwrap();
    assert!(
        (aac.asymptotic.mean - 301.0).abs() < 1e-9,
        "{}",
        aac.asymptotic.mean
    );
    let dagger = cart.method(Method::Dagger).unwrap();
    assert!(
        (dagger.env_steps - 12_000.0).abs() < 1e-9,
        "S2V counts stage 1 + 2"
    );
    // Teachers score 800, 801, 802: the baseline is their mean.
    assert!((cart.baseline.value - 801.0).abs() < 1e-9);
    assert_eq!(cart.verdict().final_winner, Some(Method::Dagger));
    assert_eq!(cart.difficulty, s2v_exp::metrics::Difficulty::Easy);
    // Aggregates over both tasks. Hammer: S2V {90, 91, 92} vs AAC {85, 86, 87}, cartpole:
    // {780, 781, 782} vs {301, 302, 303}: S2V wins all 9 pairs of each task, P = 1.
    let aac = summary.aggregates_vs(Method::Aac).unwrap();
    let p = aac.p_s2v_over_visual.unwrap();
    assert_eq!(p.estimate, 1.0);
    assert_eq!(aac.tasks.len(), 2);
    assert!(
        summary.aggregates_vs(Method::Drqv2).is_none(),
        "no DrQ-v2 runs here"
    );

    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let rows: Vec<&str> = md
        .lines()
        .filter(|l| l.starts_with("| dmc/") || l.starts_with("| adroit/"))
        .collect();
    assert_eq!(
        rows.len(),
        2 + 2 + 2 + 5,
        "one row per task in the performance, threshold and equal-wall-clock tables, one cost \
         row per method"
    );
    let hammer = rows
        .iter()
        .find(|l| l.starts_with("| adroit/hammer-v1 | "))
        .unwrap();
    assert!(
        hammer.contains("99.03 [98.38, 99.68]"),
        "paper's numbers beside measured: {hammer}"
    );
    assert!(
        md.contains("P(S2V > AAC) = 1.000 [1.000, 1.000]"),
        "probability of improvement"
    );
    assert!(md.contains("Agarwal et al."), "rliable cited");
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    let n_figures = 4 + 2 * 2;
    assert_eq!(
        html.matches("<svg").count(),
        n_figures,
        "HTML embeds every figure once"
    );
    assert_eq!(
        html.matches("<figcaption>").count(),
        n_figures,
        "each with a caption"
    );
    assert!(html.contains("class=\"grid\""), "figures in a grid");

    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        1 + 15 * 21,
        "header + one row per evaluation point"
    );
    // To look at the figures: S2V_KEEP_TEST_REPORT=1 keeps the folder and prints it.
    if std::env::var_os("S2V_KEEP_TEST_REPORT").is_some() {
        eprintln!("report kept in {}", root.keep().join("report").display());
    }
}

#[test]
fn csv_alone_from_run_directories() {
    let root = tempfile::tempdir().unwrap();
    for seed in 0..2 {
        write_run(
            &root.path().join(format!("aac/seed{seed}")),
            "aac",
            "adroit/hammer-v1",
            true,
            seed,
            5_000,
            85.0,
            None,
        );
    }
    let path = root.path().join("out/runs.csv");
    let rows = write_csv(root.path(), &path).unwrap();
    assert_eq!(rows, 2 * 21);
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with("task,benchmark,method,seed,env_steps,wall_s,"));
    // Seed 1's last point: success 86% (85 + seed) at 5000 steps, 100 s; normalised 0.86
    // (no teacher: the baseline is 100%).
    assert!(
        lines.contains(&"adroit/hammer-v1,Adroit,AAC,1,5000,100,5000,100,86,success_pct,0.86,0.86"),
        "{:?}",
        lines.last()
    );
    let err = write_csv(&root.path().join("nothing"), &path).unwrap_err();
    assert!(err.to_string().contains("nothing"), "{err}");
}

#[test]
fn empty_folder_is_a_clear_error() {
    let root = tempfile::tempdir().unwrap();
    let err = write_report(
        root.path(),
        &root.path().join("r"),
        &ReportOptions::default(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("no run directories"), "{err}");
}

#[test]
fn a_cut_or_empty_run_is_left_out_as_incomplete() {
    let root = tempfile::tempdir().unwrap();
    let r = root.path();
    for seed in 0..2 {
        write_run(
            &r.join(format!("sac/seed{seed}")),
            "sac",
            "dmc/cartpole-swingup",
            false,
            seed,
            10_000,
            800.0,
            None,
        );
    }
    // Seed 1's last line (its final evaluation) is cut mid-write: the run did not finish.
    let m = r.join("sac/seed1/metrics.jsonl");
    let text = std::fs::read_to_string(&m).unwrap();
    let keep = text.trim_end().len() - 20;
    std::fs::write(&m, &text[..keep]).unwrap();
    // Seed 2 has only a cut line: no row to place.
    write_run(
        &r.join("sac/seed2"),
        "sac",
        "dmc/cartpole-swingup",
        false,
        2,
        10_000,
        800.0,
        None,
    );
    let m2 = r.join("sac/seed2/metrics.jsonl");
    let first = std::fs::read_to_string(&m2).unwrap();
    std::fs::write(&m2, &first[..40]).unwrap();
    let set = load_runs(r, &LoadOptions::default()).unwrap();
    let seeds = |v: &[s2v_exp::runs::RunRecord]| v.iter().map(|r| r.seed).collect::<Vec<_>>();
    assert_eq!(seeds(&set.runs), vec![0]);
    assert_eq!(seeds(&set.left_out), vec![1, 2]);
    assert_eq!(set.runs[0].status, RunStatus::BudgetSpent);
    // Asked for, the cut run is reported with its earlier rows; the empty one never is.
    let with = load_runs(
        r,
        &LoadOptions {
            include_unfinished: true,
        },
    )
    .unwrap();
    assert_eq!(seeds(&with.runs), vec![0, 1]);
    assert_eq!(
        with.runs[1].curve.len(),
        20,
        "the cut line is the only one left out"
    );
    assert_eq!(seeds(&with.left_out), vec![2]);
    let summary = write_report(r, &r.join("report"), &ReportOptions::default()).unwrap();
    assert_eq!(summary.runs, 1);
}

/// Three seeds of S2V (with teachers) and AAC on cartpole-swingup; AAC seed 2 is cut after
/// 4 of its 21 evaluations (at 1 500 of 10 000 env steps), as a run killed or still running.
fn with_an_unfinished_aac(r: &Path) {
    for seed in 0..3 {
        write_run(
            &r.join(format!("sac/seed{seed}")),
            "sac",
            "dmc/cartpole-swingup",
            false,
            seed,
            10_000,
            800.0,
            None,
        );
        write_run(
            &r.join(format!("dagger/seed{seed}")),
            "dagger",
            "dmc/cartpole-swingup",
            false,
            seed,
            2_000,
            780.0,
            Some((10_000, 200.0)),
        );
    }
    for seed in 0..2 {
        write_run(
            &r.join(format!("aac/seed{seed}")),
            "aac",
            "dmc/cartpole-swingup",
            false,
            seed,
            10_000,
            300.0,
            None,
        );
    }
    let cut = Shape {
        value: &|i| 60.0 * i as f64,
        rows: 4,
        episodes: None,
    };
    let dir = r.join("aac/seed2");
    write_shaped(
        &dir,
        "aac",
        "dmc/cartpole-swingup",
        false,
        2,
        10_000,
        None,
        &cut,
    );
}

#[test]
fn an_unfinished_run_is_kept_out_of_the_final_table_and_named() {
    let root = tempfile::tempdir().unwrap();
    let r = root.path();
    with_an_unfinished_aac(r);
    let out = r.join("report");
    let summary = write_report(r, &out, &ReportOptions::default()).unwrap();
    // The old report counted it: AAC "final" over three seeds, one of them at 180.
    assert_eq!(summary.runs, 8);
    let t = &summary.tasks[0];
    let aac = t.method(Method::Aac).unwrap();
    assert_eq!(aac.seeds, 2);
    assert!(
        (aac.asymptotic.mean - 300.5).abs() < 1e-9,
        "{:?}",
        aac.asymptotic
    );
    assert_eq!(summary.left_out.len(), 1);
    let note = &summary.left_out[0];
    assert_eq!((note.method, note.seed), (Method::Aac, 2));
    assert!(
        note.why.contains("stopped at 1500 of 10000 env steps"),
        "{}",
        note.why
    );
    assert!(note.why.contains("no done.json"), "{}", note.why);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("**Left out** of every table"), "{md}");
    assert!(
        md.contains(&format!("({})", r.join("aac/seed2").display())),
        "{md}"
    );
    // Its rows are not in the CSV either.
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 8 * 21);

    // Asked for, it is reported, marked and named as included unfinished.
    let include = LoadOptions {
        include_unfinished: true,
    };
    let summary = write_report_with(r, &out, &ReportOptions::default(), &include).unwrap();
    assert_eq!(summary.runs, 9);
    let aac = summary.tasks[0].method(Method::Aac).unwrap();
    assert_eq!((aac.seeds, aac.unfinished_seeds.clone()), (3, vec![2]));
    assert_eq!(summary.included_unfinished.len(), 1);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("**Included although unfinished**"), "{md}");
    let row = md
        .lines()
        .find(|l| l.starts_with("| dmc/cartpole-swingup | "))
        .unwrap();
    // Marked unfinished (*), and still rising (↑): the cut seed climbed to its last row.
    assert!(row.contains("]↑*"), "AAC's cell is marked: {row}");

    // The done.json marker says finished, whatever the rows show.
    std::fs::write(r.join("aac/seed2/done.json"), "{}").unwrap();
    let set = load_runs(r, &LoadOptions::default()).unwrap();
    assert!(set.left_out.is_empty());
    let cut = set
        .runs
        .iter()
        .find(|x| x.path.ends_with("aac/seed2"))
        .unwrap();
    assert_eq!(cut.status, RunStatus::Finished);
}

#[test]
fn drqv2_runs_get_their_own_columns_comparison_and_verdict() {
    let root = tempfile::tempdir().unwrap();
    let r = root.path();
    let task = "dmc/cartpole-swingup";
    for seed in 0..3 {
        for (kind, steps, value, teacher) in [
            ("sac", 10_000, 800.0, None),
            ("dagger", 2_000, 780.0, Some((10_000, 200.0))),
            ("aac", 10_000, 300.0, None),
            ("drqv2", 10_000, 500.0, None),
        ] {
            write_run(
                &r.join(format!("{kind}/seed{seed}")),
                kind,
                task,
                false,
                seed,
                steps,
                value,
                teacher,
            );
        }
    }
    let report = write_report(r, &r.join("report"), &ReportOptions::default()).unwrap();
    let t = &report.tasks[0];
    let visual: Vec<Method> = t.comparisons.iter().map(|c| c.visual).collect();
    assert_eq!(visual, [Method::Aac, Method::Drqv2]);
    let drq = t.comparison(Method::Drqv2).unwrap();
    assert_eq!(drq.equal_wall_clock.as_ref().unwrap().method, Method::Drqv2);
    assert!(drq.verdict.text.contains("DrQ-v2"), "{}", drq.verdict.text);
    assert!(!drq.verdict.text.contains("AAC"), "{}", drq.verdict.text);
    assert!(!t.verdict().text.contains("DrQ-v2"), "{}", t.verdict().text);
    let md = std::fs::read_to_string(r.join("report/report.md")).unwrap();
    assert!(
        md.contains("| Visual RL (AAC) | Visual RL (DrQ-v2) |"),
        "{md}"
    );
    assert!(
        md.contains("S2V vs DrQ-v2:") && md.contains("S2V vs AAC:"),
        "{md}"
    );
    let row = md
        .lines()
        .find(|l| l.starts_with(&format!("| {task} | DrQ-v2 |")))
        .expect("an equal-wall-clock row for DrQ-v2");
    assert!(row.contains(" s |"), "{row}");
}

#[test]
fn a_run_being_written_is_unfinished_even_at_its_budget() {
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("aac/seed0");
    write_run(
        &dir,
        "aac",
        "dmc/cartpole-swingup",
        false,
        0,
        10_000,
        300.0,
        None,
    );
    let lock = s2v_learn::run_dir::DirLock::acquire(&dir).unwrap();
    let set = load_runs(root.path(), &LoadOptions::default()).unwrap();
    assert!(set.runs.is_empty());
    match &set.left_out[0].status {
        RunStatus::Unfinished { why } => assert!(why.contains("still being written"), "{why}"),
        s => panic!("{s:?}"),
    }
    let err = write_report(
        root.path(),
        &root.path().join("r"),
        &ReportOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("no finished runs") && err.contains("--include-unfinished"),
        "{err}"
    );
    drop(lock);
    let set = load_runs(root.path(), &LoadOptions::default()).unwrap();
    assert_eq!(set.runs.len(), 1);
}

#[test]
fn duplicate_task_method_seed_is_an_error_naming_both_directories() {
    let root = tempfile::tempdir().unwrap();
    let r = root.path();
    for dir in ["a/aac/seed1", "b/aac/seed1"] {
        write_run(
            &r.join(dir),
            "aac",
            "dmc/cartpole-swingup",
            false,
            1,
            10_000,
            170.0,
            None,
        );
    }
    let err = write_report(r, &r.join("report"), &ReportOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("two runs of dmc/cartpole-swingup aac seed 1"),
        "{err}"
    );
    for dir in ["a/aac/seed1", "b/aac/seed1"] {
        assert!(err.contains(&r.join(dir).display().to_string()), "{err}");
    }
    // compare's moved-aside attempt of a run is no duplicate: it is listed, not read.
    let root = tempfile::tempdir().unwrap();
    let r = root.path();
    for dir in ["aac/seed1", "aac/seed1.interrupted-1"] {
        write_run(
            &r.join(dir),
            "aac",
            "dmc/cartpole-swingup",
            false,
            1,
            10_000,
            170.0,
            None,
        );
    }
    let set = load_runs(r, &LoadOptions::default()).unwrap();
    assert_eq!(set.runs.len(), 1);
    assert_eq!(set.set_aside, vec![r.join("aac/seed1.interrupted-1")]);
}

#[test]
fn success_rates_at_zero_get_their_wilson_upper_bound() {
    // AAC at 0% in all three seeds, 10 episodes per evaluation: its final value pools the last
    // 3 evaluations of 3 seeds, 0 of 90 episodes: Wilson's upper bound z²/(90 + z²) = 4.09%.
    // A Student-t interval said [0.00, 0.00].
    let root = tempfile::tempdir().unwrap();
    let r = root.path();
    let zero = Shape {
        value: &|_| 0.0,
        rows: 21,
        episodes: Some(10),
    };
    for seed in 0..3 {
        let dir = r.join(format!("aac/seed{seed}"));
        write_shaped(
            &dir,
            "aac",
            "adroit/hammer-v1",
            true,
            seed,
            5_000,
            None,
            &zero,
        );
    }
    let summary = write_report(r, &r.join("report"), &ReportOptions::default()).unwrap();
    let aac = summary.tasks[0].method(Method::Aac).unwrap();
    assert_eq!(aac.asymptotic.format(2), "0.00 [0.00, 4.09]");
    assert_eq!(aac.per_seed[0].episodes, Some(30));
    let md = std::fs::read_to_string(r.join("report/report.md")).unwrap();
    assert!(md.contains("0.00 [0.00, 4.09]"), "{md}");
    // 10 episodes per final evaluation: fewer than the 20 a success rate needs, named per seed.
    assert_eq!(aac.few_episodes_seeds, vec![(0, 10), (1, 10), (2, 10)]);
    assert!(
        md.contains("seed 0 (10), seed 1 (10), seed 2 (10) has fewer episodes than the protocol's 20 for success rates"),
        "{md}"
    );
}

#[test]
fn each_task_is_easy_or_hard_by_whether_its_teachers_converge() {
    let root = tempfile::tempdir().unwrap();
    let r = root.path();
    let rising = Shape {
        value: &|i| 40.0 * i as f64,
        rows: 21,
        episodes: None,
    };
    for seed in 0..2 {
        // cartpole: converged teachers. walker: teachers still climbing at their end.
        write_run(
            &r.join(format!("cartpole/sac/seed{seed}")),
            "sac",
            "dmc/cartpole-swingup",
            false,
            seed,
            10_000,
            800.0,
            None,
        );
        let dir = r.join(format!("walker/sac/seed{seed}"));
        write_shaped(
            &dir,
            "sac",
            "dmc/walker-run",
            false,
            seed,
            10_000,
            None,
            &rising,
        );
    }
    let summary = write_report(r, &r.join("report"), &ReportOptions::default()).unwrap();
    let task = |id: &str| summary.tasks.iter().find(|t| t.task == id).unwrap();
    use s2v_exp::metrics::Difficulty;
    assert_eq!(task("dmc/cartpole-swingup").difficulty, Difficulty::Easy);
    let walker = task("dmc/walker-run");
    assert_eq!(walker.difficulty, Difficulty::Hard);
    assert!(
        walker
            .difficulty_reason
            .contains("still rising at its budget's end in seed(s) 0, 1"),
        "{}",
        walker.difficulty_reason
    );
    let md = std::fs::read_to_string(r.join("report/report.md")).unwrap();
    assert!(md.contains("## Difficulty"), "{md}");
    assert!(
        md.contains("- **dmc/walker-run**: Hard: state RL is still rising"),
        "{md}"
    );
    assert!(
        md.contains("- **dmc/cartpole-swingup**: Easy: state RL converges within its budget in all 2 seed(s)"),
        "{md}"
    );
}

#[test]
fn a_seed_with_fewer_than_three_evaluations_is_named() {
    let root = tempfile::tempdir().unwrap();
    let r = root.path();
    // Two evaluations in all, at 5 000 and 10 000 (its budget) of 10 000 env steps.
    let dir = r.join("aac/seed0");
    write_run(
        &dir,
        "aac",
        "dmc/cartpole-swingup",
        false,
        0,
        10_000,
        300.0,
        None,
    );
    let m = dir.join("metrics.jsonl");
    let text = std::fs::read_to_string(&m).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    std::fs::write(&m, format!("{}\n{}\n", lines[10], lines[20])).unwrap();
    let summary = write_report(r, &r.join("report"), &ReportOptions::default()).unwrap();
    let aac = summary.tasks[0].method(Method::Aac).unwrap();
    assert_eq!(aac.few_points_seeds, vec![0]);
    assert_eq!(aac.per_seed[0].asymptote_points, 2);
    let md = std::fs::read_to_string(r.join("report/report.md")).unwrap();
    assert!(
        md.contains("seed(s) 0 have fewer than 3 evaluation points; their final value is the mean of 2 point(s) (seed 0)"),
        "{md}"
    );
}

#[test]
fn return_intervals_stay_inside_the_suites_return_range() {
    // Two DMC seeds far apart: the Student-t interval (t = 12.7 at 1 degree of freedom) of
    // 990 and 600 is about [-1632, 3222]; DMC returns lie in [0, 1000], so the report's
    // interval is cut to that range. An Adroit return (no fixed range) keeps its t interval.
    let root = tempfile::tempdir().unwrap();
    let r = root.path();
    for (task, dir) in [
        ("dmc/cartpole-balance", "dmc"),
        ("adroit/hammer-v1", "adroit"),
    ] {
        for (seed, last) in [(0u64, 990.0), (1, 600.0)] {
            let shape = Shape {
                value: &move |i| last * i.min(10) as f64 / 10.0,
                rows: 21,
                episodes: Some(10),
            };
            write_shaped(
                &r.join(format!("{dir}/dagger/seed{seed}")),
                "dagger",
                task,
                false,
                seed,
                5_000,
                Some((1_000, 10.0)),
                &shape,
            );
        }
    }
    let summary = write_report(r, &r.join("report"), &ReportOptions::default()).unwrap();
    let interval = |task: &str| {
        summary
            .tasks
            .iter()
            .find(|t| t.task == task)
            .unwrap()
            .method(Method::Dagger)
            .unwrap()
            .asymptotic
    };
    let dmc = interval("dmc/cartpole-balance");
    assert_eq!(dmc.format(1), "795.0 [0.0, 1000.0]");
    let adroit = interval("adroit/hammer-v1");
    assert!(
        adroit.lo.unwrap() < -1000.0 && adroit.hi.unwrap() > 3000.0,
        "{}",
        adroit.format(1)
    );
    let md = std::fs::read_to_string(r.join("report/report.md")).unwrap();
    assert!(md.contains("795.00 [0.00, 1000.00]"), "{md}");
}
