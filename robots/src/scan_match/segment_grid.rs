//! Uniform grid over the wall segments that hands a point the few segments that can lie within the
//! association gate of it, so the nearest-segment search of the scan matcher skips the rest.
//!
//! The grid is conservative: for a point and a gate up to one of its reach levels, the list holds
//! every segment whose point-to-segment distance, as the matcher computes it in floating point,
//! can be below the gate, in ascending segment index. Segments farther than the gate never win the
//! matcher's nearest search, so searching only this list in that order picks the same segment, with
//! the same ties, as searching all of them.

use nalgebra::Vector2;

/// Most cells per reach level; larger maps get coarser cells.
const MAX_CELLS: f64 = 65_536.0;
/// Most reach levels between the final and the initial gate.
const MAX_LEVELS: usize = 12;

/// Segments registered per cell, for one reach \[m\]: cell `c` holds `ids[ranges[c].0..ranges[c].1]`.
#[derive(Debug, Clone)]
struct Level {
    /// The largest gate this level answers for \[m\].
    reach_m: f64,
    ranges: Vec<(u32, u32)>,
    ids: Vec<u32>,
}

/// The grid: cells of `cell_m` from `min_corner`, one segment list per cell and reach level.
#[derive(Debug, Clone)]
pub(super) struct SegmentGrid {
    /// World position of the low corner of cell (0, 0) \[m\].
    min_corner: Vector2<f64>,
    /// Side of a cell \[m\].
    cell_m: f64,
    nx: usize,
    ny: usize,
    /// Ascending in `reach_m`; empty when the map's extent is not finite (then every query gets
    /// `all`).
    levels: Vec<Level>,
    /// Every segment index, ascending: the answer for a gate above the largest level.
    all: Vec<u32>,
}

impl SegmentGrid {
    /// Registers the segments `(start, end)` for gates from `final_gate_m` up to `initial_gate_m`
    /// (both > 0, `final_gate_m <= initial_gate_m`): levels a factor of about 1.5 apart.
    pub(super) fn new(
        segments: &[(Vector2<f64>, Vector2<f64>)],
        final_gate_m: f64,
        initial_gate_m: f64,
    ) -> Self {
        let all = (0..segments.len())
            .filter_map(|i| u32::try_from(i).ok())
            .collect();
        let mut grid = Self {
            min_corner: Vector2::zeros(),
            cell_m: 1.0,
            nx: 0,
            ny: 0,
            levels: Vec::new(),
            all,
        };
        let (mut lo, mut hi) = (Vector2::repeat(f64::INFINITY), Vector2::repeat(f64::NEG_INFINITY));
        let mut longest_m: f64 = 0.0;
        for (a, b) in segments {
            lo = lo.inf(a).inf(b);
            hi = hi.sup(a).sup(b);
            longest_m = longest_m.max((b - a).norm());
        }
        let scale = lo.abs().max().max(hi.abs().max()) + longest_m + initial_gate_m;
        // Covers the floating-point error of the matcher's distances and of the cell lookup, which
        // are a few ulps of the coordinates; far more than that, and far less than a cell.
        let margin_m = 1e-9 * (1.0 + scale);
        let reach_max_m = initial_gate_m + 2.0 * margin_m;
        let min_corner = lo - Vector2::repeat(reach_max_m);
        let extent = hi - lo + Vector2::repeat(2.0 * reach_max_m);
        let mut cell_m = (2.0 * final_gate_m).min(initial_gate_m);
        if !(segments.len() < u32::MAX as usize
            && scale.is_finite()
            && extent.iter().all(|v| v.is_finite())
            && cell_m > 0.0)
        {
            return grid;
        }
        while ((extent.x / cell_m).floor() + 1.0) * ((extent.y / cell_m).floor() + 1.0) > MAX_CELLS {
            cell_m *= 1.5;
        }
        grid.min_corner = min_corner;
        grid.cell_m = cell_m;
        grid.nx = (extent.x / cell_m).floor() as usize + 1;
        grid.ny = (extent.y / cell_m).floor() as usize + 1;

        let ratio = initial_gate_m / final_gate_m;
        let factor = 1.5f64.max(ratio.powf(1.0 / MAX_LEVELS as f64));
        let mut reaches = Vec::new();
        let mut reach = final_gate_m;
        while reach < initial_gate_m && reaches.len() < MAX_LEVELS {
            reaches.push(reach);
            reach *= factor;
        }
        reaches.push(initial_gate_m);
        grid.levels = reaches
            .into_iter()
            .map(|reach_m| grid.level(segments, reach_m, margin_m))
            .collect();
        grid
    }

    /// The lists of one level: each segment in every cell a point within `reach_m + margin_m` of it
    /// can fall in.
    fn level(&self, segments: &[(Vector2<f64>, Vector2<f64>)], reach_m: f64, margin_m: f64) -> Level {
        let cells = self.nx * self.ny;
        let mut per_cell: Vec<Vec<u32>> = vec![Vec::new(); cells];
        for (id, (a, b)) in self.all.iter().zip(segments) {
            self.for_cells_near(a, b, reach_m + margin_m, margin_m, |cell| {
                per_cell[cell].push(*id)
            });
        }
        let mut ranges = Vec::with_capacity(cells);
        let mut ids = Vec::new();
        let index = |len: usize| u32::try_from(len).unwrap_or(u32::MAX);
        for list in per_cell {
            let start = index(ids.len());
            ids.extend(list);
            ranges.push((start, index(ids.len())));
        }
        Level { reach_m, ranges, ids }
    }

    /// Calls `visit` once for each cell containing a point within `reach_m` in x and in y of the
    /// segment `a`-`b`, column by column (a superset of the cells within distance `reach_m`).
    /// `margin_m` pads the clipping against rounding.
    fn for_cells_near(
        &self,
        a: &Vector2<f64>,
        b: &Vector2<f64>,
        reach_m: f64,
        margin_m: f64,
        mut visit: impl FnMut(usize),
    ) {
        let d = b - a;
        let col = |x: f64| ((x - self.min_corner.x) / self.cell_m).floor();
        let row = |y: f64| ((y - self.min_corner.y) / self.cell_m).floor();
        let clamp = |v: f64, n: usize| v.clamp(0.0, (n - 1) as f64) as usize;
        let first_col = clamp(col(a.x.min(b.x) - reach_m), self.nx);
        let last_col = clamp(col(a.x.max(b.x) + reach_m), self.nx);
        for i in first_col..=last_col {
            let x_lo = self.min_corner.x + i as f64 * self.cell_m - reach_m;
            let x_hi = self.min_corner.x + (i + 1) as f64 * self.cell_m + reach_m;
            // The part of the segment whose x lies in the padded column.
            let (mut t0, mut t1) = if d.x == 0.0 {
                (0.0, 1.0)
            } else {
                let (ta, tb) = ((x_lo - a.x) / d.x, (x_hi - a.x) / d.x);
                (ta.min(tb) - 1e-9, ta.max(tb) + 1e-9)
            };
            t0 = t0.max(0.0);
            t1 = t1.min(1.0);
            if t0 > t1 {
                continue;
            }
            let (y0, y1) = (a.y + t0 * d.y, a.y + t1 * d.y);
            let first_row = clamp(row(y0.min(y1) - reach_m - margin_m), self.ny);
            let last_row = clamp(row(y0.max(y1) + reach_m + margin_m), self.ny);
            for j in first_row..=last_row {
                visit(j * self.nx + i);
            }
        }
    }

    /// The lookup for one gate \[m\], so a pass over a scan picks its reach level once.
    pub(super) fn lookup(&self, gate_m: f64) -> NearLookup<'_> {
        NearLookup {
            grid: self,
            level: self.levels.iter().find(|l| l.reach_m >= gate_m),
            inv_cell: 1.0 / self.cell_m,
            nx: self.nx as f64,
            ny: self.ny as f64,
        }
    }
}

/// [`SegmentGrid::lookup`] at one gate.
#[derive(Debug, Clone, Copy)]
pub(super) struct NearLookup<'a> {
    grid: &'a SegmentGrid,
    /// `None` for a gate above the largest level (or a grid without levels): every segment.
    level: Option<&'a Level>,
    inv_cell: f64,
    /// Cells along x and y.
    nx: f64,
    ny: f64,
}

impl<'a> NearLookup<'a> {
    /// Indices of the segments that can lie within the gate of `q` \[m, world frame\], ascending.
    /// Empty when `q` is outside the grid (farther than every gate from every segment) or not
    /// finite; every segment for a gate above the largest level.
    #[inline]
    pub(super) fn near(&self, q: &Vector2<f64>) -> &'a [u32] {
        let grid = self.grid;
        let Some(level) = self.level else {
            return &grid.all;
        };
        let fx = (q.x - grid.min_corner.x) * self.inv_cell;
        let fy = (q.y - grid.min_corner.y) * self.inv_cell;
        if !(fx >= 0.0 && fx < self.nx && fy >= 0.0 && fy < self.ny) {
            return &[];
        }
        // Both in [0, MAX_CELLS), so truncating through u32 is exact, and cheaper than a float's
        // saturating cast to usize (which x86-64 has no single instruction for).
        let cell = fy as u32 as usize * grid.nx + fx as u32 as usize;
        match level.ranges.get(cell) {
            Some(&(start, end)) => level.ids.get(start as usize..end as usize).unwrap_or(&grid.all),
            None => &grid.all,
        }
    }
}
