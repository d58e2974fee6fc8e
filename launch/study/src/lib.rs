//! The study: the experiments' grids of runs, sweeps that resume and shard, and Slurm job arrays.

pub mod experiment;
pub mod grid;
pub mod runconfig;
pub mod slurm;
#[cfg(feature = "sweep")]
pub mod sweep;
