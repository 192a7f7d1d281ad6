//! MuJoCo ports of ManiSkill2 tasks (contact dynamics differ from PhysX).

use crate::registry::TaskEntry;

/// The tasks of this suite.
pub fn tasks() -> Vec<TaskEntry> {
    Vec::new()
}
