//! Aggregate statistics over runs and tasks that hold up with few seeds, following rliable:
//! R. Agarwal, M. Schwarzer, P. S. Castro, A. Courville, M. G. Bellemare, "Deep Reinforcement
//! Learning at the Edge of the Statistical Precipice", NeurIPS 2021.
//!
//! Scores are grouped by task: `tasks[i]` holds one score per run (seed) of task `i`, usually
//! normalised (success rate, or DMC return / 1000) so tasks can be pooled.
//! * **Mean ± Student-t 95% CI** over seeds: [`mean_ci95`] (defined once, in `metrics`).
//! * **Interquartile mean (IQM)**: exactly rliable's `aggregate_iqm`, i.e.
//!   `scipy.stats.trim_mean(scores, 0.25, axis=None)` on all runs of all tasks pooled:
//!   ⌊n/4⌋ scores are dropped at each end and the rest averaged. Like scipy there is *no*
//!   fractional weighting when n is not a multiple of 4 (so with n = 3 the IQM is the mean);
//!   we keep scipy's rule so numbers match anyone redoing them with rliable from the CSV.
//! * **Stratified bootstrap CI**: resample each task's runs with replacement (keeping each task's
//!   run count), recompute the statistic, take the 2.5 and 97.5 percentiles (linear
//!   interpolation between order statistics, numpy's default). The RNG is seeded: same input,
//!   same interval.
//! * **Performance profile**: for each τ, the fraction of all runs whose score is > τ (rliable's
//!   run-score distribution).
//! * **Probability of improvement** P(X > Y): per task, the Mann-Whitney count over all pairs of
//!   runs (1 if x > y, ½ if tied) divided by the number of pairs, then averaged over tasks.
//!
//! Intervals of one method on one task that must stay inside their range:
//! * **Times** (wall-clock, env steps): [`bootstrap_mean_ci`], the percentile bootstrap of the
//!   mean over seeds; every resampled mean lies between the smallest and largest seed, so the
//!   interval cannot go below 0 (a Student-t interval of 293 s went to −681 s).
//! * **Success rates**: [`success_rate_ci`], the hull of two 95% intervals, each inside
//!   [0, 1]: the **Wilson score** interval ([`wilson`]) of the evaluation episodes pooled over
//!   seeds (the binomial noise of a few episodes; 0/10 has the upper bound 27.8%, where a
//!   Student-t interval over three seeds at 0% says [0, 0]), and the percentile bootstrap of
//!   the mean over seeds (the spread between seeds, which pooled episodes alone would hide).
//!   Wilson, not Clopper-Pearson: the exact interval is conservative (its 0/10 bound is
//!   30.8%), Wilson's coverage is close to the nominal 95% even at 10 episodes.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

pub use crate::metrics::{mean_ci95, CiMethod, Interval};

/// Bootstrap resamples used by the report (rliable's examples use 2000 to 50000).
pub const BOOTSTRAP_REPS: usize = 10_000;
/// The report's bootstrap seed: reports are reproducible bit for bit.
pub const BOOTSTRAP_SEED: u64 = 2021;

/// A point estimate with a percentile bootstrap interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BootstrapCi {
    /// The statistic on the data as measured (not the bootstrap mean).
    pub estimate: f64,
    pub lo: f64,
    pub hi: f64,
    pub reps: usize,
}

impl BootstrapCi {
    /// `estimate [lo, hi]`.
    pub fn format(&self, decimals: usize) -> String {
        format!(
            "{:.d$} [{:.d$}, {:.d$}]",
            self.estimate,
            self.lo,
            self.hi,
            d = decimals
        )
    }
}

/// scipy's `trim_mean`: drop ⌊cut·n⌋ values at each end of the sorted scores, average the rest.
pub fn trimmed_mean(scores: &[f64], cut: f64) -> Option<f64> {
    if scores.is_empty() || !(0.0..0.5).contains(&cut) {
        return None;
    }
    let mut s = scores.to_vec();
    s.sort_by(f64::total_cmp);
    let k = (cut * s.len() as f64).floor() as usize;
    let kept = &s[k..s.len() - k];
    Some(kept.iter().sum::<f64>() / kept.len() as f64)
}

/// Interquartile mean of pooled scores (rliable's `aggregate_iqm`; see module doc).
pub fn iqm(scores: &[f64]) -> Option<f64> {
    trimmed_mean(scores, 0.25)
}

/// Mean of all runs of all tasks pooled.
pub fn pooled_mean(tasks: &[Vec<f64>]) -> Option<f64> {
    let n: usize = tasks.iter().map(Vec::len).sum();
    (n > 0).then(|| tasks.iter().flatten().sum::<f64>() / n as f64)
}

/// IQM of all runs of all tasks pooled.
pub fn pooled_iqm(tasks: &[Vec<f64>]) -> Option<f64> {
    iqm(&tasks.concat())
}

/// The `q`-quantile (0..=1) of sorted values, linear between order statistics (numpy default).
pub fn quantile(sorted: &[f64], q: f64) -> Option<f64> {
    if sorted.is_empty() || !(0.0..=1.0).contains(&q) {
        return None;
    }
    let pos = q * (sorted.len() - 1) as f64;
    let (i, frac) = (pos.floor() as usize, pos.fract());
    let next = sorted.get(i + 1).copied().unwrap_or(sorted[i]);
    Some(sorted[i] + frac * (next - sorted[i]))
}

/// `reps` stratified resamples of `strata`: each stratum's values drawn with replacement, its
/// size kept. Calls `stat` on each resample and collects the (vector) results.
pub fn stratified_bootstrap<F>(
    strata: &[Vec<f64>],
    stat: F,
    reps: usize,
    seed: u64,
) -> Vec<Vec<f64>>
where
    F: Fn(&[Vec<f64>]) -> Vec<f64>,
{
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut sample: Vec<Vec<f64>> = strata.iter().map(|s| Vec::with_capacity(s.len())).collect();
    (0..reps)
        .map(|_| {
            for (out, stratum) in sample.iter_mut().zip(strata) {
                out.clear();
                out.extend((0..stratum.len()).map(|_| stratum[rng.gen_range(0..stratum.len())]));
            }
            stat(&sample)
        })
        .collect()
}

/// Percentile 95% intervals of a vector statistic, one per component.
fn percentile_cis(estimate: &[f64], draws: &[Vec<f64>]) -> Vec<BootstrapCi> {
    (0..estimate.len())
        .map(|j| {
            let mut xs: Vec<f64> = draws.iter().map(|d| d[j]).collect();
            xs.sort_by(f64::total_cmp);
            BootstrapCi {
                estimate: estimate[j],
                lo: quantile(&xs, 0.025).unwrap_or(f64::NAN),
                hi: quantile(&xs, 0.975).unwrap_or(f64::NAN),
                reps: xs.len(),
            }
        })
        .collect()
}

/// Stratified-bootstrap 95% percentile interval of a scalar statistic. `None` when a stratum is
/// empty or the statistic is undefined on the data.
pub fn bootstrap_ci<F>(strata: &[Vec<f64>], stat: F, reps: usize, seed: u64) -> Option<BootstrapCi>
where
    F: Fn(&[Vec<f64>]) -> Option<f64>,
{
    if strata.is_empty() || strata.iter().any(Vec::is_empty) || reps == 0 {
        return None;
    }
    let estimate = stat(strata)?;
    let draws = stratified_bootstrap(strata, |s| vec![stat(s).unwrap_or(f64::NAN)], reps, seed);
    percentile_cis(&[estimate], &draws).pop()
}

/// IQM of the pooled runs with its stratified-bootstrap CI.
pub fn iqm_ci(tasks: &[Vec<f64>], reps: usize, seed: u64) -> Option<BootstrapCi> {
    bootstrap_ci(tasks, pooled_iqm, reps, seed)
}

/// Mean of the pooled runs with its stratified-bootstrap CI.
pub fn mean_ci(tasks: &[Vec<f64>], reps: usize, seed: u64) -> Option<BootstrapCi> {
    bootstrap_ci(tasks, pooled_mean, reps, seed)
}

/// The normal quantile of a two-sided 95% interval.
pub const Z95: f64 = 1.959_963_984_540_054;

/// The Wilson score 95% interval of `successes` out of `trials` (fractions in [0, 1]); `None`
/// without trials. `successes` may be fractional (a mean rate times its trials).
pub fn wilson(successes: f64, trials: f64) -> Option<(f64, f64)> {
    if trials.is_nan() || trials <= 0.0 || !(0.0..=trials).contains(&successes) {
        return None;
    }
    let (p, n, z2) = (successes / trials, trials, Z95 * Z95);
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = Z95 * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / (1.0 + z2 / n);
    Some(((centre - half).max(0.0), (centre + half).min(1.0)))
}

/// The mean over seeds with its percentile bootstrap 95% interval (resampling the seeds,
/// [`BOOTSTRAP_REPS`] times with [`BOOTSTRAP_SEED`]: the same data give the same interval).
/// No interval with fewer than two seeds.
pub fn bootstrap_mean_ci(samples: &[f64]) -> Interval {
    let n = samples.len();
    let mean = if n == 0 {
        f64::NAN
    } else {
        samples.iter().sum::<f64>() / n as f64
    };
    let ci = (n >= 2)
        .then(|| mean_ci(&[samples.to_vec()], BOOTSTRAP_REPS, BOOTSTRAP_SEED))
        .flatten();
    Interval {
        mean,
        lo: ci.map(|c| c.lo.min(mean)),
        hi: ci.map(|c| c.hi.max(mean)),
        n,
        method: CiMethod::Bootstrap,
    }
}

/// A success rate over seeds (see the module doc): `rates[i]` is seed i's rate in [0, 1],
/// `episodes[i]` the evaluation episodes behind it where recorded (the trainers record them
/// with every evaluation). The Wilson part pools the episodes where every seed recorded them.
/// The result is the hull of the Wilson and bootstrap intervals, inside [0, 1]. Without
/// episode counts there is no Wilson part, and where the seeds also all agree (the bootstrap
/// collapses to one point) there is no interval: nothing then bounds the binomial noise, and
/// [0, 0] would claim a certainty the data do not have. (Counting each seed as one trial was
/// considered and left out: a seed's rate over many episodes is not one Bernoulli draw, and
/// the interval it gives is far too wide.)
pub fn success_rate_ci(rates: &[f64], episodes: &[Option<usize>]) -> Interval {
    let n = rates.len();
    let boot = bootstrap_mean_ci(rates);
    let pooled: Option<Vec<usize>> = episodes.iter().copied().collect();
    let wilson_ci = match pooled {
        Some(e) if e.len() == n && n > 0 && e.iter().all(|&k| k > 0) => wilson(
            rates.iter().zip(&e).map(|(r, &k)| r * k as f64).sum(),
            e.iter().sum::<usize>() as f64,
        ),
        _ => None,
    };
    let (lo, hi) = match (wilson_ci, boot.lo.zip(boot.hi)) {
        (Some((wl, wh)), Some((bl, bh))) => (Some(wl.min(bl)), Some(wh.max(bh))),
        (Some((wl, wh)), None) => (Some(wl), Some(wh)),
        (None, Some((bl, bh))) if bl < bh => (Some(bl), Some(bh)),
        (None, _) => (None, None),
    };
    let inside = |x: f64| x.clamp(0.0, 1.0);
    Interval {
        mean: boot.mean,
        lo: lo.map(|l| inside(l.min(boot.mean))),
        hi: hi.map(|h| inside(h.max(boot.mean))),
        n,
        method: CiMethod::WilsonBootstrap,
    }
}

/// `n` evenly spaced thresholds from `lo` to `hi` inclusive.
pub fn tau_grid(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    match n {
        0 => vec![],
        1 => vec![lo],
        _ => (0..n)
            .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
            .collect(),
    }
}

/// Fraction of all runs (tasks pooled) with score > τ, for each τ.
pub fn performance_profile(tasks: &[Vec<f64>], taus: &[f64]) -> Vec<f64> {
    let all = tasks.concat();
    taus.iter()
        .map(|&t| {
            if all.is_empty() {
                f64::NAN
            } else {
                all.iter().filter(|&&x| x > t).count() as f64 / all.len() as f64
            }
        })
        .collect()
}

/// The performance profile with a stratified-bootstrap band (one interval per τ).
pub fn performance_profile_ci(
    tasks: &[Vec<f64>],
    taus: &[f64],
    reps: usize,
    seed: u64,
) -> Option<Vec<BootstrapCi>> {
    if tasks.is_empty() || tasks.iter().any(Vec::is_empty) || reps == 0 {
        return None;
    }
    let estimate = performance_profile(tasks, taus);
    let draws = stratified_bootstrap(tasks, |s| performance_profile(s, taus), reps, seed);
    Some(percentile_cis(&estimate, &draws))
}

/// P(X > Y) of one task: the Mann-Whitney U of X over Y divided by |X|·|Y| (ties count ½).
pub fn task_improvement(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.is_empty() || y.is_empty() {
        return None;
    }
    let wins: f64 = x
        .iter()
        .flat_map(|a| {
            y.iter().map(move |b| match a.total_cmp(b) {
                std::cmp::Ordering::Greater => 1.0,
                std::cmp::Ordering::Equal => 0.5,
                std::cmp::Ordering::Less => 0.0,
            })
        })
        .sum();
    Some(wins / (x.len() * y.len()) as f64)
}

/// P(X > Y) averaged over tasks; `x[i]` and `y[i]` are the two methods' runs of task `i`.
pub fn probability_of_improvement(x: &[Vec<f64>], y: &[Vec<f64>]) -> Option<f64> {
    if x.is_empty() || x.len() != y.len() {
        return None;
    }
    let per_task: Option<Vec<f64>> = x
        .iter()
        .zip(y)
        .map(|(a, b)| task_improvement(a, b))
        .collect();
    let per_task = per_task?;
    Some(per_task.iter().sum::<f64>() / per_task.len() as f64)
}

/// P(X > Y) with a stratified-bootstrap CI: X's and Y's runs are resampled separately within
/// each task (rliable resamples both methods' runs independently).
pub fn probability_of_improvement_ci(
    x: &[Vec<f64>],
    y: &[Vec<f64>],
    reps: usize,
    seed: u64,
) -> Option<BootstrapCi> {
    if x.len() != y.len() {
        return None;
    }
    let n = x.len();
    let strata: Vec<Vec<f64>> = x.iter().chain(y).cloned().collect();
    bootstrap_ci(
        &strata,
        |s| probability_of_improvement(&s[..n], &s[n..]),
        reps,
        seed,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iqm_follows_scipy_trim_mean() {
        // n = 8: drop 2 at each end of 1..8, mean(3, 4, 5, 6) = 4.5; an outlier changes nothing.
        assert_eq!(iqm(&[8.0, 1.0, 2.0, 7.0, 3.0, 6.0, 4.0, 5.0]), Some(4.5));
        assert_eq!(iqm(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 100.0]), Some(4.5));
        // n = 5: floor(1.25) = 1 dropped at each end of 1, 2, 4, 5, 100 → (2 + 4 + 5) / 3.
        assert_eq!(iqm(&[5.0, 1.0, 4.0, 2.0, 100.0]), Some(11.0 / 3.0));
        // n = 10 (0..9): floor(2.5) = 2 → mean(2..=7) = 4.5.
        let ten: Vec<f64> = (0..10).map(f64::from).collect();
        assert_eq!(iqm(&ten), Some(4.5));
        // n = 3: floor(0.75) = 0, nothing dropped (no fractional weighting): (1 + 2 + 30) / 3.
        assert_eq!(iqm(&[1.0, 2.0, 30.0]), Some(11.0));
        assert_eq!(iqm(&[]), None);
        // Pooled over tasks: 1..8 split across two tasks gives the same 4.5.
        let tasks = vec![vec![1.0, 8.0, 3.0], vec![2.0, 7.0, 4.0, 6.0, 5.0]];
        assert_eq!(pooled_iqm(&tasks), Some(4.5));
        assert_eq!(pooled_mean(&tasks), Some(4.5));
    }

    #[test]
    fn quantile_interpolates_like_numpy() {
        let s = [1.0, 2.0, 3.0, 4.0];
        // Position (n-1)q: 0.75 → 1.75; 2.925 → 3.925; the ends are the extremes.
        assert_eq!(quantile(&s, 0.25), Some(1.75));
        assert!((quantile(&s, 0.975).unwrap() - 3.925).abs() < 1e-12);
        assert_eq!(quantile(&s, 0.0), Some(1.0));
        assert_eq!(quantile(&s, 1.0), Some(4.0));
        assert_eq!(quantile(&[], 0.5), None);
    }

    #[test]
    fn bootstrap_is_stratified_and_seeded() {
        // Task A all 0, task B all 1, three runs each: every stratified resample keeps three
        // of each, so the pooled mean is exactly 0.5 every time (unstratified, it would vary).
        let tasks = vec![vec![0.0; 3], vec![1.0; 3]];
        let ci = mean_ci(&tasks, 500, 1).unwrap();
        assert_eq!((ci.estimate, ci.lo, ci.hi, ci.reps), (0.5, 0.5, 0.5, 500));
        // One task {0, 1}: a resample's mean is 0, 0.5 or 1 with probability 1/4, 1/2, 1/4,
        // so the 2.5th percentile is 0, the 97.5th is 1, and about half the draws are 0.5.
        let one = vec![vec![0.0, 1.0]];
        let draws = stratified_bootstrap(&one, |s| vec![pooled_mean(s).unwrap()], 4000, 7);
        let half = draws.iter().filter(|d| d[0] == 0.5).count() as f64 / 4000.0;
        assert!((half - 0.5).abs() < 0.05, "{half}");
        let ci = mean_ci(&one, 4000, 7).unwrap();
        assert_eq!((ci.estimate, ci.lo, ci.hi), (0.5, 0.0, 1.0));
        // Same seed, same interval; an empty task is refused.
        let data = vec![vec![0.1, 0.5, 0.9, 0.3], vec![0.2, 0.8]];
        assert_eq!(iqm_ci(&data, 300, 3), iqm_ci(&data, 300, 3));
        let ci = iqm_ci(&data, 300, 3).unwrap();
        assert!(ci.lo <= ci.estimate && ci.estimate <= ci.hi, "{ci:?}");
        assert!(ci.lo < ci.hi, "{ci:?}");
        assert_eq!(iqm_ci(&[vec![1.0], vec![]], 100, 0), None);
    }

    #[test]
    fn performance_profile_counts_runs_above_tau() {
        // Pooled runs 0.2, 0.6, 1.0, 0.0, 0.5: > 0 → 4/5; > 0.5 → 2/5 (0.5 is not above 0.5);
        // > 1 → 0.
        let tasks = vec![vec![0.2, 0.6, 1.0], vec![0.0, 0.5]];
        assert_eq!(
            performance_profile(&tasks, &[0.0, 0.5, 1.0]),
            vec![0.8, 0.4, 0.0]
        );
        assert_eq!(tau_grid(0.0, 1.0, 5), vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        let band = performance_profile_ci(&tasks, &[0.0, 0.5, 1.0], 200, 5).unwrap();
        assert_eq!(band.len(), 3);
        assert_eq!(band[1].estimate, 0.4);
        // Nothing is above 1.0 in any resample.
        assert_eq!((band[2].lo, band[2].hi), (0.0, 0.0));
        assert!(band
            .iter()
            .all(|b| b.lo <= b.estimate && b.estimate <= b.hi));
    }

    #[test]
    fn probability_of_improvement_counts_pairs_with_half_ties() {
        // Task 1: X = {3, 5}, Y = {1, 5}: pairs (3,1)=1, (3,5)=0, (5,1)=1, (5,5)=½ → 2.5/4.
        // Task 2: X = {0}, Y = {1, 2}: 0/2. Average over tasks: (0.625 + 0) / 2 = 0.3125.
        let x = vec![vec![3.0, 5.0], vec![0.0]];
        let y = vec![vec![1.0, 5.0], vec![1.0, 2.0]];
        assert_eq!(task_improvement(&x[0], &y[0]), Some(0.625));
        assert_eq!(probability_of_improvement(&x, &y), Some(0.3125));
        // P(X > Y) + P(Y > X) = 1.
        assert_eq!(probability_of_improvement(&y, &x), Some(0.6875));
        assert_eq!(probability_of_improvement(&x, &y[..1]), None);
        // X beats Y in every pair of every task: every resample says 1.
        let ci =
            probability_of_improvement_ci(&[vec![2.0, 3.0]], &[vec![0.0, 1.0]], 300, 9).unwrap();
        assert_eq!((ci.estimate, ci.lo, ci.hi), (1.0, 1.0, 1.0));
        let ci = probability_of_improvement_ci(&x, &y, 1000, 9).unwrap();
        assert!(ci.lo < 0.3125 && 0.3125 < ci.hi, "{ci:?}");
    }

    #[test]
    fn wilson_matches_hand_computed_bounds() {
        // 0/10: the upper bound is z²/(n + z²) = 3.841459 / 13.841459 = 0.277533.
        let (lo, hi) = wilson(0.0, 10.0).unwrap();
        assert_eq!(lo, 0.0);
        assert!((hi - 0.277_533).abs() < 1e-6, "{hi}");
        // 5/10: centre 0.5, half = z·sqrt(0.025 + z²/400)/(1 + z²/10) = 0.2634 → [0.2366, 0.7634].
        let (lo, hi) = wilson(5.0, 10.0).unwrap();
        assert!(
            (lo - 0.236_593).abs() < 1e-6 && (hi - 0.763_407).abs() < 1e-6,
            "{lo} {hi}"
        );
        // 10/10 mirrors 0/10.
        let (lo, hi) = wilson(10.0, 10.0).unwrap();
        assert!(
            (lo - 0.722_467).abs() < 1e-6 && (hi - 1.0).abs() < 1e-12,
            "{lo} {hi}"
        );
        assert_eq!(wilson(0.0, 0.0), None);
        assert_eq!(wilson(11.0, 10.0), None);
    }

    #[test]
    fn success_rate_intervals_stay_inside_0_and_1() {
        // Three seeds at 0% with 10 episodes each: 0/30 pooled, upper 3.8415/33.8415 = 0.1135;
        // a Student-t interval says [0, 0].
        let ci = success_rate_ci(&[0.0; 3], &[Some(10); 3]);
        assert_eq!((ci.mean, ci.lo), (0.0, Some(0.0)));
        assert!((ci.hi.unwrap() - 0.113_514).abs() < 1e-6, "{ci:?}");
        assert_eq!(mean_ci95(&[0.0; 3]).hi, Some(0.0));
        // One seed at 0/10 has its Wilson interval, the 27.8% of above.
        let one = success_rate_ci(&[0.0], &[Some(10)]);
        assert!((one.hi.unwrap() - 0.277_533).abs() < 1e-6, "{one:?}");
        // The door teachers' spread (Student t: [-1.3, 74.6] in percent) stays inside [0, 1].
        let rates = [0.0, 0.2, 0.9];
        let t = mean_ci95(&rates);
        assert!(t.lo.unwrap() < 0.0, "{t:?}");
        let ci = success_rate_ci(&rates, &[Some(20); 3]);
        let (lo, hi) = (ci.lo.unwrap(), ci.hi.unwrap());
        assert!(
            (0.0..=ci.mean).contains(&lo) && (ci.mean..=1.0).contains(&hi),
            "{ci:?}"
        );
        // Seeds that differ widely: the bootstrap part (between seeds) is wider than 60
        // pooled episodes' Wilson interval, and the hull keeps it.
        let (wl, wh) = wilson(0.0 * 20.0 + 0.2 * 20.0 + 0.9 * 20.0, 60.0).unwrap();
        assert!(lo < wl && hi > wh, "{ci:?} vs Wilson [{wl}, {wh}]");
        // Without every episode count: the seeds' bootstrap alone, and no interval where it
        // collapses (three seeds at 0% do not bound the rate at 0).
        let ci = success_rate_ci(&[0.0; 3], &[None, Some(10), None]);
        assert_eq!((ci.mean, ci.lo, ci.hi), (0.0, None, None));
        let ci = success_rate_ci(&[0.9, 0.91, 0.92], &[None; 3]);
        let (lo, hi) = (ci.lo.unwrap(), ci.hi.unwrap());
        assert!(
            (0.9..0.91).contains(&lo) && (0.91..0.921).contains(&hi),
            "{ci:?}"
        );
        assert_eq!(success_rate_ci(&[0.5], &[None]).hi, None);
        assert_eq!(ci.method, CiMethod::WilsonBootstrap);
    }

    #[test]
    fn time_intervals_never_go_below_zero() {
        // 20, 40, 900 s: Student t reaches far below 0; the bootstrap stays within the seeds.
        let times = [20.0, 40.0, 900.0];
        assert!(mean_ci95(&times).lo.unwrap() < 0.0);
        let ci = bootstrap_mean_ci(&times);
        let (lo, hi) = (ci.lo.unwrap(), ci.hi.unwrap());
        assert!(
            lo >= 20.0 && hi <= 900.0 && lo < ci.mean && ci.mean < hi,
            "{ci:?}"
        );
        assert_eq!(ci.method, CiMethod::Bootstrap);
        // Seeded: the same seeds give the same interval; one seed has none.
        assert_eq!(bootstrap_mean_ci(&times), ci);
        assert_eq!(bootstrap_mean_ci(&[5.0]).lo, None);
    }
}
