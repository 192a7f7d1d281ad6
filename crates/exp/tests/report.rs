//! The report from a small synthetic set of run directories.

use std::path::Path;

use s2v_exp::report::{write_csv, write_report, ReportOptions};
use s2v_learn::record::{Method, MetricsRow, RunMeta, TeacherInfo};
use serde_json::json;

/// Writes a run whose evaluation value rises linearly to `final_value` over `steps`, through
/// the typed records the trainers write.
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
    for i in 0..=20u64 {
        let env_steps = steps * i / 20;
        let frac = i as f64 / 20.0;
        let value = final_value * frac + seed as f64;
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
        "performance_profile",
        "aggregates",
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

    // Asymptotic: only the last point (step 10000 of 10000) lies in the last 3%: final + seed.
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
    assert_eq!(cart.verdict.final_winner, Some(Method::Dagger));
    assert_eq!(cart.difficulty, s2v_exp::metrics::Difficulty::Easy);
    // Aggregates over both tasks. Hammer: S2V {90, 91, 92} vs AAC {85, 86, 87}, cartpole:
    // {780, 781, 782} vs {301, 302, 303}: S2V wins all 9 pairs of each task, P = 1.
    let p = summary.aggregates.p_s2v_over_aac.unwrap();
    assert_eq!(p.estimate, 1.0);
    assert_eq!(summary.aggregates.tasks.len(), 2);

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
    // Seed 1's last line is cut mid-write: its earlier rows still count.
    let m = r.join("sac/seed1/metrics.jsonl");
    let text = std::fs::read_to_string(&m).unwrap();
    let keep = text.trim_end().len() - 20;
    std::fs::write(&m, &text[..keep]).unwrap();
    // Seed 2 has only a cut line: no row to place, so it is incomplete.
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
    let (complete, incomplete) = s2v_exp::runs::scan_runs(r).unwrap();
    assert_eq!(
        complete.iter().map(|r| r.seed).collect::<Vec<_>>(),
        vec![0, 1]
    );
    assert_eq!(
        complete[1].curve.len(),
        20,
        "the cut line is the only one left out"
    );
    assert_eq!(incomplete.len(), 1);
    assert_eq!(incomplete[0].seed, 2);
    let summary = write_report(r, &r.join("report"), &ReportOptions::default()).unwrap();
    assert_eq!(summary.runs, 2);
}
