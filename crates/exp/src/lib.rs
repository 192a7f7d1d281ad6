//! Experiments: benchmark presets (and, later, multi-seed comparisons and reports).

pub mod presets;
