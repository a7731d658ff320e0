//! The commands of `adaptid`, one module each: their arguments, their
//! runs and their reports.

pub mod identify;
pub mod montecarlo;
pub mod paper;
pub mod shard;
pub mod simulate;
pub mod slurm;
pub mod validate;
