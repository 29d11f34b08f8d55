//! Monte Carlo sweeps of many simulation runs, sharded over processes or a Slurm cluster.
pub mod slurm;
