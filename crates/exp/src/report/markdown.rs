//! `report.md` and the per-seed table `s2v demo` prints.

use super::*;

/// One task seed by seed, in Markdown: each student against its own teacher (the compare
/// pairs them by seed) and each AAC seed at the wall-clock its S2V seed took, then the mean
/// [95% CI] over seeds. This is the table `s2v demo` prints. Marks: ↑ still rising at its
/// budget's end, † fewer than 3 evaluation points, ‡ the AAC seed ran shorter than its S2V
/// seed (the value is its final one), * unfinished.
pub fn seed_table(t: &TaskResult) -> String {
    let teacher = t.teacher();
    let student = t.student();
    let aac = t.method(Method::Aac);
    let mut seeds: Vec<u64> = t
        .methods
        .iter()
        .flat_map(|m| m.per_seed.iter().map(|s| s.seed))
        .collect();
    seeds.sort_unstable();
    seeds.dedup();
    fn of(m: Option<&MethodResult>, seed: u64) -> Option<&SeedResult> {
        m.and_then(|m| m.per_seed.iter().find(|s| s.seed == seed))
    }
    let num = |x: Option<&SeedResult>| {
        x.map_or("—".into(), |s| format!("{:.1}{}", s.asymptotic, marks(s)))
    };
    let share = |x: Option<f64>| x.map_or("—".into(), |x| format!("{:.0}%", 100.0 * x));
    let mut md = String::new();
    let _ = writeln!(md, "| Seed | Teacher | S2V student | Student of its teacher | S2V wall-clock (stage 1 + 2) | AAC at that wall-clock (of the teachers' mean) | AAC final | AAC wall-clock |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
    let mut ratios = Vec::new();
    for &seed in &seeds {
        let (te, st, ac) = (of(teacher, seed), of(student, seed), of(aac, seed));
        let ratio = match (te, st) {
            (Some(te), Some(st)) if te.asymptotic > 0.0 => Some(st.asymptotic / te.asymptotic),
            _ => None,
        };
        ratios.extend(ratio);
        let at_wall = t
            .aac()
            .equal_wall_clock
            .as_ref()
            .and_then(|e| e.per_seed.iter().find(|s| s.seed == seed));
        let _ = writeln!(
            md,
            "| {seed} | {} | {} | {} | {} | {} | {} | {} |",
            num(te),
            num(st),
            share(ratio),
            st.map_or("—".into(), |s| format!("{:.0} s", s.wall_s)),
            at_wall.map_or("—".into(), |a| format!(
                "{:.1} ({:.0}%){}",
                a.visual * t.baseline.value,
                100.0 * a.visual,
                if a.visual_shorter { " ‡" } else { "" }
            )),
            num(ac),
            ac.map_or("—".into(), |s| format!("{:.0} s", s.wall_s)),
        );
    }
    let interval = |m: Option<&MethodResult>| m.map_or("—".into(), |m| m.asymptotic.format(1));
    let _ = writeln!(
        md,
        "| mean [95% CI] | {} | {} | {} | {} | {} | {} | {} |",
        interval(teacher),
        interval(student),
        if ratios.is_empty() {
            "—".into()
        } else {
            // A ratio of non-negative scores: the bootstrap keeps its interval ≥ 0.
            pct(&stats::bootstrap_mean_ci(&ratios))
        },
        student.map_or("—".into(), |s| format!("{:.0} s", s.wall_s)),
        t.aac()
            .equal_wall_clock
            .as_ref()
            .map_or("—".into(), |e| pct(&e.visual)),
        interval(aac),
        aac.map_or("—".into(), |s| format!("{:.0} s", s.wall_s)),
    );
    md
}

/// The marks of one seed's final value (see [`seed_table`]).
fn marks(s: &SeedResult) -> String {
    let mut m = String::new();
    if s.still_rising {
        m.push('↑');
    }
    if s.asymptote_points < MIN_ASYMPTOTIC_POINTS {
        m.push('†');
    }
    if s.unfinished {
        m.push('*');
    }
    m
}

/// A method's final value [95% CI] with its marks: ↑ still rising (the seeds' mean), † some
/// seed has fewer than 3 evaluation points, * some seed is unfinished.
pub(super) fn cell(r: Option<&MethodResult>) -> String {
    r.map(|r| {
        let mut m = r.asymptotic.format(2);
        if r.still_rising {
            m.push('↑');
        }
        if !r.few_points_seeds.is_empty() {
            m.push('†');
        }
        if !r.unfinished_seeds.is_empty() {
            m.push('*');
        }
        m
    })
    .unwrap_or_else(|| "—".into())
}

fn seed_list(seeds: &[u64]) -> String {
    seeds
        .iter()
        .map(u64::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

pub(super) fn of_cell(r: Option<&MethodResult>) -> String {
    r.map(|r| pct(&r.of_baseline)).unwrap_or_else(|| "—".into())
}

pub(super) fn reach_cell(r: Option<&MethodResult>) -> String {
    let Some(r) = r else { return "—".into() };
    match &r.reach_wall_s {
        Some(w) if r.reached == r.seeds => format!("{}/{}: {}", r.reached, r.seeds, secs(w)),
        Some(w) => format!("{}/{} (those: {})", r.reached, r.seeds, secs(w)),
        None => format!("0/{}: never", r.seeds),
    }
}

/// Figures with their captions, in the order the report shows them.
pub(super) fn figures(s: &ReportSummary) -> Vec<(String, String)> {
    let mut out = vec![
        (
            "overview.svg".to_string(),
            "Normalised final performance (success rate or DMC return / 1000) per benchmark and difficulty; \
             one-task groups show the Student-t 95% CI over seeds, larger groups the stratified-bootstrap CI."
                .to_string(),
        ),
        (
            "wallclock_breakdown.svg".to_string(),
            "Wall-clock by phase, mean over seeds; S2V's bar starts with its teacher's whole run (stage 1); \
             dots: each seed's total, joined by its min–max range; phases that are zero everywhere are left out."
                .to_string(),
        ),
    ];
    for a in &s.aggregates {
        let v = Method::short(a.visual);
        out.push((
            format!("{}.svg", profile_figure_name(a.visual)),
            format!(
                "Performance profile (rliable) of S2V and {v}: fraction of runs whose normalised score exceeds τ, \
                 over the {} task(s) run with both methods; shaded: 95% stratified-bootstrap band.",
                a.tasks.len()
            ),
        ));
        out.push((
            format!("{}.svg", aggregates_figure_name(a.visual)),
            format!(
                "Mean and interquartile mean (IQM, rliable) of the normalised scores of S2V and {v}, all runs of the \
                 {} task(s) run with both methods; whiskers: 95% stratified-bootstrap CI.",
                a.tasks.len()
            ),
        ));
    }
    for t in &s.tasks {
        for axis in &CURVE_AXES {
            out.push((
                format!("curves_{}_{}.svg", axis.suffix, slug(&t.task)),
                format!(
                    "{}: evaluation {} against {} (mean over seeds, shaded 95% CI; S2V counts stage 1 + 2; \
                     dashed grey: 90% of {}){}.",
                    t.task,
                    t.unit,
                    axis.noun,
                    t.baseline.phrase(),
                    if axis.hold_final {
                        "; a seed that finished earlier counts with its final value until the slowest ends"
                    } else {
                        ""
                    }
                ),
            ));
        }
    }
    out
}

/// The runs outside the tables, and the unfinished ones inside them.
fn runs_notes(md: &mut String, s: &ReportSummary) {
    let note = |r: &RunNote| {
        format!(
            "- {} {} seed {} ({}): {}",
            r.task,
            r.method.label(),
            r.seed,
            r.path.display(),
            r.why
        )
    };
    if !s.included_unfinished.is_empty() {
        let _ = writeln!(md, "**Included although unfinished** (asked for; marked * in the tables): their final values are where they stopped, not where their budget ends.\n");
        for r in &s.included_unfinished {
            let _ = writeln!(md, "{}", note(r));
        }
        let _ = writeln!(md);
    }
    if !s.left_out.is_empty() {
        let _ = writeln!(md, "**Left out** of every table and figure (unfinished runs are reported only when asked for):\n");
        for r in &s.left_out {
            let _ = writeln!(md, "{}", note(r));
        }
        let _ = writeln!(md);
    }
    if !s.set_aside.is_empty() {
        let _ = writeln!(
            md,
            "Set aside by `compare` (earlier attempts, not read): {}.\n",
            s.set_aside
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
}

pub(super) fn markdown(s: &ReportSummary, opts: &ReportOptions) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# {}\n", opts.title);
    if !opts.scale_note.is_empty() {
        let _ = writeln!(md, "{}\n", opts.scale_note);
    }
    let _ = writeln!(md, "{} runs, {} tasks. Final (asymptotic) performance of a run = mean of its evaluation points in the last 3% of env steps, and at least of its last {MIN_ASYMPTOTIC_POINTS}; mean over seeds [95% CI: Student t for returns, cut to the range a return can take where the suite fixes one ([0, 1000] on DMC); for success rates the hull of the Wilson score interval of the pooled evaluation episodes and the seeds' percentile bootstrap, inside [0, 100]; for times the percentile bootstrap, never below 0]. \"of teacher\" divides by the state teacher's (SAC or PPO run) mean final performance on the task (by the task's maximum where no teacher ran). A method is *still rising* (↑) where its seeds' final window averages more than {:.0}% of their curves' range (and {:.0}% of the task's maximum) above the stretch of env steps of the same length before it; no final-performance ranking is made for it.\n", s.runs, s.tasks.len(), 100.0 * crate::metrics::RISING_TOLERANCE, 100.0 * crate::metrics::RISING_FLOOR);
    runs_notes(&mut md, s);
    // AAC's columns always; DrQ-v2's where some task has DrQ-v2 runs.
    let visual = reported_visual_methods(&s.tasks);
    let names = |f: &dyn Fn(Method) -> String| -> String {
        visual.iter().map(|&m| f(m)).collect::<Vec<_>>().join(" | ")
    };
    let dashes = |n: usize| "|---".repeat(n) + "|";
    let _ = writeln!(md, "## Final performance\n");
    let _ = writeln!(
        md,
        "| Task | Difficulty | S2V DAgger | {} | State teacher (SAC or PPO) | S2V of teacher | {} | Paper S2V | Paper AAC |",
        names(&|m| m.label().to_string()),
        names(&|m| format!("{} of teacher", Method::short(m)))
    );
    let _ = writeln!(md, "{}", dashes(7 + 2 * visual.len()));
    for t in &s.tasks {
        let paper = paper_result(&t.task);
        let fmt = |x: (f64, f64, f64)| format!("{:.2} [{:.2}, {:.2}]", x.0, x.1, x.2);
        let _ = writeln!(
            md,
            "| {} | {:?} | {} | {} | {} | {} | {} | {} | {} |",
            t.task,
            t.difficulty,
            cell(t.student()),
            names(&|m| cell(t.method(m))),
            cell(t.teacher()),
            of_cell(t.student()),
            names(&|m| of_cell(t.method(m))),
            paper.map(|p| fmt(p.s2v)).unwrap_or_else(|| "—".into()),
            paper.map(|p| fmt(p.aac)).unwrap_or_else(|| "—".into()),
        );
    }
    let _ = writeln!(md, "\nUnits: return for DMControl, success rate (%) for Adroit and ManiSkill. ↑ = still rising at its budget's end; † = some seed has fewer than {MIN_ASYMPTOTIC_POINTS} evaluation points in all, and its final value averages only those; * = includes unfinished runs. Tasks without teacher runs are normalised by the task's maximum (100% or return 1000).\n");
    for t in &s.tasks {
        for m in &t.methods {
            if !m.few_episodes_seeds.is_empty() {
                let _ = writeln!(
                    md,
                    "- {} {}: the final evaluation of {} has fewer episodes than the protocol's {} for {}: its final value rests on less.",
                    t.task,
                    m.method.label(),
                    m.few_episodes_seeds
                        .iter()
                        .map(|(seed, n)| format!("seed {seed} ({n})"))
                        .collect::<Vec<_>>()
                        .join(", "),
                    min_final_episodes(t.maximum == 100.0),
                    if t.maximum == 100.0 { "success rates" } else { "returns" }
                );
            }
            if !m.few_points_seeds.is_empty() {
                let _ = writeln!(
                    md,
                    "- {} {}: seed(s) {} have fewer than {MIN_ASYMPTOTIC_POINTS} evaluation points; their final value is the mean of {}.",
                    t.task,
                    m.method.label(),
                    seed_list(&m.few_points_seeds),
                    m.per_seed
                        .iter()
                        .filter(|x| m.few_points_seeds.contains(&x.seed))
                        .map(|x| format!("{} point(s) (seed {})", x.asymptote_points, x.seed))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
        }
    }

    let _ = writeln!(
        md,
        "## Difficulty
"
    );
    let _ = writeln!(md, "The paper's rule: a task is easy where state RL (the teacher runs) converges within the budget, i.e. learns (final normalised score ≥ {}) and is not still rising at its budget's end, by {} env steps at the latest; hard where some teacher run is still rising, never learns, or converges later; undetermined without teacher runs.\n", crate::metrics::LEARNED_SCORE, EASY_THRESHOLD_STEPS);
    for t in &s.tasks {
        let _ = writeln!(
            md,
            "- **{}**: {:?}: {}.",
            t.task, t.difficulty, t.difficulty_reason
        );
    }
    let _ = writeln!(md);

    let _ = writeln!(md, "## Wall-clock to a common threshold\n");
    let _ = writeln!(md, "The threshold is 90% of the teacher's final performance (of the task's maximum where no teacher ran), the same for both methods; S2V counts stage 1 + 2. Cells: seeds that reached it / seeds, then the mean time [95% CI] of those.\n");
    let _ = writeln!(
        md,
        "| Task | Threshold | S2V DAgger | {} |",
        names(&|m| m.label().to_string())
    );
    let _ = writeln!(md, "{}", dashes(3 + visual.len()));
    for t in &s.tasks {
        let _ = writeln!(
            md,
            "| {} | {:.2} ({}) | {} | {} |",
            t.task,
            t.threshold,
            short_baseline(&t.baseline),
            reach_cell(t.student()),
            names(&|m| reach_cell(t.method(m))),
        );
    }

    let readings = || {
        s.tasks.iter().flat_map(|t| {
            t.comparisons
                .iter()
                .filter_map(move |c| c.equal_wall_clock.as_ref().map(|e| (t, e)))
        })
    };
    if readings().next().is_some() {
        let _ = writeln!(md, "\n## At equal wall-clock\n");
        let _ = writeln!(md, "S2V's final performance when it finished (stage 1 + 2, mean over seeds) against each visual-RL method's at the same wall-clock of its own run (its evaluation curve interpolated). Where a visual-RL seed ran for less wall-clock than its S2V seed, its value is its final one (marked ‡) and no verdict at equal wall-clock is given. Fractions of the teacher's final performance [95% CI].\n");
        let _ = writeln!(
            md,
            "| Task | Visual RL | Wall-clock | S2V | Visual RL at that wall-clock |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|");
        for (t, e) in readings() {
            {
                let mark = if e.visual_shorter > 0 {
                    format!(
                        " ‡ ({} seed(s) shorter: no verdict at equal wall-clock)",
                        e.visual_shorter
                    )
                } else {
                    String::new()
                };
                let _ = writeln!(
                    md,
                    "| {} | {} | {:.0} s | {} | {}{mark} |",
                    t.task,
                    Method::short(e.method),
                    e.wall_s,
                    pct(&e.s2v),
                    pct(&e.visual)
                );
            }
        }
    }
    let _ = writeln!(md, "\n## Recommendation per task\n");
    let _ = writeln!(md, "S2V against each visual-RL method. A method is named only where the 95% CIs separate, at two seeds or more; a final-performance ranking only where neither method is still rising and each seed has at least 3 evaluations; a verdict at equal wall-clock only where every visual-RL seed ran at least as long as its S2V seed.\n");
    for t in &s.tasks {
        for c in &t.comparisons {
            let _ = writeln!(
                md,
                "- **{}** ({:?}), S2V vs {}: {}",
                t.task,
                t.difficulty,
                Method::short(c.visual),
                c.verdict.text
            );
        }
    }

    for a in &s.aggregates {
        aggregates_section(&mut md, a);
    }

    let _ = writeln!(md, "## Cost\n");
    let _ = writeln!(md, "| Task | Method | Env steps | Wall-clock (s) | To threshold (steps) | To threshold (s) | collect / render / update / eval (s) |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for t in &s.tasks {
        for m in &t.methods {
            let p = |k: &str| m.phases.get(k).copied().unwrap_or(0.0);
            let _ = writeln!(
                md,
                "| {} | {} | {:.0} | {:.1} | {} | {} | {:.1} / {:.1} / {:.1} / {:.1} |",
                t.task,
                if m.scripted_teacher {
                    format!(
                        "{} (scripted teacher: stage 1 costs 0 env steps, 0 s)",
                        m.method.label()
                    )
                } else {
                    m.method.label().to_string()
                },
                m.env_steps,
                m.wall_s,
                m.reach_env_steps
                    .filter(|_| m.reached == m.seeds)
                    .map(|x| format!("{:.0}", x.mean))
                    .unwrap_or_else(|| format!("{}/{} seeds", m.reached, m.seeds)),
                m.reach_wall_s
                    .filter(|_| m.reached == m.seeds)
                    .map(|x| format!("{:.1}", x.mean))
                    .unwrap_or_else(|| "—".into()),
                p("collect"),
                p("render"),
                p("update"),
                p("eval"),
            );
        }
    }
    let _ = writeln!(md, "\n## Figures\n");
    let _ = writeln!(md, "Each figure is also written as PNG (2× resolution) and PDF beside the SVG; `runs.csv` holds every evaluation point (one row per task, method, seed and point) to redo them.\n");
    for (i, (file, caption)) in figures(s).iter().enumerate() {
        let _ = writeln!(md, "![Figure {}]({file})\n", i + 1);
        let _ = writeln!(md, "*Figure {}: {caption}*\n", i + 1);
    }
    md
}

/// The rliable section of S2V against one visual-RL method.
fn aggregates_section(md: &mut String, a: &Aggregates) {
    let v = Method::short(a.visual);
    let _ = writeln!(md, "\n## Aggregates over tasks (rliable): S2V and {v}\n");
    if a.tasks.is_empty() {
        let _ = writeln!(
            md,
            "No task has both S2V and {v} runs: nothing to aggregate.\n"
        );
        return;
    }
    let _ = writeln!(md, "Over {} task(s) with both methods ({}), normalised scores (success rate or return / 1000), runs of all tasks pooled; 95% percentile CIs from {} stratified-bootstrap resamples (runs resampled within each task, seed {}). IQM = mean of the middle 50% of runs (scipy's `trim_mean(x, 0.25)`, as rliable: ⌊n/4⌋ runs dropped at each end). Following Agarwal et al., \"Deep RL at the Edge of the Statistical Precipice\", NeurIPS 2021.\n", a.tasks.len(), a.tasks.join(", "), a.bootstrap_reps, a.bootstrap_seed);
    let _ = writeln!(md, "| Method | Runs | Mean | IQM |");
    let _ = writeln!(md, "|---|---|---|---|");
    let f = |c: &Option<BootstrapCi>| c.map(|c| c.format(3)).unwrap_or_else(|| "—".into());
    for m in &a.methods {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} |",
            m.method.label(),
            m.runs,
            f(&m.mean),
            f(&m.iqm)
        );
    }
    let _ = writeln!(md, "\nProbability of improvement P(S2V > {v}) = {} (per task over all pairs of seeds, ties ½, averaged over tasks; > 0.5 favours S2V).\n", f(&a.p_s2v_over_visual));
}
