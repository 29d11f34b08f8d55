//! The set-up the Ch. 7 figures share: the formation, the 20 x 20 m grids, a map of one
//! triad with fresh Monte Carlo draws per point (as the thesis drew them), and the map
//! CSV.

use localization::solvability::{GridAxis, MapGrid, Method, NoiseParams, TriadUncertainty, solvability};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rayon::prelude::*;

use super::error::FiguresError;
use super::style::csv_number;

/// The thesis' triangular formation centred at the origin (Fig. 7.5-7.11: "a OWMR
/// formation centered at the origin"): equilateral, side 3.0 m, robot 3 on +y, the base
/// plane at z = 0. The thesis gives no coordinates (its figures are lost); these are the
/// solvability benches' (`localization/benches/solvability.rs`).
pub const EQUILATERAL_M: [[f64; 3]; 3] = [
    [-1.4982, -0.8650, 0.0],
    [1.4982, -0.8650, 0.0],
    [0.0, 1.7300, 0.0],
];

/// The formation as points.
pub fn equilateral() -> [Vector3<f64>; 3] {
    EQUILATERAL_M.map(|p| Vector3::new(p[0], p[1], p[2]))
}

/// The thesis' area, 20 x 20 m centred at the origin (Sec. 7.1, line 1271), at the
/// heights `z_m`, `n` x `n` points.
pub fn area_grid(n: usize, z_m: &[f64]) -> MapGrid {
    let step = 20.0 / (n.max(2) - 1) as f64;
    MapGrid {
        // A millionth of a step beyond the end, so that rounding keeps the last column.
        x: GridAxis::new(-10.0, 10.0 + 1e-6 * step, step),
        y: GridAxis::new(-10.0, 10.0 + 1e-6 * step, step),
        z_m: z_m.to_vec(),
    }
}

/// The SM of one triad at each point with fresh draws per point for the Monte Carlo
/// methods (the thesis' Eq. 7.2: `n_iter` new draws at every `p_u`), point `i` seeded
/// with `seed + i` so that the map does not depend on the thread count. The analytic
/// methods ignore `samples`.
pub fn per_point_map(
    triad: &TriadUncertainty,
    points: &[Vector3<f64>],
    method: Method,
    samples: usize,
    seed: u64,
) -> Result<Vec<f64>, FiguresError> {
    points
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed.wrapping_add(i as u64));
            Ok(solvability(triad, p, method, samples, &mut rng)?)
        })
        .collect()
}

/// The equilateral triad with `noise`.
pub fn equilateral_triad(noise: &NoiseParams) -> Result<TriadUncertainty, FiguresError> {
    Ok(TriadUncertainty::isotropic(equilateral(), noise)?)
}

/// Fraction of `sm` at or above `threshold` (0 for none).
pub fn share_at_least(sm: &[f64], threshold: f64) -> f64 {
    if sm.is_empty() {
        return 0.0;
    }
    sm.iter().filter(|&&v| v >= threshold).count() as f64 / sm.len() as f64
}

/// The mean of `v` (0 for none).
pub fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// The CSV of maps over the same points: `x,y,z` then one column per map.
pub fn maps_csv(points: &[Vector3<f64>], names: &[&str], maps: &[&[f64]]) -> String {
    let mut s = format!("x_m,y_m,z_m,{}\n", names.join(","));
    for (i, p) in points.iter().enumerate() {
        s.push_str(&format!(
            "{},{},{}",
            csv_number(p.x),
            csv_number(p.y),
            csv_number(p.z)
        ));
        for m in maps {
            s.push(',');
            s.push_str(&csv_number(m.get(i).copied().unwrap_or(f64::NAN)));
        }
        s.push('\n');
    }
    s
}

/// The x and y cell centres of the first slice of `grid`.
pub fn axes(grid: &MapGrid) -> Result<(Vec<f64>, Vec<f64>), FiguresError> {
    Ok((grid.x.values()?, grid.y.values()?))
}

/// Stations as (x, y) for [`super::plot::Heatmap`].
pub fn planar(stations: &[Vector3<f64>]) -> Vec<(f64, f64)> {
    stations.iter().map(|p| (p.x, p.y)).collect()
}
