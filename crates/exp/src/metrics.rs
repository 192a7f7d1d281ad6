//! The paper's metrics, computed from evaluation curves.
//!
//! Definitions (documented here once, used by `compare` and `report`):
//! * **Asymptotic performance**: the mean of the evaluation points whose env-step count lies in
//!   the last 3% of the run's total env steps. When no point falls inside that window (sparse
//!   evaluation or a short run), the last evaluation point is used, and the result says so.
//! * **95% confidence interval** across seeds: mean ± t(0.975, n−1)·s/√n (Student t, sample
//!   standard deviation). With one seed the interval is undefined and reported as such.
//! * **Time to a threshold**: the first evaluation point whose value reaches
//!   `fraction × reference` (for a positive reference), in env steps and in wall-clock seconds.
//!   Reports compare methods at a *common* reference (the teacher's final performance, see
//!   `report`), never each method's own final value, which would reward a method for a low
//!   plateau.
//! * **Converged** (for the easy/hard split): a state-SAC run has converged at the first
//!   evaluation point reaching 90% of its asymptotic performance, provided that performance is a
//!   real success (normalised score ≥ 0.1). A task is *easy* if state RL converges within the
//!   threshold (4M env steps by default), *hard* if it converges later or never learns in a run
//!   at least that long, and *undetermined* when a run shorter than the threshold never learned.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// One evaluation of a policy during training.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalPoint {
    pub env_steps: u64,
    pub wall_s: f64,
    pub value: f64,
}

/// The paper's asymptotic window: the last 3% of env steps.
pub const ASYMPTOTIC_WINDOW: f64 = 0.03;
/// Fraction of the reference (the teacher's final performance) for the "time to reach" metric.
pub const REACH_FRACTION: f64 = 0.9;
/// Env steps within which state RL must converge for a task to be easy.
pub const EASY_THRESHOLD_STEPS: u64 = 4_000_000;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Asymptotic {
    pub value: f64,
    /// Evaluation points averaged; 0 means the window was empty and the last point was used.
    pub points_in_window: usize,
}

/// Mean of the points in the last `window` fraction of `total_env_steps` (see module doc).
pub fn asymptotic(points: &[EvalPoint], total_env_steps: u64, window: f64) -> Option<Asymptotic> {
    let last = points.iter().max_by_key(|p| p.env_steps)?;
    let start = total_env_steps as f64 * (1.0 - window);
    let inside: Vec<f64> = points
        .iter()
        .filter(|p| p.env_steps as f64 >= start)
        .map(|p| p.value)
        .collect();
    Some(if inside.is_empty() {
        Asymptotic {
            value: last.value,
            points_in_window: 0,
        }
    } else {
        Asymptotic {
            value: inside.iter().sum::<f64>() / inside.len() as f64,
            points_in_window: inside.len(),
        }
    })
}

/// Mean and Student-t 95% interval over seeds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    pub mean: f64,
    /// `None` with fewer than two samples.
    pub lo: Option<f64>,
    pub hi: Option<f64>,
    pub n: usize,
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

pub fn mean_ci95(samples: &[f64]) -> Interval {
    let n = samples.len();
    if n == 0 {
        return Interval {
            mean: f64::NAN,
            lo: None,
            hi: None,
            n,
        };
    }
    let mean = samples.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return Interval {
            mean,
            lo: None,
            hi: None,
            n,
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
            value: p.value,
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

/// Easy/hard from a state-SAC curve of normalised scores (see module doc).
pub fn difficulty(state_curve: &[EvalPoint], total_env_steps: u64, threshold: u64) -> Difficulty {
    let Some(asym) = asymptotic(state_curve, total_env_steps, ASYMPTOTIC_WINDOW) else {
        return Difficulty::Undetermined;
    };
    let learned = asym.value >= 0.1;
    match (
        learned,
        time_to_fraction(state_curve, REACH_FRACTION, asym.value),
    ) {
        (true, Some((steps, _))) if steps <= threshold => Difficulty::Easy,
        (true, Some(_)) => Difficulty::Hard,
        _ if total_env_steps >= threshold => Difficulty::Hard,
        _ => Difficulty::Undetermined,
    }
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
        // Total 1000 steps: the window starts at 970 inclusive.
        let pts = [p(900, 1.0), p(969, 2.0), p(970, 3.0), p(1000, 5.0)];
        let a = asymptotic(&pts, 1000, ASYMPTOTIC_WINDOW).unwrap();
        assert_eq!((a.value, a.points_in_window), (4.0, 2));
        // No point inside: fall back to the last point.
        let a = asymptotic(&[p(100, 1.0), p(500, 7.0)], 1000, ASYMPTOTIC_WINDOW).unwrap();
        assert_eq!((a.value, a.points_in_window), (7.0, 0));
        assert!(asymptotic(&[], 1000, ASYMPTOTIC_WINDOW).is_none());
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
        let fast = [p(0, 0.0), p(1_000_000, 0.95), p(5_000_000, 1.0)];
        assert_eq!(
            difficulty(&fast, 5_000_000, EASY_THRESHOLD_STEPS),
            Difficulty::Easy
        );
        let slow = [
            p(0, 0.0),
            p(3_000_000, 0.5),
            p(4_500_000, 0.92),
            p(6_000_000, 1.0),
        ];
        assert_eq!(
            difficulty(&slow, 6_000_000, EASY_THRESHOLD_STEPS),
            Difficulty::Hard
        );
        let never = [p(0, 0.0), p(5_000_000, 0.01)];
        assert_eq!(
            difficulty(&never, 5_000_000, EASY_THRESHOLD_STEPS),
            Difficulty::Hard
        );
        let short = [p(0, 0.0), p(20_000, 0.02)];
        assert_eq!(
            difficulty(&short, 20_000, EASY_THRESHOLD_STEPS),
            Difficulty::Undetermined
        );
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
