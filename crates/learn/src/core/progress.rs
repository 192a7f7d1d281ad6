//! Progress output of a training run, for a person at a terminal and for log files alike.
//!
//! On a terminal (stderr is a tty) an indicatif bar shows the env steps, the ETA, the rounded
//! env steps per second and the last train and eval return. Anywhere else (Slurm logs,
//! `compare`'s per-run logs, a pipe) a bar is unreadable, so one plain line is written every
//! `log_every` env steps instead, in `key=value` form that grep and awk take apart:
//!
//! ```text
//! env_steps=1200/5000 steps/s=850 updates/s=212.5 train_return=-3.1 eval_return=12.0 eval_success=0.40 critic_loss=0.0213 alpha=0.1000
//! ```
//!
//! Rates are measured between two printed lines from the lines' own `env_steps`, `updates`
//! and `wall_s`, so they are the current speed, whatever origin the caller's clock has.

use std::io::{IsTerminal, Write};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// What the run loop knows after one iteration.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ProgressLine {
    /// Env steps so far (the run's total, resumed part included).
    pub env_steps: u64,
    /// Gradient updates so far (any monotonic count; only its differences are shown).
    pub updates: u64,
    /// Wall-clock seconds (any origin; only differences are shown).
    pub wall_s: f64,
    /// Mean return of the training episodes that ended in this iteration, if any did.
    pub train_return: Option<f64>,
    /// The latest evaluation's mean return, if one ran in this iteration.
    pub eval_return: Option<f64>,
    /// The latest evaluation's success rate in [0, 1], for tasks that report success.
    pub eval_success: Option<f64>,
    /// The latest losses (and other scalars such as `alpha`), by name.
    pub losses: Vec<(&'static str, f64)>,
}

enum Output {
    Off,
    Bar(ProgressBar),
    Plain {
        out: Box<dyn Write + Send>,
        log_every: u64,
        next_at: u64,
    },
}

/// Env steps, updates and wall seconds at one point, for rates.
#[derive(Clone, Copy)]
struct Mark {
    env_steps: u64,
    updates: u64,
    wall_s: f64,
}

impl Mark {
    fn of(line: &ProgressLine) -> Self {
        Self {
            env_steps: line.env_steps,
            updates: line.updates,
            wall_s: line.wall_s,
        }
    }

    /// (env steps/s, updates/s) from `self` to `now`; `None` over an empty interval.
    fn rates(self, now: Mark) -> Option<(f64, f64)> {
        let dt = now.wall_s - self.wall_s;
        (dt > 0.0).then(|| {
            (
                now.env_steps.saturating_sub(self.env_steps) as f64 / dt,
                now.updates.saturating_sub(self.updates) as f64 / dt,
            )
        })
    }
}

/// Shows a run's progress; the run loop calls [`ProgressReporter::update`] after every
/// iteration and [`ProgressReporter::finish`] at the end.
pub struct ProgressReporter {
    output: Output,
    total: u64,
    /// Where the rates of the next line start (the previous printed line, or the first update).
    since: Option<Mark>,
    /// The last known returns: an iteration where no episode ended keeps showing the previous.
    train_return: Option<f64>,
    eval_return: Option<f64>,
    eval_success: Option<f64>,
}

impl ProgressReporter {
    /// A bar on a terminal, plain lines on stderr otherwise, nothing if `!enabled`.
    /// `at_env_steps` is where a resumed run starts; `log_every` is the plain lines' spacing
    /// in env steps (0: one line every iteration).
    pub fn new(enabled: bool, total_env_steps: u64, at_env_steps: u64, log_every: u64) -> Self {
        if !enabled {
            return Self::with_output(Output::Off, total_env_steps);
        }
        if std::io::stderr().is_terminal() {
            let bar = bar(total_env_steps, at_env_steps, ProgressDrawTarget::stderr());
            return Self::with_output(Output::Bar(bar), total_env_steps);
        }
        Self::plain(
            total_env_steps,
            at_env_steps,
            log_every,
            Box::new(std::io::stderr()),
        )
    }

    /// Plain lines to `out` every `log_every` env steps (what [`ProgressReporter::new`] writes
    /// to stderr when it is not a terminal).
    pub fn plain(
        total_env_steps: u64,
        at_env_steps: u64,
        log_every: u64,
        out: Box<dyn Write + Send>,
    ) -> Self {
        let log_every = log_every.max(1);
        let output = Output::Plain {
            out,
            log_every,
            next_at: next_multiple(at_env_steps, log_every),
        };
        Self::with_output(output, total_env_steps)
    }

    fn with_output(output: Output, total: u64) -> Self {
        Self {
            output,
            total,
            since: None,
            train_return: None,
            eval_return: None,
            eval_success: None,
        }
    }

    /// Records one iteration: moves the bar, or writes a line if a `log_every` boundary was
    /// crossed. A failed write (stderr closed) is not a reason to stop training: it is dropped.
    pub fn update(&mut self, line: &ProgressLine) {
        self.train_return = line.train_return.or(self.train_return);
        if line.eval_return.is_some() {
            self.eval_return = line.eval_return;
            self.eval_success = line.eval_success;
        }
        let now = Mark::of(line);
        let since = *self.since.get_or_insert(now);
        match &mut self.output {
            Output::Off => {}
            Output::Bar(bar) => {
                bar.set_position(line.env_steps);
                let rate = since
                    .rates(now)
                    .map_or("-".into(), |(steps, _)| format!("{steps:.0}"));
                bar.set_message(format!(
                    "{rate} steps/s  train {}  eval {}",
                    opt(self.train_return, 1),
                    opt(self.eval_return, 1)
                ));
            }
            Output::Plain {
                out,
                log_every,
                next_at,
            } => {
                if line.env_steps < *next_at {
                    return;
                }
                *next_at = next_multiple(line.env_steps, *log_every);
                let text = plain_line(
                    line,
                    self.total,
                    since.rates(now),
                    (self.train_return, self.eval_return, self.eval_success),
                );
                let _ = writeln!(out, "{text}").and_then(|()| out.flush());
                self.since = Some(now);
            }
        }
    }

    /// Ends the bar (left on screen with its last state); plain lines need no ending.
    pub fn finish(&self) {
        if let Output::Bar(bar) = &self.output {
            bar.finish();
        }
    }
}

fn bar(total: u64, at: u64, target: ProgressDrawTarget) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(total), target).with_position(at);
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30.cyan/blue} {human_pos}/{human_len} env steps  ETA {eta}  {msg}",
        )
        .expect("the template is valid")
        .progress_chars("=> "),
    );
    // The resumed steps were not made now: they must not shorten the ETA.
    bar.reset_eta();
    bar
}

/// The smallest multiple of `every` above `x`.
fn next_multiple(x: u64, every: u64) -> u64 {
    (x / every + 1) * every
}

fn opt(v: Option<f64>, decimals: usize) -> String {
    v.map_or("-".into(), |v| format!("{v:.decimals$}"))
}

/// Four decimals, or scientific notation where that would print a small value as zero.
fn scalar(v: f64) -> String {
    if v == 0.0 || v.abs() >= 1e-3 && v.abs() < 1e6 {
        format!("{v:.4}")
    } else {
        format!("{v:.3e}")
    }
}

fn plain_line(
    line: &ProgressLine,
    total: u64,
    rates: Option<(f64, f64)>,
    (train, eval, success): (Option<f64>, Option<f64>, Option<f64>),
) -> String {
    let (steps_s, updates_s) = rates.map_or(("-".into(), "-".into()), |(s, u)| {
        (format!("{s:.0}"), format!("{u:.1}"))
    });
    let mut text = format!(
        "env_steps={}/{total} steps/s={steps_s} updates/s={updates_s} train_return={} eval_return={}",
        line.env_steps,
        opt(train, 1),
        opt(eval, 1)
    );
    if let Some(s) = success {
        text.push_str(&format!(" eval_success={s:.2}"));
    }
    for (name, v) in &line.losses {
        text.push_str(&format!(" {name}={}", scalar(*v)));
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};

    /// A writer the test can read back.
    #[derive(Clone, Default)]
    struct Shared(Arc<Mutex<Vec<u8>>>);

    impl Write for Shared {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().write(buf)
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    impl Shared {
        fn lines(&self) -> Vec<String> {
            String::from_utf8(self.0.lock().unwrap().clone())
                .unwrap()
                .lines()
                .map(str::to_string)
                .collect()
        }
    }

    /// An iteration of 64 env steps and 16 updates every 0.5 s.
    fn iteration(i: u64) -> ProgressLine {
        ProgressLine {
            env_steps: 64 * i,
            updates: 16 * i,
            wall_s: 0.5 * i as f64,
            train_return: i.is_multiple_of(3).then_some(i as f64),
            eval_return: (i == 8).then_some(250.0),
            eval_success: (i == 8).then_some(0.5),
            losses: vec![("critic_loss", 0.25 / i as f64), ("alpha", 2e-5)],
        }
    }

    #[test]
    fn plain_lines_come_every_log_every_env_steps() {
        let out = Shared::default();
        let mut p = ProgressReporter::plain(1280, 0, 200, Box::new(out.clone()));
        for i in 1..=20 {
            p.update(&iteration(i));
        }
        p.finish();
        let steps: Vec<String> = out
            .lines()
            .iter()
            .map(|l| l.split_whitespace().next().unwrap().to_string())
            .collect();
        // Boundaries 200, 400, ... are crossed at 256, 448, 640, 832, 1024, 1216.
        let expected: Vec<String> = [256, 448, 640, 832, 1024, 1216]
            .iter()
            .map(|s| format!("env_steps={s}/1280"))
            .collect();
        assert_eq!(steps, expected);
    }

    #[test]
    fn plain_lines_carry_rates_returns_and_losses() {
        let out = Shared::default();
        let mut p = ProgressReporter::plain(1280, 0, 200, Box::new(out.clone()));
        for i in 1..=10 {
            p.update(&iteration(i));
        }
        let lines = out.lines();
        // First line at i = 4: rates since the first iteration (192 steps, 48 updates in 1.5 s);
        // the train return of i = 3 carries over; no eval yet.
        assert_eq!(
            lines[0],
            "env_steps=256/1280 steps/s=128 updates/s=32.0 train_return=3.0 eval_return=- \
             critic_loss=0.0625 alpha=2.000e-5"
        );
        // i = 7 then i = 10: the eval of i = 8 stays until the next one.
        assert_eq!(
            lines[2],
            "env_steps=640/1280 steps/s=128 updates/s=32.0 train_return=9.0 eval_return=250.0 \
             eval_success=0.50 critic_loss=0.0250 alpha=2.000e-5"
        );
        assert_eq!(lines.len(), 3);
    }

    #[test]
    fn a_resumed_run_prints_from_the_next_boundary_and_log_every_zero_prints_each_time() {
        let out = Shared::default();
        let mut p = ProgressReporter::plain(10_000, 5_000, 1_000, Box::new(out.clone()));
        for s in [5_500, 5_999, 6_000, 6_400, 7_100] {
            p.update(&ProgressLine {
                env_steps: s,
                wall_s: s as f64 / 100.0,
                ..ProgressLine::default()
            });
        }
        let lines = out.lines();
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert!(lines[0].starts_with("env_steps=6000/10000 steps/s=100 "));
        assert!(lines[1].starts_with("env_steps=7100/10000 steps/s=100 "));

        let out = Shared::default();
        let mut p = ProgressReporter::plain(100, 0, 0, Box::new(out.clone()));
        for i in 1..=3 {
            p.update(&iteration(i));
        }
        assert_eq!(out.lines().len(), 3);
        // The first iteration has no interval to measure a rate over.
        assert!(out.lines()[0].starts_with("env_steps=64/100 steps/s=- updates/s=- "));
    }

    #[test]
    fn the_bar_shows_position_rounded_rate_and_last_returns() {
        let output = Output::Bar(bar(1280, 0, ProgressDrawTarget::hidden()));
        let mut p = ProgressReporter::with_output(output, 1280);
        for i in 1..=9 {
            p.update(&iteration(i));
        }
        let Output::Bar(b) = &p.output else {
            unreachable!()
        };
        assert_eq!(b.position(), 576);
        // 512 env steps in 4 s since the first iteration; the return of i = 9, the eval of i = 8.
        assert_eq!(b.message(), "128 steps/s  train 9.0  eval 250.0");
        p.finish();
        assert!(b.is_finished());
    }

    #[test]
    fn a_disabled_reporter_writes_nothing() {
        let mut p = ProgressReporter::new(false, 100, 0, 1);
        p.update(&iteration(1));
        p.finish();
        assert!(matches!(p.output, Output::Off));
    }
}
