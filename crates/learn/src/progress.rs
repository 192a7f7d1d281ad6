//! Progress output of a run: a bar on a terminal. (Minimal; see the logging issue.)

/// One snapshot of a run for the progress output.
pub struct ProgressLine {
    pub env_steps: u64,
    pub updates: u64,
    pub wall_s: f64,
    pub train_return: Option<f64>,
    pub eval_return: Option<f64>,
    pub eval_success: Option<f64>,
    pub losses: Vec<(&'static str, f64)>,
}

pub struct ProgressReporter {
    bar: indicatif::ProgressBar,
}

impl ProgressReporter {
    pub fn new(enabled: bool, total_env_steps: u64, at_env_steps: u64, _log_every: u64) -> Self {
        let bar = if enabled {
            let bar = indicatif::ProgressBar::new(total_env_steps);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:30}] {human_pos}/{human_len} env steps ({per_sec}, ETA {eta}) {msg}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            bar.set_position(at_env_steps);
            bar.reset_eta();
            bar
        } else {
            indicatif::ProgressBar::hidden()
        };
        Self { bar }
    }

    pub fn update(&mut self, line: &ProgressLine) {
        self.bar.set_position(line.env_steps);
        if let Some(e) = line.eval_return {
            self.bar.set_message(format!("eval return {e:.1}"));
        }
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
