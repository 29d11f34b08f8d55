//! Sweeps: Monte Carlo studies of a world over a grid of key values and seeds, run on this
//! machine's cores ([`local`]) or as a Slurm job array ([`slurm`]), their runs appended to shard
//! files ([`record`]) and merged into one table with the claims checked ([`collect`]).

pub mod collect;
pub mod local;
pub mod plan;
pub mod record;
pub mod slurm;
