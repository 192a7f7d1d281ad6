//! Adroit hand tasks (Gymnasium-Robotics `-v1`), step-for-step equal to the reference.

use crate::registry::TaskEntry;

/// The tasks of this suite.
pub fn tasks() -> Vec<TaskEntry> {
    Vec::new()
}
