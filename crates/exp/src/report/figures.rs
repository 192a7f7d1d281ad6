//! The report's figures (learning curves, overview, wall-clock breakdown, rliable).

use super::*;

pub(super) type Line = Vec<(f64, f64)>;
pub(super) type Band = Vec<(f64, f64, f64)>;
/// An x axis of the learning-curve figures, read by the figure code and by its caption.
pub(super) struct CurveAxis {
    /// File-name part: `curves_{suffix}_{task}`.
    pub(super) suffix: &'static str,
    /// The chart's axis label.
    pub(super) label: &'static str,
    /// What the caption says the evaluation is plotted against.
    pub(super) noun: &'static str,
    pub(super) key: fn(&EvalPoint) -> f64,
    /// Whether a seed that ended earlier holds its final value to the slowest seed's end.
    pub(super) hold_final: bool,
}

/// Equal env-step budgets end together; on the wall-clock axis they end at different times,
/// and a finished seed keeps its final policy.
pub(super) const CURVE_AXES: [CurveAxis; 2] = [
    CurveAxis {
        suffix: "steps",
        label: "environment steps",
        noun: "environment steps",
        key: |p| p.env_steps as f64,
        hold_final: false,
    },
    CurveAxis {
        suffix: "wall",
        label: "wall-clock (s)",
        noun: "wall-clock",
        key: |p| p.wall_s,
        hold_final: true,
    },
];

/// Mean and 95% CI per grid point over seeds. Every curve counts at every point: the caller's
/// grid starts where all seeds have data, and past a curve's last point [`interpolate`] holds
/// its final value.
pub(super) fn banded(
    curves: &[Vec<EvalPoint>],
    grid: &[f64],
    key: fn(&EvalPoint) -> f64,
) -> (Line, Band) {
    let mut line = Vec::new();
    let mut band = Vec::new();
    for &x in grid {
        let values: Vec<f64> = curves
            .iter()
            .filter_map(|c| interpolate(c, x, key))
            .collect();
        if values.is_empty() {
            continue;
        }
        let ci = mean_ci95(&values);
        line.push((x, ci.mean));
        if let (Some(lo), Some(hi)) = (ci.lo, ci.hi) {
            band.push((x, lo, hi));
        }
    }
    (line, band)
}

/// The mean curve of one method's seeds, from where every seed has data. It ends where the
/// shortest seed ends (seeds of different lengths would otherwise make the mean jump where one
/// ends), or, with `hold_final` (the wall-clock axis: equal budgets in env steps finish at
/// different times), where the longest ends, a finished seed counting with its final value.
/// Returns the curve's end, the mean line and its 95% band; `None` without data.
pub(super) fn seed_mean_curve(
    curves: &[Vec<EvalPoint>],
    key: fn(&EvalPoint) -> f64,
    hold_final: bool,
) -> Option<(f64, Line, Band)> {
    let ends = curves
        .iter()
        .map(|c| c.iter().map(key).fold(f64::NEG_INFINITY, f64::max));
    let lo = curves
        .iter()
        .map(|c| c.iter().map(key).fold(f64::INFINITY, f64::min))
        .fold(f64::NEG_INFINITY, f64::max);
    let hi = if hold_final {
        ends.fold(f64::NEG_INFINITY, f64::max)
    } else {
        ends.fold(f64::INFINITY, f64::min)
    };
    if !(lo.is_finite() && hi.is_finite() && hi >= lo) {
        return None;
    }
    let (line, band) = banded(curves, &grid(lo, hi), key);
    Some((hi, line, band))
}

pub(super) fn grid(lo: f64, hi: f64) -> Vec<f64> {
    (0..=200)
        .map(|i| lo + (hi - lo) * i as f64 / 200.0)
        .collect()
}

pub(super) fn method_color(m: Method) -> plotters::style::RGBColor {
    PALETTE[m.info().palette % PALETTE.len()]
}

pub(super) fn curve_figures(
    dir: &Path,
    t: &TaskResult,
    by_method: &BTreeMap<Method, Vec<&RunRecord>>,
) -> Result<()> {
    for axis in &CURVE_AXES {
        let mut series = Vec::new();
        let mut x_max: f64 = 0.0;
        for (method, runs) in by_method {
            let curves: Vec<Vec<EvalPoint>> = runs.iter().map(|r| counted_curve(r)).collect();
            let (points, band) = match seed_mean_curve(&curves, axis.key, axis.hold_final) {
                Some((hi, points, band)) => {
                    x_max = x_max.max(hi);
                    (points, band)
                }
                None => continue,
            };
            // The score cannot leave [0, maximum]; neither should its drawn interval.
            let band = band
                .into_iter()
                .map(|(x, a, b)| (x, a.max(0.0), b.min(t.maximum)))
                .collect();
            series.push(Series {
                name: format!("{} (n={})", method.label(), runs.len()),
                color: method_color(*method),
                dashed: method.is_teacher(),
                points,
                band,
            });
        }
        series.push(Series {
            name: format!("90% of {}", short_baseline(&t.baseline)),
            color: plotters::style::RGBColor(150, 150, 150),
            dashed: true,
            points: vec![(0.0, t.threshold), (x_max, t.threshold)],
            band: vec![],
        });
        let title = format!("{}: evaluation {}", t.task, t.unit);
        let chart = LineChart {
            title: &title,
            x_label: axis.label,
            y_label: &t.unit,
            series: &series,
            y_range: None,
        };
        plots::save(
            dir,
            &format!("curves_{}_{}", axis.suffix, slug(&t.task)),
            &Figure::Lines(chart),
        )?;
    }
    Ok(())
}

pub(super) fn short_baseline(b: &Baseline) -> &'static str {
    match b.source {
        BaselineSource::Teacher => "teacher",
        BaselineSource::TaskMaximum => "task max",
    }
}

/// The overview's methods in drawing order, from the method table: the student, the visual-RL
/// methods, then the teachers.
pub(super) fn overview_methods() -> Vec<Method> {
    [Role::Student, Role::VisualRl, Role::Teacher]
        .into_iter()
        .flat_map(Method::with_role)
        .collect()
}

/// Groups of the overview: each benchmark, each difficulty; a group whose tasks are exactly
/// those of an earlier group is merged into it (one label, drawn once).
pub(super) fn overview_groups(tasks: &[TaskResult]) -> Vec<(String, Vec<&TaskResult>)> {
    type Groups<'a> = Vec<(String, Vec<&'a TaskResult>)>;
    fn add<'a>(groups: &mut Groups<'a>, label: String, ts: Vec<&'a TaskResult>) {
        let names = |v: &[&TaskResult]| v.iter().map(|t| t.task.clone()).collect::<Vec<_>>();
        if let Some(g) = groups.iter_mut().find(|g| names(&g.1) == names(&ts)) {
            g.0 = format!("{} · {label}", g.0);
        } else {
            groups.push((label, ts));
        }
    }
    let mut groups: Groups = Vec::new();
    let mut benchmarks: Vec<String> = tasks.iter().map(|t| t.benchmark.clone()).collect();
    benchmarks.dedup();
    for b in benchmarks {
        let ts = tasks.iter().filter(|t| t.benchmark == b).collect();
        add(&mut groups, b, ts);
    }
    for (d, label) in [
        (Difficulty::Easy, "easy"),
        (Difficulty::Hard, "hard"),
        (Difficulty::Undetermined, "undetermined"),
    ] {
        let ts: Vec<&TaskResult> = tasks.iter().filter(|t| t.difficulty == d).collect();
        if !ts.is_empty() {
            add(&mut groups, label.into(), ts);
        }
    }
    if tasks.len() > 1 {
        add(&mut groups, "all tasks".into(), tasks.iter().collect());
    }
    groups
}

/// A bar of the overview: one task → mean over seeds with the CI of the tables (Student t for
/// returns, Wilson + bootstrap for success rates); several tasks → pooled mean with the
/// stratified-bootstrap CI.
/// A method gets a bar only where it has results on every task of the group (a mean over a
/// different set of tasks would not compare).
pub(super) fn overview_bar(ts: &[&TaskResult], m: Method) -> Option<plots::Bar> {
    if !ts
        .iter()
        .all(|t| t.method(m).is_some_and(|r| !r.per_seed.is_empty()))
    {
        return None;
    }
    let scores: Vec<Vec<f64>> = ts
        .iter()
        .filter_map(|t| t.method(m))
        .map(|r| {
            r.per_seed
                .iter()
                .map(|s| s.normalised)
                .collect::<Vec<f64>>()
        })
        .filter(|s| !s.is_empty())
        .collect();
    match scores.len() {
        0 => None,
        1 => {
            let ci = ts[0].method(m)?.normalised;
            Some((ci.mean, ci.lo.zip(ci.hi)))
        }
        _ => {
            let ci = stats::mean_ci(&scores, BOOTSTRAP_REPS, BOOTSTRAP_SEED)?;
            // With one seed per task the bootstrap interval says nothing.
            let ok = scores.iter().all(|s| s.len() > 1);
            Some((ci.estimate, ok.then_some((ci.lo, ci.hi))))
        }
    }
}

pub(super) fn overview_figure(out: &Path, tasks: &[TaskResult]) -> Result<()> {
    let present: Vec<Method> = overview_methods()
        .iter()
        .copied()
        .filter(|m| tasks.iter().any(|t| t.method(*m).is_some()))
        .collect();
    let names: Vec<String> = present.iter().map(|m| m.label().to_string()).collect();
    let colors: Vec<_> = present.iter().map(|m| method_color(*m)).collect();
    let bar_groups: Vec<BarGroup> = overview_groups(tasks)
        .into_iter()
        .map(|(label, ts)| BarGroup {
            label,
            bars: present.iter().map(|m| overview_bar(&ts, *m)).collect(),
        })
        .collect();
    let chart = BarChart {
        title: "Normalised final performance (95% CI)",
        y_label: "success rate or return / 1000",
        methods: &names,
        colors: &colors,
        groups: &bar_groups,
    };
    plots::save(out, "overview", &Figure::Bars(chart))
}

pub(super) const PHASE_ORDER: [&str; 6] =
    [STAGE1, "collect", "render", "update", "eval", "checkpoint"];

pub(super) fn breakdown_figure(out: &Path, tasks: &[TaskResult]) -> Result<()> {
    let mut phases: Vec<String> = PHASE_ORDER.iter().map(|s| s.to_string()).collect();
    for t in tasks {
        for m in &t.methods {
            for k in m.phases.keys() {
                if !phases.contains(k) && k != OTHER {
                    phases.push(k.clone());
                }
            }
        }
    }
    phases.push(OTHER.into());
    let mut rows = Vec::new();
    for t in tasks {
        for m in &t.methods {
            if m.method.is_teacher() {
                continue;
            }
            rows.push(StackRow {
                label: format!(
                    "{} {} (n={})",
                    t.task.split('/').nth(1).unwrap_or(&t.task),
                    Method::short(m.method),
                    m.seeds
                ),
                segments: phases
                    .iter()
                    .map(|p| m.phases.get(p).copied().unwrap_or(0.0))
                    .collect(),
                seeds: m.per_seed.iter().map(|s| s.wall_s).collect(),
            });
        }
    }
    plots::save(
        out,
        "wallclock_breakdown",
        &Figure::Stacked {
            title: "Wall-clock by phase, mean over seeds (S2V counts stage 1 + 2)",
            phases: &phases,
            rows: &rows,
        },
    )
}

/// The file name (no extension) of the performance profile of S2V against `visual`.
pub(super) fn profile_figure_name(visual: Method) -> String {
    format!("performance_profile_{}", visual.as_str())
}

/// The file name (no extension) of the mean / IQM bars of S2V against `visual`.
pub(super) fn aggregates_figure_name(visual: Method) -> String {
    format!("aggregates_{}", visual.as_str())
}

pub(super) fn profile_figure(out: &Path, agg: &Aggregates) -> Result<()> {
    let series: Vec<Series> = agg
        .methods
        .iter()
        .filter_map(|m| {
            let p = m.profile.as_ref()?;
            Some(Series {
                name: format!("{} ({} runs)", m.method.label(), m.runs),
                color: method_color(m.method),
                dashed: false,
                points: agg
                    .taus
                    .iter()
                    .zip(p)
                    .map(|(t, c)| (*t, c.estimate))
                    .collect(),
                band: agg
                    .taus
                    .iter()
                    .zip(p)
                    .map(|(t, c)| (*t, c.lo, c.hi))
                    .collect(),
            })
        })
        .collect();
    let title = format!(
        "Performance profile, S2V and {}, over {} task(s) (95% stratified-bootstrap band)",
        Method::short(agg.visual),
        agg.tasks.len()
    );
    plots::save(
        out,
        &profile_figure_name(agg.visual),
        &Figure::Lines(LineChart {
            title: &title,
            x_label: "normalised score τ",
            y_label: "fraction of runs with score > τ",
            series: &series,
            y_range: Some((0.0, 1.02)),
        }),
    )
}

/// rliable's interval estimates: the mean and the IQM of each method with bootstrap CIs.
pub(super) fn aggregates_figure(out: &Path, agg: &Aggregates) -> Result<()> {
    let names: Vec<String> = agg
        .methods
        .iter()
        .map(|m| m.method.label().to_string())
        .collect();
    let colors: Vec<_> = agg.methods.iter().map(|m| method_color(m.method)).collect();
    let bar = |c: &Option<BootstrapCi>| c.map(|c| (c.estimate, Some((c.lo, c.hi))));
    let groups = [
        BarGroup {
            label: "mean".into(),
            bars: agg.methods.iter().map(|m| bar(&m.mean)).collect(),
        },
        BarGroup {
            label: "IQM".into(),
            bars: agg.methods.iter().map(|m| bar(&m.iqm)).collect(),
        },
    ];
    let title = format!(
        "Aggregate normalised score, S2V and {}, over {} task(s) (95% stratified-bootstrap CI)",
        Method::short(agg.visual),
        agg.tasks.len()
    );
    plots::save(
        out,
        &aggregates_figure_name(agg.visual),
        &Figure::Bars(BarChart {
            title: &title,
            y_label: "success rate or return / 1000",
            methods: &names,
            colors: &colors,
            groups: &groups,
        }),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(wall_s: f64, value: f64) -> EvalPoint {
        EvalPoint {
            env_steps: (wall_s * 10.0) as u64,
            wall_s,
            value,
            episodes: None,
        }
    }

    fn value_at(line: &Line, x: f64) -> f64 {
        line.iter()
            .find(|(px, _)| (px - x).abs() < 1e-9)
            .unwrap_or_else(|| panic!("no grid point at {x}: {line:?}"))
            .1
    }

    #[test]
    fn the_wall_clock_mean_holds_a_finished_seeds_final_value() {
        // Seed a ends at 100 s with 40; seed b runs to 200 s, at 60 from 100 s on.
        let curves = vec![
            vec![at(0.0, 0.0), at(100.0, 40.0)],
            vec![at(0.0, 0.0), at(100.0, 60.0), at(200.0, 60.0)],
        ];
        let wall = |p: &EvalPoint| p.wall_s;
        let (end, line, band) = seed_mean_curve(&curves, wall, true).unwrap();
        assert_eq!(end, 200.0);
        assert_eq!(line.len(), band.len());
        assert!((value_at(&line, 50.0) - 25.0).abs() < 1e-9);
        // Past seed a's end both seeds still count: (40 + 60) / 2, not seed b's 60 alone.
        assert!((value_at(&line, 200.0) - 50.0).abs() < 1e-9);
        assert!((value_at(&line, 150.0) - 50.0).abs() < 1e-9);

        // Without holding, the curve stops where the shorter seed stops.
        let (end, line, _) = seed_mean_curve(&curves, wall, false).unwrap();
        assert_eq!(end, 100.0);
        assert!((line.last().unwrap().1 - 50.0).abs() < 1e-9);
        assert!(seed_mean_curve(&[vec![]], wall, true).is_none());
    }
}
