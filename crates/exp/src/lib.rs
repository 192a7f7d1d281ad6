//! Experiments: benchmark presets, multi-seed comparisons, the paper's metrics, plots and
//! reports.

pub mod compare;
pub mod cpu_presets;
pub mod launch;
pub mod metrics;
pub mod paper;
pub mod plots;
pub mod presets;
pub mod report;
pub mod runs;
pub mod stats;
