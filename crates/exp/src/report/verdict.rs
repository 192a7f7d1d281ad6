//! The recommendation: which method, if any, the seeds let the report name.

use super::*;

/// `Some(true)` if `a`'s 95% CI lies wholly above `b`'s, `Some(false)` if wholly below, `None`
/// when they overlap, either has no CI, or either rests on one seed (a success rate's Wilson
/// interval exists for one seed, but says nothing of how seeds differ).
pub(super) fn separated(a: &Interval, b: &Interval) -> Option<bool> {
    let (Some(alo), Some(ahi), Some(blo), Some(bhi)) = (a.lo, a.hi, b.lo, b.hi) else {
        return None;
    };
    if a.n < 2 || b.n < 2 {
        return None;
    }
    if alo > bhi {
        Some(true)
    } else if ahi < blo {
        Some(false)
    } else {
        None
    }
}

/// The method whose CI lies wholly above the other's: S2V (its interval first) or `other`.
pub(super) fn ahead(s2v: &Interval, visual: &Interval, other: Method) -> Option<Method> {
    separated(s2v, visual).map(|s2v_above| if s2v_above { Method::student() } else { other })
}

pub(super) fn seeds_phrase(s: &MethodResult, a: &MethodResult) -> String {
    let one = |n: usize| if n == 1 { "seed" } else { "seeds" };
    if s.seeds == a.seeds {
        format!("{} {}", s.seeds, one(s.seeds))
    } else {
        format!(
            "{} (S2V) and {} ({}) seeds",
            s.seeds,
            a.seeds,
            Method::short(a.method)
        )
    }
}

pub(super) fn pct(i: &Interval) -> String {
    match (i.lo, i.hi) {
        (Some(lo), Some(hi)) => format!(
            "{:.0}% [{:.0}, {:.0}]",
            100.0 * i.mean,
            100.0 * lo,
            100.0 * hi
        ),
        _ => format!("{:.0}% (n={}, no CI)", 100.0 * i.mean, i.n),
    }
}

pub(super) fn secs(i: &Interval) -> String {
    match (i.lo, i.hi) {
        (Some(lo), Some(hi)) => format!("{:.0} s [{lo:.0}, {hi:.0}]", i.mean),
        _ => format!("{:.0} s (n={}, no CI)", i.mean, i.n),
    }
}

/// The sentence on a method still rising at its budget's end (`metrics`' rule).
fn rising_phrase(m: &MethodResult, unit_scale: f64, of: &str) -> String {
    let seeds = if m.rising_seeds.is_empty() {
        String::new()
    } else {
        format!(
            "; seed(s) {} on their own",
            m.rising_seeds
                .iter()
                .map(u64::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    format!(
        "{} is still rising at its budget's end (its final evaluations average {:.0}% of {of}, \
         {:.0} points above the stretch before them{seeds})",
        Method::short(m.method),
        100.0 * m.of_baseline.mean,
        100.0 * m.rise.unwrap_or(0.0) / unit_scale
    )
}

/// Why a method's final value is no asymptote: seeds with fewer than 3 evaluations.
fn few_points_phrase(m: &MethodResult) -> String {
    format!(
        "{}'s final value is not an asymptote (seed(s) {} stopped after fewer than {} \
         evaluations, so whether it was still rising is not known)",
        Method::short(m.method),
        m.few_points_seeds
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(", "),
        MIN_ASYMPTOTIC_POINTS
    )
}

/// Why an equal-wall-clock verdict is refused: the visual-RL seeds that ran for less
/// wall-clock than their S2V seed, each with both times. `None` when every one ran at least
/// as long.
pub(super) fn shorter_visual(e: &EqualWallClock) -> Option<String> {
    let short: Vec<String> = e
        .per_seed
        .iter()
        .filter(|s| s.visual_shorter)
        .map(|s| {
            format!(
                "{} seed {} ran {:.0} s, less than {} ({:.0} s, stage 1 + 2)",
                Method::short(e.method),
                s.seed,
                s.visual_wall_s,
                if s.s2v.is_some() {
                    "its S2V seed"
                } else {
                    "S2V's mean"
                },
                s.wall_s
            )
        })
        .collect();
    (!short.is_empty()).then(|| {
        format!(
            "no verdict at equal wall-clock: {}; its final value is not its value at S2V's \
             wall-clock",
            short.join("; ")
        )
    })
}

/// The decision rules (module doc) applied to one task's S2V results and those of one
/// visual-RL method (`visual`: AAC or DrQ-v2).
pub fn recommend(
    baseline: &Baseline,
    s2v: Option<&MethodResult>,
    visual: Option<&MethodResult>,
    equal_wall: Option<&EqualWallClock>,
) -> Verdict {
    let (Some(s), Some(a)) = (s2v, visual) else {
        return Verdict {
            final_winner: None,
            faster: None,
            at_equal_wall_clock: None,
            still_rising: vec![],
            equal_wall_clock_refused: None,
            text: "not enough runs: both S2V and a visual-RL method are needed for a \
                   recommendation"
                .into(),
        };
    };
    let v = Method::short(a.method);
    if s.seeds == 0 || a.seeds == 0 {
        return Verdict {
            final_winner: None,
            faster: None,
            at_equal_wall_clock: None,
            still_rising: vec![],
            equal_wall_clock_refused: None,
            text: format!(
                "not enough runs: {} S2V and {} {v} seeds have an evaluation point",
                s.seeds, a.seeds
            ),
        };
    }
    let seeds = seeds_phrase(s, a);
    let of = baseline.phrase();
    let final_nums = format!(
        "S2V {} vs {v} {} of {of}",
        pct(&s.of_baseline),
        pct(&a.of_baseline)
    );
    // A final-performance ranking needs both methods at their asymptote: none still rising, and
    // none whose "asymptote" is fewer than 3 evaluations (a run cut by its wall-clock budget
    // after one or two, whose rise the curve cannot show).
    let rising: Vec<&MethodResult> = [s, a].into_iter().filter(|m| m.still_rising).collect();
    let still_rising: Vec<Method> = rising.iter().map(|m| m.method).collect();
    let unsettled: Vec<&MethodResult> = [s, a]
        .into_iter()
        .filter(|m| !m.still_rising && !m.few_points_seeds.is_empty())
        .collect();
    let final_winner = if rising.is_empty() && unsettled.is_empty() {
        ahead(&s.of_baseline, &a.of_baseline, a.method)
    } else {
        None
    };
    let final_text = match final_winner {
        _ if !rising.is_empty() || !unsettled.is_empty() => format!(
            "no final-performance ranking: {} ({final_nums})",
            rising
                .iter()
                .map(|m| rising_phrase(m, baseline.value, of))
                .chain(unsettled.iter().map(|m| few_points_phrase(m)))
                .collect::<Vec<_>>()
                .join(", and ")
        ),
        Some(m) => format!(
            "higher final performance ({final_nums}; 95% CIs separate at {seeds})",
            final_nums = if m == Method::student() {
                final_nums.clone()
            } else {
                format!(
                    "{v} {} vs S2V {} of {of}",
                    pct(&a.of_baseline),
                    pct(&s.of_baseline)
                )
            }
        ),
        None => format!("no significant difference in final performance at {seeds} ({final_nums})"),
    };

    // Wall-clock to the common threshold.
    let goal = format!("90% of {of}");
    let all = |m: &MethodResult| m.seeds >= 2 && m.reached == m.seeds;
    let none = |m: &MethodResult| m.seeds >= 2 && m.reached == 0;
    let (faster, speed_text) = match (&s.reach_wall_s, &a.reach_wall_s) {
        _ if s.reached == 0 && a.reached == 0 => {
            (None, format!("neither method reaches {goal}"))
        }
        (Some(sw), Some(aw)) if s.reached == s.seeds && a.reached == a.seeds => {
            match separated(aw, sw) {
                Some(true) => (
                    Some(Method::student()),
                    format!("S2V reaches {goal} sooner: {} (stage 1 + 2) vs {} for {v}", secs(sw), secs(aw)),
                ),
                Some(false) => (
                    Some(a.method),
                    format!("{v} reaches {goal} sooner: {} vs {} for S2V (stage 1 + 2)", secs(aw), secs(sw)),
                ),
                None => (
                    None,
                    format!(
                        "no significant difference in wall-clock to {goal} at {seeds} (S2V {} with stage 1 + 2, {v} {})",
                        secs(sw),
                        secs(aw)
                    ),
                ),
            }
        }
        (Some(sw), _) if all(s) && none(a) => (
            Some(Method::student()),
            format!(
                "{v} never reaches {goal} (0/{} seeds) while S2V does in all {} ({} with stage 1 + 2)",
                a.seeds,
                s.seeds,
                secs(sw)
            ),
        ),
        (_, Some(aw)) if all(a) && none(s) => (
            Some(a.method),
            format!(
                "S2V never reaches {goal} (0/{} seeds) while {v} does in all {} ({})",
                s.seeds,
                a.seeds,
                secs(aw)
            ),
        ),
        _ => (
            None,
            format!(
                "{goal} is reached by S2V in {}/{} seeds and by {v} in {}/{}: no wall-clock comparison at {seeds}",
                s.reached, s.seeds, a.reached, a.seeds
            ),
        ),
    };
    let refused = equal_wall.and_then(shorter_visual);
    let (at_equal_wall_clock, equal_text) = match (equal_wall, &refused) {
        (Some(e), Some(why)) => (
            None,
            format!(
                "{why} (S2V {} vs {v} {} of {of}, {v}'s read at its end)",
                pct(&e.s2v),
                pct(&e.visual)
            ),
        ),
        (Some(e), None) => {
            let winner = ahead(&e.s2v, &e.visual, a.method);
            let verdict = match winner {
                Some(m) if m == Method::student() => "S2V ahead, 95% CIs separate".to_string(),
                Some(_) => format!("{v} ahead, 95% CIs separate"),
                None => "no significant difference".to_string(),
            };
            (
                winner,
                format!(
                    "at S2V's wall-clock ({:.0} s, stage 1 + 2) S2V {} vs {v} {} of {of} ({verdict})",
                    e.wall_s,
                    pct(&e.s2v),
                    pct(&e.visual)
                ),
            )
        }
        (None, _) => (None, "no equal-wall-clock reading".to_string()),
    };
    let head = match (final_winner, at_equal_wall_clock, faster) {
        (Some(m), _, _) => format!("**{}**", m.label()),
        (None, Some(m), _) => format!("**{} at equal wall-clock**", m.label()),
        (None, None, Some(m)) => format!("**{} if wall-clock matters**", m.label()),
        (None, None, None) if !still_rising.is_empty() => format!(
            "**No verdict: {} still rising at the budget's end**",
            still_rising
                .iter()
                .map(|m| Method::short(*m))
                .collect::<Vec<_>>()
                .join(" and ")
        ),
        (None, None, None) => format!("**No significant difference at {seeds}**"),
    };
    Verdict {
        final_winner,
        faster,
        at_equal_wall_clock,
        still_rising,
        equal_wall_clock_refused: refused,
        text: format!("{head}: {final_text}; {equal_text}; {speed_text}."),
    }
}
