//! Monte Carlo sweeps: many runs of one world over a grid of parameter values and seeds.

pub mod collect;
