//! Systematic resampling (Alg. 4 steps 10-13) on the chunk-local cumulative
//! weights, plain or fused with the optimal-proposal refill.

use nalgebra::{Matrix3, Vector3};
use rand::RngExt;

use super::ParticleFilter;
use super::kernels;
use super::runtime::{CHUNK, for_each_chunk_indexed};
use crate::estimator::symmetrize3;

impl ParticleFilter {
    /// Systematic resampling (Alg. 4 steps 10-13) of `particles` with the
    /// cumulative weights left by [`Self::exponentiate_weights`] or
    /// [`Self::weigh_fix`] (not normalised): one uniform offset, `M` evenly
    /// spaced pointers into the cumulative weights. The copies of a particle
    /// come out adjacent.
    pub(super) fn resample_systematic(&mut self) {
        let m = self.particles.len();
        let (starts, local) = (&self.chunk_starts, &self.cumulative);
        let step = self.total_weight / m as f64;
        let mut target = self.rng.random::<f64>() * step;
        // `start + local[i]` is `cumulative_at(i)`, with the chunk's start
        // offset kept while `i` stays in its chunk.
        let (mut i, mut start) = (0, starts.first().copied().unwrap_or(0.0));
        for slot in &mut self.scratch {
            while target > start + local[i] && i + 1 < m {
                i += 1;
                if i % CHUNK == 0 {
                    start = starts[i / CHUNK];
                }
            }
            *slot = self.particles[i];
            target += step;
        }
        std::mem::swap(&mut self.particles, &mut self.scratch);
    }

    /// Systematic resampling (Alg. 4 steps 10-13) fused with the optimal
    /// proposal refill of [`Refill::OptimalProposal`](super::Refill) and the
    /// cloud statistics: output particle `k` is drawn from
    /// `N(x̄^[i] + K'(z - x̄^[i]), R'_t)` where `i` is the source of the `k`-th
    /// systematic pointer `(u + k) Σw/M` into the cumulative weights left by
    /// [`Self::weigh_fix`] and `x̄^[i]` includes the pending prediction shift.
    /// Runs in [`CHUNK`]s of output particles, each in four tight loops over
    /// data in L1 (the chunk's normals; the systematic walk, copying each
    /// slot's source; the proposal draw, without branches; the statistics):
    /// fewer live registers per loop pay more than the extra passes over L1
    /// cost. The normals come from
    /// [`RefillNormals`](super::runtime::RefillNormals) (drawn ahead on the
    /// pool, otherwise here).
    pub(super) fn resample_into_optimal_proposal(
        &mut self,
        z: &Vector3<f64>,
        k_prime: &Matrix3<f64>,
        l_prime: &Matrix3<f64>,
    ) {
        let m = self.particles.len();
        let step = self.total_weight / m as f64;
        let u = self.rng.random::<f64>();
        // x' = (I - K') (x + o) + K' z + L' n = A x + c + L' n.
        let a = Matrix3::identity() - k_prime;
        let c = a * self.offset + k_prime * z;
        let (particles, local, starts) = (&self.particles, &self.cumulative, &self.chunk_starts);
        let proposal = Proposal {
            a,
            c,
            l: *l_prime,
            z: *z,
        };
        let normals = &self.normals;
        let parallel =
            for_each_chunk_indexed(&mut self.scratch, &mut self.chunks, |chunk_index, out, part| {
                let drawn = normals.drawn(chunk_index);
                let k0 = chunk_index * CHUNK;
                systematic_walk(out, k0, u, step, particles, starts, local);
                kernels::draw_chunk(&proposal, out, &drawn.values, part);
            });
        self.normals.schedule(&mut self.rng, parallel);
        std::mem::swap(&mut self.particles, &mut self.scratch);
        self.offset = Vector3::zeros();
        let (s1, s2) = self
            .chunks
            .iter()
            .fold((Vector3::zeros(), Matrix3::zeros()), |(s1, s2), p| {
                (s1 + p.s1, s2 + p.s2)
            });
        let mf = m as f64;
        let mean_d = s1 / mf;
        self.cloud_mean = z + mean_d;
        self.cloud_cov = symmetrize3(&((s2 - s1 * mean_d.transpose()) / (mf - 1.0)));
    }
}

/// The optimal-proposal draw of [`ParticleFilter::resample_into_optimal_proposal`]:
/// `x' = A x + c + L n` for a resampled `x` and standard normals `n`; the statistics are
/// taken about the fix `z`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Proposal {
    pub(super) a: Matrix3<f64>,
    pub(super) c: Vector3<f64>,
    pub(super) l: Matrix3<f64>,
    pub(super) z: Vector3<f64>,
}

/// The walk of systematic resampling for the output slots `out`, the first
/// of them slot `k0`: each slot `k` gets the first source particle whose
/// cumulative weight ([`cumulative_at`]) reaches the pointer `(u + k) step`.
/// A function of its own, not inlined into the refill: in the refill's body
/// the draw loop's constants took the registers and the walk kept its state
/// on the stack.
#[inline(never)]
fn systematic_walk(
    out: &mut [Vector3<f64>],
    k0: usize,
    u: f64,
    step: f64,
    particles: &[Vector3<f64>],
    starts: &[f64],
    local: &[f64],
) {
    let m = particles.len();
    // The first source whose cumulative weight reaches the target; its
    // chunk's start offset.
    let mut i = first_reaching(m, (u + k0 as f64) * step, |i| cumulative_at(starts, local, i));
    let mut start = starts[i / CHUNK];
    let mut source = particles[i];
    let mut next_cumulative = start + local[i];
    // The output index as a float, counted up by 1.0: exact (below 2^53), so
    // bit for bit `(k0 + j) as f64`, without the conversion.
    let mut k_f = k0 as f64;
    for slot in out.iter_mut() {
        let target = (u + k_f) * step;
        k_f += 1.0;
        if target > next_cumulative && i + 1 < m {
            // Walk to the next source that reaches the target, `start +
            // local[i]` as in `cumulative_at`.
            loop {
                i += 1;
                if i % CHUNK == 0 {
                    start = starts[i / CHUNK];
                }
                next_cumulative = start + local[i];
                if target > next_cumulative && i + 1 < m {
                    continue;
                }
                break;
            }
            source = particles[i];
        }
        *slot = source;
    }
}

/// The global cumulative weight of particle `i` from the chunk start offsets
/// and the chunk-local running sums ([`ParticleFilter::set_chunk_starts`]).
fn cumulative_at(starts: &[f64], local: &[f64], i: usize) -> f64 {
    starts[i / CHUNK] + local[i]
}

/// The first `i < m` with `cum(i) >= target` for a monotone `cum` (binary
/// search), or `m - 1` if there is none.
fn first_reaching(m: usize, target: f64, cum: impl Fn(usize) -> f64) -> usize {
    let (mut lo, mut hi) = (0, m);
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if cum(mid) < target {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    lo.min(m - 1)
}
