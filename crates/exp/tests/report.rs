//! The report from a small synthetic set of run directories.

use std::path::Path;

use s2v_exp::report::{write_report, ReportOptions};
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
        "curves_steps_dmc_cartpole-swingup",
        "curves_wall_adroit_hammer-v1",
    ] {
        let png = std::fs::read(out.join(format!("{name}.png"))).unwrap();
        assert!(
            png.len() > 2000 && png.starts_with(b"\x89PNG"),
            "{name}.png"
        );
        let svg = std::fs::read_to_string(out.join(format!("{name}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.len() > 2000, "{name}.svg");
    }
    let curves =
        std::fs::read_to_string(out.join("curves_steps_dmc_cartpole-swingup.svg")).unwrap();
    assert!(
        curves.contains("environment steps") && curves.contains("S2V DAgger"),
        "axis label and legend"
    );

    // Asymptotic: only the last point (step 10000 of 10000) lies in the last 3%: final + seed.
    let cart = &summary
        .tasks
        .iter()
        .find(|t| t.task == "dmc/cartpole-swingup")
        .unwrap();
    let aac = cart
        .methods
        .iter()
        .find(|m| m.method == s2v_exp::runs::Method::Aac)
        .unwrap();
    assert!(
        (aac.asymptotic.mean - 301.0).abs() < 1e-9,
        "{}",
        aac.asymptotic.mean
    );
    let dagger = cart
        .methods
        .iter()
        .find(|m| m.method == s2v_exp::runs::Method::Dagger)
        .unwrap();
    assert!(
        (dagger.env_steps - 12_000.0).abs() < 1e-9,
        "S2V counts stage 1 + 2"
    );
    assert!(
        cart.recommendation.contains("S2V DAgger"),
        "{}",
        cart.recommendation
    );
    assert_eq!(cart.difficulty, s2v_exp::metrics::Difficulty::Easy);

    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let rows: Vec<&str> = md
        .lines()
        .filter(|l| l.starts_with("| dmc/") || l.starts_with("| adroit/"))
        .collect();
    assert_eq!(
        rows.len(),
        2 + 5,
        "one table row per task, one cost row per method"
    );
    let hammer = rows
        .iter()
        .find(|l| l.starts_with("| adroit/hammer-v1 | "))
        .unwrap();
    assert!(
        hammer.contains("99.03 [98.38, 99.68]"),
        "paper's numbers beside measured: {hammer}"
    );
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.matches("<svg").count() >= 6, "HTML embeds the figures");
    // To look at the figures: S2V_KEEP_TEST_REPORT=1 keeps the folder and prints it.
    if std::env::var_os("S2V_KEEP_TEST_REPORT").is_some() {
        eprintln!("report kept in {}", root.keep().join("report").display());
    }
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
