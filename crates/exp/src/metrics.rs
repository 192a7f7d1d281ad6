//! The paper's metrics, computed from evaluation curves.
//!
//! Definitions (documented here once, used by `compare` and `report`):
//! * **Asymptotic performance** of a run: the mean of the evaluation points in the last 3% of
//!   its env steps (the paper's window), extended back to the last [`MIN_ASYMPTOTIC_POINTS`]
//!   (3) points where fewer fall inside it, so a final value is never one evaluation of
//!   3-10 episodes. A run with fewer than 3 evaluation points in all is averaged over what it
//!   has, and [`Asymptotic::few_points`] says so (the report marks it).
//! * **Still rising** at a run's budget's end: the mean of its asymptotic window exceeds the
//!   mean of the evaluation points in the stretch of env steps of the same length just before
//!   that window (the window spans `[a, b]`: the stretch is `[a − (b − a), a)`; where no
//!   evaluation falls there, the one just before the window stands for it) by more than
//!   [`RISING_TOLERANCE`] (5%) of the curve's range (its highest evaluation minus its lowest:
//!   what the run gained), and by more than [`RISING_FLOOR`] (1%) of the task's maximum (so
//!   a curve flat near zero does not rise by wiggling). A method is still rising when its
//!   seeds' mean rise exceeds both, taken on their mean range. The rule is deliberately simple
//!   and errs towards "rising" on noisy curves: its only use is to *refuse* a claim (a
//!   final-performance ranking, or "converged" for the easy/hard split).
//! * **95% confidence interval** across seeds: for returns, mean ± t(0.975, n−1)·s/√n (Student
//!   t, sample standard deviation; with one seed the interval is undefined and reported as
//!   such). Success rates and times have their own intervals, which stay in their range (see
//!   [`crate::stats::success_rate_ci`] and [`crate::stats::bootstrap_mean_ci`]).
//! * **Time to a threshold**: the first evaluation point whose value reaches
//!   `fraction × reference` (for a positive reference), in env steps and in wall-clock seconds.
//!   Reports compare methods at a *common* reference (the teacher's final performance, see
//!   `report`), never each method's own final value, which would reward a method for a low
//!   plateau.
//! * **Easy or hard** (the paper's rule: does state RL converge within the budget?), from each
//!   state-RL (teacher) run's curve, normalised by the task's maximum: a run *converged* when
//!   it learned (asymptotic score ≥ [`LEARNED_SCORE`]) and is not still rising at its budget's
//!   end; it converged at its first evaluation reaching 90% of its asymptotic performance. A
//!   task is *easy* when every teacher run converged, by [`EASY_THRESHOLD_STEPS`] (the paper's
//!   4M) at the latest; *hard* when some teacher run is still rising at its budget's end, never
//!   learned within it, or converged only after the threshold; *undetermined* without teacher
//!   runs (a scripted teacher) or with a curve too short to tell (no points just before its
//!   asymptotic window).

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// One evaluation of a policy during training.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalPoint {
    pub env_steps: u64,
    pub wall_s: f64,
    pub value: f64,
    /// Episodes behind this evaluation, where the run recorded it (`eval_episodes`): what a
    /// success rate's binomial interval counts.
    #[serde(default)]
    pub episodes: Option<usize>,
}

/// The paper's asymptotic window: the last 3% of env steps (where `eval.final_points` puts its
/// evaluations).
pub const ASYMPTOTIC_WINDOW: f64 = s2v_learn::config::FINAL_EVAL_WINDOW;
/// The fewest evaluation points an asymptotic value averages (where the run has them).
pub const MIN_ASYMPTOTIC_POINTS: usize = 3;
/// A rise (last window over the stretch before) above this fraction of the curve's range is
/// "still rising" (where it also passes [`RISING_FLOOR`]).
pub const RISING_TOLERANCE: f64 = 0.05;
/// ... and above this fraction of the task's maximum.
pub const RISING_FLOOR: f64 = 0.01;
/// A normalised asymptotic score below this has not learned the task.
pub const LEARNED_SCORE: f64 = 0.1;
/// Fraction of the reference (the teacher's final performance) for the "time to reach" metric.
pub const REACH_FRACTION: f64 = 0.9;
/// Env steps within which state RL must converge for a task to be easy.
pub const EASY_THRESHOLD_STEPS: u64 = 4_000_000;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Asymptotic {
    pub value: f64,
    /// Evaluation points averaged: those in the window, at least [`MIN_ASYMPTOTIC_POINTS`]
    /// where the run has that many.
    pub points: usize,
    /// Env steps of the window's first point.
    pub from_env_steps: u64,
    /// Episodes behind the averaged points, where every one of them recorded its count.
    pub episodes: Option<usize>,
    /// The mean of the evaluation points in the stretch of env steps as long as the window,
    /// just before it (module doc); `None` when no point falls there.
    pub before: Option<f64>,
    /// The curve's highest value minus its lowest.
    pub range: f64,
}

impl Asymptotic {
    /// The run has fewer than [`MIN_ASYMPTOTIC_POINTS`] evaluation points in all.
    pub fn few_points(&self) -> bool {
        self.points < MIN_ASYMPTOTIC_POINTS
    }

    /// How much the window's mean exceeds the points before it, in the curve's unit.
    pub fn rise(&self) -> Option<f64> {
        self.before.map(|b| self.value - b)
    }

    /// Still rising at the budget's end (module doc), on a task whose maximum is `task_max`.
    pub fn still_rising(&self, task_max: f64) -> bool {
        self.rise()
            .is_some_and(|r| is_rising(r, self.range, task_max))
    }
}

/// A rise of `rise` on a curve of range `range` (both in the task's unit) counts as still
/// rising on a task of maximum `task_max` (module doc).
pub fn is_rising(rise: f64, range: f64, task_max: f64) -> bool {
    rise > RISING_TOLERANCE * range && rise > RISING_FLOOR * task_max
}

fn mean_of(xs: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// The asymptotic value of a curve (module doc): the points in the last `window` fraction of
/// `total_env_steps`, or the last [`MIN_ASYMPTOTIC_POINTS`] where fewer fall inside.
pub fn asymptotic(points: &[EvalPoint], total_env_steps: u64, window: f64) -> Option<Asymptotic> {
    let mut sorted: Vec<&EvalPoint> = points.iter().collect();
    sorted.sort_by_key(|p| p.env_steps);
    let start = total_env_steps as f64 * (1.0 - window);
    let inside = sorted
        .iter()
        .filter(|p| p.env_steps as f64 >= start)
        .count();
    let k = inside.max(MIN_ASYMPTOTIC_POINTS).min(sorted.len());
    if k == 0 {
        return None;
    }
    let (head, tail) = sorted.split_at(sorted.len() - k);
    let (from, to) = (tail[0].env_steps, tail[k - 1].env_steps);
    let since = from.saturating_sub(to - from);
    let (lo, hi) = sorted
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
            (l.min(p.value), h.max(p.value))
        });
    Some(Asymptotic {
        range: hi - lo,
        value: mean_of(tail.iter().map(|p| p.value))?,
        points: k,
        from_env_steps: from,
        episodes: tail.iter().map(|p| p.episodes).sum(),
        // The stretch before the window, or the evaluation just before it where none fall
        // there: the window's dense final points (`eval.final_points`) span 2% of the budget,
        // and the periodic evaluation before them usually lies further back.
        before: mean_of(
            head.iter()
                .filter(|p| p.env_steps >= since && p.env_steps < from)
                .map(|p| p.value),
        )
        .or_else(|| head.last().map(|p| p.value)),
    })
}

/// How an [`Interval`] was computed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CiMethod {
    /// Mean ± Student t (returns).
    #[default]
    StudentT,
    /// Percentile bootstrap of the mean over seeds (times): inside the data's range.
    Bootstrap,
    /// Success rates: the hull of the Wilson score interval of the pooled evaluation
    /// episodes and the seeds' percentile bootstrap ([`crate::stats::success_rate_ci`]).
    WilsonBootstrap,
}

/// Mean and 95% interval over seeds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    pub mean: f64,
    /// `None` where the data cannot bound the mean (fewer than two seeds, for Student t).
    pub lo: Option<f64>,
    pub hi: Option<f64>,
    /// Seeds.
    pub n: usize,
    #[serde(default)]
    pub method: CiMethod,
}

impl Interval {
    /// The interval cut to `[lo, hi]`, the range the quantity can take: the true mean lies
    /// in it, so the cut keeps the interval's coverage and no bound claims the impossible
    /// (a Student-t interval over 2 seeds of DMC returns reached [-267, 1946]).
    pub fn within(&self, lo: f64, hi: f64) -> Interval {
        Interval {
            lo: self.lo.map(|x| x.clamp(lo, hi)),
            hi: self.hi.map(|x| x.clamp(lo, hi)),
            ..*self
        }
    }

    /// The same interval in another unit (`x · factor`, for a positive factor).
    pub fn scaled(&self, factor: f64) -> Interval {
        Interval {
            mean: self.mean * factor,
            lo: self.lo.map(|x| x * factor),
            hi: self.hi.map(|x| x * factor),
            ..*self
        }
    }
}

impl Interval {
    /// `mean [lo, hi]` in the paper's format.
    pub fn format(&self, decimals: usize) -> String {
        match (self.lo, self.hi) {
            (Some(lo), Some(hi)) => {
                format!("{:.d$} [{:.d$}, {:.d$}]", self.mean, lo, hi, d = decimals)
            }
            _ => format!("{:.d$} [n={}: no CI]", self.mean, self.n, d = decimals),
        }
    }
}

/// Mean and Student-t 95% interval over seeds (for returns).
pub fn mean_ci95(samples: &[f64]) -> Interval {
    let n = samples.len();
    if n == 0 {
        return Interval {
            mean: f64::NAN,
            lo: None,
            hi: None,
            n,
            method: CiMethod::StudentT,
        };
    }
    let mean = samples.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return Interval {
            mean,
            lo: None,
            hi: None,
            n,
            method: CiMethod::StudentT,
        };
    }
    let var = samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let t = StudentsT::new(0.0, 1.0, (n - 1) as f64)
        .expect("valid dof")
        .inverse_cdf(0.975);
    let half = t * var.sqrt() / (n as f64).sqrt();
    Interval {
        mean,
        lo: Some(mean - half),
        hi: Some(mean + half),
        n,
        method: CiMethod::StudentT,
    }
}

/// First point reaching `fraction × final_value`, as (env steps, wall seconds); `final_value`
/// is the reference (a common one when methods are compared).
pub fn time_to_fraction(
    points: &[EvalPoint],
    fraction: f64,
    final_value: f64,
) -> Option<(u64, f64)> {
    if final_value.is_nan() || final_value <= 0.0 {
        return None;
    }
    let mut sorted: Vec<&EvalPoint> = points.iter().collect();
    sorted.sort_by_key(|p| p.env_steps);
    sorted
        .iter()
        .find(|p| p.value >= fraction * final_value)
        .map(|p| (p.env_steps, p.wall_s))
}

/// Stage 1 + stage 2: what S2V really costs.
pub fn s2v_totals(stage1: (u64, f64), stage2: (u64, f64)) -> (u64, f64) {
    (stage1.0 + stage2.0, stage1.1 + stage2.1)
}

/// A stage-2 curve placed after its teacher's cost, so S2V's curves count both stages.
pub fn offset_curve(points: &[EvalPoint], env_steps: u64, wall_s: f64) -> Vec<EvalPoint> {
    points
        .iter()
        .map(|p| EvalPoint {
            env_steps: p.env_steps + env_steps,
            wall_s: p.wall_s + wall_s,
            ..*p
        })
        .collect()
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Difficulty {
    Easy,
    Hard,
    Undetermined,
}

/// What one state-RL (teacher) run says about the task's difficulty (module doc).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "state")]
pub enum Convergence {
    /// Learned and flat at its budget's end; `env_steps`: its first evaluation at 90% of its
    /// asymptotic performance.
    Converged { env_steps: u64 },
    /// Its last evaluations still rise (by `rise`, normalised).
    StillRising { rise: f64 },
    /// Its asymptotic normalised score stays below [`LEARNED_SCORE`].
    NotLearned { score: f64 },
    /// No evaluation points just before its asymptotic window: nothing to compare it with.
    TooShort,
}

/// The convergence of one state-RL run from its curve of normalised scores.
pub fn convergence(state_curve: &[EvalPoint], total_env_steps: u64) -> Convergence {
    let Some(asym) = asymptotic(state_curve, total_env_steps, ASYMPTOTIC_WINDOW) else {
        return Convergence::TooShort;
    };
    let Some(rise) = asym.rise() else {
        return Convergence::TooShort;
    };
    if asym.value < LEARNED_SCORE {
        return Convergence::NotLearned { score: asym.value };
    }
    if is_rising(rise, asym.range, 1.0) {
        return Convergence::StillRising { rise };
    }
    match time_to_fraction(state_curve, REACH_FRACTION, asym.value) {
        Some((env_steps, _)) => Convergence::Converged { env_steps },
        // Unreachable for a positive asymptote (its window's points average to it).
        None => Convergence::TooShort,
    }
}

/// Easy/hard from the task's teacher runs (module doc), with the reason in words.
pub fn difficulty(runs: &[(u64, Convergence)], threshold: u64) -> (Difficulty, String) {
    if runs.is_empty() {
        return (
            Difficulty::Undetermined,
            "no state-RL (teacher) runs to tell whether state RL converges".into(),
        );
    }
    let seeds = |f: &dyn Fn(&Convergence) -> bool| -> Vec<String> {
        runs.iter()
            .filter(|(_, c)| f(c))
            .map(|(s, _)| s.to_string())
            .collect()
    };
    let rising = seeds(&|c| matches!(c, Convergence::StillRising { .. }));
    let never = seeds(&|c| matches!(c, Convergence::NotLearned { .. }));
    let late =
        seeds(&|c| matches!(c, Convergence::Converged { env_steps } if *env_steps > threshold));
    let short = seeds(&|c| matches!(c, Convergence::TooShort));
    let mut why = Vec::new();
    if !rising.is_empty() {
        why.push(format!(
            "state RL is still rising at its budget's end in seed(s) {}",
            rising.join(", ")
        ));
    }
    if !never.is_empty() {
        why.push(format!(
            "state RL never learns within its budget in seed(s) {}",
            never.join(", ")
        ));
    }
    if !late.is_empty() {
        why.push(format!(
            "state RL converges only after {threshold} env steps in seed(s) {}",
            late.join(", ")
        ));
    }
    if !why.is_empty() {
        return (Difficulty::Hard, why.join("; "));
    }
    if !short.is_empty() {
        return (
            Difficulty::Undetermined,
            format!(
                "seed(s) {}: too few evaluation points to tell whether state RL converged",
                short.join(", ")
            ),
        );
    }
    let latest = runs
        .iter()
        .filter_map(|(_, c)| match c {
            Convergence::Converged { env_steps } => Some(*env_steps),
            _ => None,
        })
        .max()
        .unwrap_or(0);
    (
        Difficulty::Easy,
        format!(
            "state RL converges within its budget in all {} seed(s), by {latest} env steps",
            runs.len()
        ),
    )
}

/// Linear interpolation of a curve at `x` (held constant outside its range), on the axis
/// chosen by `key` (env steps or wall-clock); used to average seeds on a common grid.
pub fn interpolate(points: &[EvalPoint], x: f64, key: fn(&EvalPoint) -> f64) -> Option<f64> {
    let mut sorted: Vec<&EvalPoint> = points.iter().collect();
    sorted.sort_by(|a, b| key(a).total_cmp(&key(b)));
    let first = sorted.first()?;
    if x <= key(first) {
        return Some(first.value);
    }
    for w in sorted.windows(2) {
        let (a, b) = (w[0], w[1]);
        if x <= key(b) {
            let span = key(b) - key(a);
            let t = if span > 0.0 { (x - key(a)) / span } else { 1.0 };
            return Some(a.value + t * (b.value - a.value));
        }
    }
    Some(sorted.last()?.value)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(env_steps: u64, value: f64) -> EvalPoint {
        EvalPoint {
            env_steps,
            wall_s: env_steps as f64 / 100.0,
            value,
            episodes: None,
        }
    }

    #[test]
    fn ci_of_known_samples() {
        // mean 2, s = 1, n = 3: t(0.975, 2) = 4.302652729911275, half = 4.3027 / sqrt(3).
        let ci = mean_ci95(&[1.0, 2.0, 3.0]);
        let half = 4.302652729911275 / 3f64.sqrt();
        assert!((ci.mean - 2.0).abs() < 1e-12);
        assert!((ci.lo.unwrap() - (2.0 - half)).abs() < 1e-9);
        assert!((ci.hi.unwrap() - (2.0 + half)).abs() < 1e-9);
        // n = 5 samples 10, 12, 14, 16, 18: s = sqrt(10), t(0.975, 4) = 2.7764451051977987.
        let ci = mean_ci95(&[10.0, 12.0, 14.0, 16.0, 18.0]);
        let half = 2.7764451051977987 * 10f64.sqrt() / 5f64.sqrt();
        assert!((ci.hi.unwrap() - (14.0 + half)).abs() < 1e-9);
        let one = mean_ci95(&[5.0]);
        assert_eq!((one.mean, one.lo, one.n), (5.0, None, 1));
        assert_eq!(one.format(1), "5.0 [n=1: no CI]");
        assert_eq!(mean_ci95(&[1.0, 1.0]).format(2), "1.00 [1.00, 1.00]");
    }

    #[test]
    fn asymptotic_window_edges() {
        // Total 1000 steps: the window starts at 970 inclusive. Four points inside: all four.
        let pts = [
            p(900, 1.0),
            p(940, 2.0),
            p(970, 3.0),
            p(980, 4.0),
            p(990, 5.0),
            p(1000, 8.0),
        ];
        let a = asymptotic(&pts, 1000, ASYMPTOTIC_WINDOW).unwrap();
        assert_eq!((a.value, a.points, a.from_env_steps), (5.0, 4, 970));
        // Window [970, 1000] (30 steps): the stretch before it is [940, 970): just 940.
        assert_eq!(a.before, Some(2.0));
        assert!(!a.few_points());
        // Two points inside (970, 1000): extended back to the last three, not one or two.
        let pts = [p(900, 1.0), p(969, 2.0), p(970, 3.0), p(1000, 7.0)];
        let a = asymptotic(&pts, 1000, ASYMPTOTIC_WINDOW).unwrap();
        assert_eq!((a.value, a.points, a.from_env_steps), (4.0, 3, 969));
        // Window [969, 1000]: the stretch [938, 969) holds no point, so the one just before
        // the window (900) stands for it.
        assert_eq!(a.before, Some(1.0));
        // None inside at all: still the last three (the paper's 3% alone would use one).
        let pts = [
            p(0, 0.0),
            p(200, 1.0),
            p(400, 2.0),
            p(600, 6.0),
            p(800, 7.0),
        ];
        let a = asymptotic(&pts, 1000, ASYMPTOTIC_WINDOW).unwrap();
        assert_eq!((a.value, a.points), (5.0, 3));
        // Window [400, 800]: the stretch [0, 400) holds 0 and 200.
        assert_eq!(a.before, Some(0.5));
        // Fewer than three in the whole run: the mean of what there is, flagged.
        let a = asymptotic(&[p(100, 1.0), p(500, 7.0)], 1000, ASYMPTOTIC_WINDOW).unwrap();
        assert_eq!((a.value, a.points, a.before), (4.0, 2, None));
        assert!(a.few_points());
        assert!(asymptotic(&[], 1000, ASYMPTOTIC_WINDOW).is_none());
        // Episodes add up where every averaged point recorded them.
        let with = |e: Option<usize>| EvalPoint {
            episodes: e,
            ..p(1000, 1.0)
        };
        let a = asymptotic(
            &[with(Some(10)), with(Some(10)), with(Some(20))],
            1000,
            0.03,
        );
        assert_eq!(a.unwrap().episodes, Some(40));
        let a = asymptotic(&[with(Some(10)), with(None), with(Some(20))], 1000, 0.03);
        assert_eq!(a.unwrap().episodes, None);
    }

    #[test]
    fn still_rising_compares_the_window_with_the_stretch_before_it() {
        // Evaluations every 100 of 2000 steps. Window: the last three, [1800, 2000]; the
        // stretch before: [1600, 1800), points 1600 and 1700.
        let curve = |f: &dyn Fn(u64) -> f64| -> Vec<EvalPoint> {
            (0..=20).map(|i| p(i * 100, f(i * 100))).collect()
        };
        // Linear 0 → 100 (a success rate): window mean 95, before 82.5: a rise of 12.5, above
        // 5% of the range (100) and 1% of the maximum.
        let a = asymptotic(&curve(&|s| s as f64 / 20.0), 2000, ASYMPTOTIC_WINDOW).unwrap();
        assert_eq!((a.value, a.before, a.range), (95.0, Some(82.5), 100.0));
        assert!(a.still_rising(100.0));
        // Linear 0 → 340 on a return task (maximum 1000): rise 42.5 > 17 and > 10.
        let a = asymptotic(&curve(&|s| s as f64 * 0.17), 2000, ASYMPTOTIC_WINDOW).unwrap();
        assert!((a.rise().unwrap() - 42.5).abs() < 1e-9);
        assert!(a.still_rising(1000.0));
        // Linear 0 → 4% success: rise 0.5 is 12.5% of its range but under 1% of the maximum.
        let a = asymptotic(&curve(&|s| s as f64 / 500.0), 2000, ASYMPTOTIC_WINDOW).unwrap();
        assert!(!a.still_rising(100.0));
        // Flat from 1000 steps on: rise 0.
        let a = asymptotic(&curve(&|s| (s.min(1000) / 10) as f64), 2000, 0.03).unwrap();
        assert_eq!(a.rise(), Some(0.0));
        assert!(!a.still_rising(100.0));
        // A rise of exactly 5% of the range is within the tolerance; just above it is not.
        assert!(!is_rising(5.0, 100.0, 100.0));
        assert!(is_rising(5.001, 100.0, 100.0));
        assert!(!is_rising(0.9, 4.0, 100.0));
        // No points before the window: it cannot be called rising.
        let a = asymptotic(&[p(0, 0.0), p(500, 50.0), p(1000, 100.0)], 1000, 0.03).unwrap();
        assert_eq!(a.before, None);
        assert!(!a.still_rising(100.0));
        // Dense final points (98%, 99%, 100% of 24k) after evaluations every 6k: the stretch
        // before the window ([23 040, 23 520)) holds none, so the one at 18k stands for it.
        let dense = |last: [f64; 3]| {
            let mut c: Vec<EvalPoint> = [(6_000, 458.0), (12_000, 836.0), (18_000, 957.0)]
                .iter()
                .map(|&(s, v)| p(s, v))
                .collect();
            c.extend(
                [23_520, 23_760, 24_000]
                    .iter()
                    .zip(last)
                    .map(|(&s, v)| p(s, v)),
            );
            asymptotic(&c, 24_000, ASYMPTOTIC_WINDOW).unwrap()
        };
        let flat = dense([936.0, 971.0, 988.0]);
        assert_eq!((flat.points, flat.before), (3, Some(957.0)));
        assert!(
            !flat.still_rising(1000.0),
            "965 against 957: within 5% of the range"
        );
        let rising = dense([990.0, 995.0, 1000.0]);
        assert!(
            rising.still_rising(1000.0),
            "995 against 957: 38 > 5% of 542"
        );
    }

    #[test]
    fn s2v_totals_add_both_stages() {
        assert_eq!(
            s2v_totals((1_000_000, 3600.0), (200_000, 1800.5)),
            (1_200_000, 5400.5)
        );
        let shifted = offset_curve(&[p(10, 0.5)], 100, 1.0);
        assert_eq!(shifted[0].env_steps, 110);
        assert!((shifted[0].wall_s - 1.1).abs() < 1e-12);
    }

    #[test]
    fn time_to_fraction_finds_the_first_crossing() {
        let pts = [
            p(0, 0.0),
            p(100, 0.5),
            p(200, 0.95),
            p(300, 0.9),
            p(400, 1.0),
        ];
        assert_eq!(time_to_fraction(&pts, 0.9, 1.0), Some((200, 2.0)));
        assert_eq!(time_to_fraction(&pts, 0.9, 0.0), None);
        assert_eq!(time_to_fraction(&pts, 1.5, 1.0), None);
    }

    #[test]
    fn difficulty_follows_the_convergence_rule() {
        // Normalised curves, one evaluation every 500k steps over 5M.
        let curve = |f: &dyn Fn(f64) -> f64| -> Vec<EvalPoint> {
            (0..=10)
                .map(|i| p(i * 500_000, f(i as f64 / 10.0)))
                .collect()
        };
        // Learns to 0.95 by 1M, flat after: converged at 1M (first point ≥ 0.9 × 0.95).
        let fast = curve(&|x| if x < 0.2 { x * 4.0 } else { 0.95 });
        assert_eq!(
            convergence(&fast, 5_000_000),
            Convergence::Converged {
                env_steps: 1_000_000
            }
        );
        // Flat at 0.6 from 3M on: converged at 3M (2.5M is at 0.5 < 0.54).
        let slow = curve(&|x| if x < 0.6 { x } else { 0.6 });
        assert_eq!(
            convergence(&slow, 5_000_000),
            Convergence::Converged {
                env_steps: 3_000_000
            }
        );
        // Rising to its end: window [4M, 5M] mean 0.9 vs [3M, 4M) mean 0.65.
        let rising = curve(&|x| x);
        match convergence(&rising, 5_000_000) {
            Convergence::StillRising { rise } => assert!((rise - 0.25).abs() < 1e-9, "{rise}"),
            c => panic!("{c:?}"),
        }
        let never = curve(&|x| 0.02 * x);
        match convergence(&never, 5_000_000) {
            Convergence::NotLearned { score } => assert!((score - 0.018).abs() < 1e-12),
            c => panic!("{c:?}"),
        }
        let short = [p(0, 0.0), p(10_000, 0.5), p(20_000, 0.9)];
        assert_eq!(convergence(&short, 20_000), Convergence::TooShort);

        let conv = |c| (0u64, c);
        let (d, why) = difficulty(&[conv(convergence(&fast, 5_000_000))], EASY_THRESHOLD_STEPS);
        assert_eq!(d, Difficulty::Easy);
        assert!(why.contains("by 1000000 env steps"), "{why}");
        // One seed of three still rising makes the task hard, naming the seed.
        let (d, why) = difficulty(
            &[
                (0, convergence(&fast, 5_000_000)),
                (1, convergence(&rising, 5_000_000)),
                (2, convergence(&fast, 5_000_000)),
            ],
            EASY_THRESHOLD_STEPS,
        );
        assert_eq!(d, Difficulty::Hard);
        assert!(
            why.contains("still rising at its budget's end in seed(s) 1"),
            "{why}"
        );
        // Converged, but later than the threshold (here 2M): hard.
        let (d, why) = difficulty(&[conv(convergence(&slow, 5_000_000))], 2_000_000);
        assert_eq!(d, Difficulty::Hard);
        assert!(why.contains("only after 2000000 env steps"), "{why}");
        let (d, _) = difficulty(&[conv(convergence(&slow, 5_000_000))], EASY_THRESHOLD_STEPS);
        assert_eq!(d, Difficulty::Easy);
        let (d, why) = difficulty(
            &[conv(convergence(&never, 5_000_000))],
            EASY_THRESHOLD_STEPS,
        );
        assert_eq!(d, Difficulty::Hard);
        assert!(why.contains("never learns"), "{why}");
        let (d, _) = difficulty(&[conv(Convergence::TooShort)], EASY_THRESHOLD_STEPS);
        assert_eq!(d, Difficulty::Undetermined);
        let (d, why) = difficulty(&[], EASY_THRESHOLD_STEPS);
        assert_eq!(d, Difficulty::Undetermined);
        assert!(why.contains("no state-RL"), "{why}");
    }

    #[test]
    fn interpolation_is_linear_and_clamped() {
        let pts = [p(0, 0.0), p(100, 1.0)];
        let by_steps = |e: &EvalPoint| e.env_steps as f64;
        assert_eq!(interpolate(&pts, 50.0, by_steps), Some(0.5));
        assert_eq!(interpolate(&pts, -5.0, by_steps), Some(0.0));
        assert_eq!(interpolate(&pts, 500.0, by_steps), Some(1.0));
    }
}
