//! Where `s2v compare`'s runs execute: as child processes here (`--launcher local`, run by
//! [`crate::compare::execute`]) or as Slurm job arrays (`--launcher slurm`). This file holds
//! what both need to show and decide without running anything — seed lists, the state of a
//! run directory, the dry-run plan, `--status` — and the Slurm side: the `[slurm]` options,
//! the `sbatch` scripts (one array per method and stage, DAgger after its own teacher by
//! `aftercorr`), the record of what was submitted, and `squeue`/`sacct` queries.
//!
//! Slurm is used, not re-implemented: every run is one array task whose command is
//! `s2v slurm-job --jobs FILE --index N` (it resumes a run with a checkpoint, skips a finished
//! one and writes `done.json` when the trainer succeeds), and a rerun of `compare` asks
//! `squeue` what is still queued and submits only the rest.
//!
//! The parts: [`plan`] (seeds, run-dir state, the local plan), [`queue`] (Slurm options, the jobs
//! file, `squeue`/`sacct`), [`scripts`] (array plan, `sbatch` scripts, submission records) and
//! [`status`] (`--status`).

mod plan;
mod queue;
mod scripts;
mod status;
#[cfg(test)]
mod tests;

pub use plan::*;
pub use queue::*;
pub use scripts::*;
pub use status::*;
