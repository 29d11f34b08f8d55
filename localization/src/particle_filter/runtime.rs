//! The particle filter's parallel runtime: the particle loops in chunks on
//! rayon's pool, the pool kept awake between updates, and the refill's normals
//! drawn ahead in the background. None of it changes a result.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

/// Particles per work unit of an update. The particle loops run chunk by
/// chunk (in parallel on rayon's pool from [`PARALLEL_CHUNKS`] chunks on),
/// each chunk with its own random stream seeded from the filter's stream and
/// its partial sums combined in chunk order, so the result does not depend on
/// the number of threads. 512 so that 5000 particles make 10 chunks, which
/// two threads share evenly (5/5, where 1024 gives 3/2).
pub const CHUNK: usize = 512;

/// Called from outside a rayon pool, the particle loops go parallel from this
/// many chunks (16384 particles) on. Each of the update's parallel passes
/// hands its work to the pool and puts the caller to sleep until it is done,
/// which only pays for a large set and an idle second core. Called from one
/// of the pool's own threads (inside `ThreadPool::install` or `rayon::scope`,
/// as `mrl replay` runs), a pass runs on the caller and the other threads
/// steal chunks, so it goes parallel from two chunks, as long as the other
/// threads are awake when the update forks (see [`on_awake_pool`]).
pub const PARALLEL_CHUNKS: usize = 32;

/// Whether the particle loops over `m` particles run on rayon's pool: with
/// more than one thread and at least two chunks when called from a thread of
/// the pool, [`PARALLEL_CHUNKS`] from elsewhere (the chunks and their order
/// are the same either way, so the result is too).
pub(super) fn in_parallel(m: usize) -> bool {
    let chunks = m.div_ceil(CHUNK);
    let needed = if rayon::current_thread_index().is_some() {
        2
    } else {
        PARALLEL_CHUNKS
    };
    chunks >= needed && rayon::current_num_threads() > 1
}

/// Calls `f` on every [`CHUNK`] of `out` with the same chunk of `input` and
/// the chunk's element of `parts`, on rayon's pool if [`in_parallel`].
pub(super) fn for_each_chunk<T: Send, U: Sync, P: Send>(
    out: &mut [T],
    input: &[U],
    parts: &mut [P],
    f: impl Fn(&mut [T], &[U], &mut P) + Sync,
) {
    if in_parallel(input.len()) {
        out.par_chunks_mut(CHUNK)
            .zip(input.par_chunks(CHUNK))
            .zip(parts.par_iter_mut())
            .for_each(|((out, input), part)| f(out, input, part));
    } else {
        out.chunks_mut(CHUNK)
            .zip(input.chunks(CHUNK))
            .zip(parts.iter_mut())
            .for_each(|((out, input), part)| f(out, input, part));
    }
}

/// Calls `f` with the index of every [`CHUNK`] of `out`, the chunk and its
/// element of `parts`, on rayon's pool if [`in_parallel`]; returns whether it
/// ran there.
pub(super) fn for_each_chunk_indexed<T: Send, P: Send>(
    out: &mut [T],
    parts: &mut [P],
    f: impl Fn(usize, &mut [T], &mut P) + Sync,
) -> bool {
    let parallel = in_parallel(out.len());
    if parallel {
        out.par_chunks_mut(CHUNK)
            .zip(parts.par_iter_mut())
            .enumerate()
            .for_each(|(index, (out, part))| f(index, out, part));
    } else {
        out.chunks_mut(CHUNK)
            .zip(parts.iter_mut())
            .enumerate()
            .for_each(|(index, (out, part))| f(index, out, part));
    }
    parallel
}

/// The largest of `values` (`-inf` for none), chunk by chunk on rayon's pool
/// if [`in_parallel`].
pub(super) fn max_of(values: &[f64]) -> f64 {
    if in_parallel(values.len()) {
        values
            .par_chunks(CHUNK)
            .map(|c| c.iter().copied().fold(f64::NEG_INFINITY, f64::max))
            .reduce(|| f64::NEG_INFINITY, f64::max)
    } else {
        values.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    }
}

/// Runs `f` on a thread of rayon's global pool (the caller waits; on the
/// calling thread if it is one of the pool's) with every other thread of the
/// pool kept awake until `f` returns, so that the particle loops of an
/// update called from `f` are shared without waking a sleeping worker first.
///
/// Each other thread runs a spinner task that executes whatever it can steal
/// (`rayon::yield_now`) until `f` is done. Worth it when `f` calls a
/// parallel update every few tens of microseconds, as `mrl replay` does: an
/// idle rayon worker falls asleep within that time, and its wake-up costs
/// the update most of what the second core saves. The spinners take the
/// other cores for the duration of `f`, which only pays while those cores are
/// otherwise idle (a spinner preempted while it holds a stolen chunk stalls
/// the update). The results do not depend on them (see [`CHUNK`]).
///
/// This cannot hang. A spinner that runs on `f`'s own thread (which happens
/// only once `f` has returned and the scope waits for its tasks) returns at
/// once. And a spinner never runs beneath work that `f` waits for: rayon's
/// thieves take the oldest task of a queue, and the spinners are queued
/// before any of `f`'s parallel work, so no piece of it leaves `f`'s thread
/// before the spinners have; that also holds with several such calls in the
/// pool at once, so their spinners cannot wait on each other in a cycle. A
/// panic in `f` stops the spinners too.
pub fn on_awake_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    let done = &AtomicBool::new(false);
    rayon::scope(|s| {
        let caller = rayon::current_thread_index();
        for _ in 1..rayon::current_num_threads() {
            s.spawn(move |_| {
                if rayon::current_thread_index() == caller {
                    return;
                }
                while !done.load(Ordering::Acquire) {
                    if rayon::yield_now() != Some(rayon::Yield::Executed) {
                        std::hint::spin_loop();
                    }
                }
            });
        }
        let _done = SetOnDrop(done);
        f()
    })
}

/// Sets its flag when dropped (on return and on a panic alike).
struct SetOnDrop<'a>(&'a AtomicBool);

impl Drop for SetOnDrop<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Release);
    }
}

/// The standard normals of the next optimal-proposal refill, three per
/// particle, chunk by chunk ([`CHUNK`]), each chunk drawn from its own seed.
///
/// The seeds are taken from the filter's stream as soon as a refill has used
/// the previous draws (and at construction), so the next update's normals
/// are known before its fix arrives. On rayon's pool (when the update's
/// passes run in parallel, as in `mrl replay`) a background task then draws
/// them on a thread that would otherwise idle until the next update (about
/// 17 MRL steps later); the refill draws any chunk the task has not reached
/// (or waits for the one it is drawing). The normals are about half of the
/// refill's work. Who draws a chunk changes nothing: its values depend on its
/// seed alone, so the filter's results are the same with or without the
/// task, on any number of threads.
#[derive(Debug)]
pub(super) struct RefillNormals {
    chunks: Arc<[Mutex<NormalChunk>]>,
}

/// One chunk of [`RefillNormals`].
#[derive(Debug, Clone)]
pub(super) struct NormalChunk {
    seed: u64,
    /// Whether `values` hold the draws of `seed`.
    ready: bool,
    /// Three standard normals per particle of the chunk.
    pub(super) values: Vec<f64>,
}

impl NormalChunk {
    /// Draws the chunk's standard normals from its seed, four per loop
    /// iteration (the same values in the same order as one at a time): the
    /// ziggurat's rare branch calls `exp`, so a one-draw loop kept its
    /// pointers on the stack.
    fn fill(&mut self) {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(self.seed);
        let mut quads = self.values.chunks_exact_mut(4);
        for q in &mut quads {
            let a: f64 = StandardNormal.sample(&mut rng);
            let b: f64 = StandardNormal.sample(&mut rng);
            let c: f64 = StandardNormal.sample(&mut rng);
            let d: f64 = StandardNormal.sample(&mut rng);
            q.copy_from_slice(&[a, b, c, d]);
        }
        for v in quads.into_remainder() {
            *v = StandardNormal.sample(&mut rng);
        }
        self.ready = true;
    }
}

impl RefillNormals {
    /// Room for the normals of `m` particles, not yet seeded.
    pub(super) fn new(m: usize) -> Self {
        let chunks = (0..m.div_ceil(CHUNK))
            .map(|c| {
                Mutex::new(NormalChunk {
                    seed: 0,
                    ready: false,
                    values: vec![0.0; 3 * CHUNK.min(m - c * CHUNK)],
                })
            })
            .collect();
        Self { chunks }
    }

    /// Seeds every chunk for the next refill from `rng`, in chunk order; with
    /// `ahead`, hands their drawing to a task on rayon's pool.
    pub(super) fn schedule(&self, rng: &mut Xoshiro256PlusPlus, ahead: bool) {
        for chunk in self.chunks.iter() {
            let mut chunk = lock(chunk);
            chunk.seed = rng.random::<u64>();
            chunk.ready = false;
        }
        if ahead {
            let chunks = Arc::clone(&self.chunks);
            rayon::spawn(move || {
                for chunk in chunks.iter() {
                    // A chunk the refill holds is its own to draw.
                    if let Ok(mut chunk) = chunk.try_lock()
                        && !chunk.ready
                    {
                        chunk.fill();
                    }
                }
            });
        }
    }

    /// The normals of chunk `index`: drawn ahead by an idle thread of the
    /// pool, or now, in one tight loop.
    pub(super) fn drawn(&self, index: usize) -> MutexGuard<'_, NormalChunk> {
        let mut drawn = lock(&self.chunks[index]);
        if !drawn.ready {
            drawn.fill();
        }
        drawn
    }
}

impl Clone for RefillNormals {
    /// A copy of its own: a clone of the filter must not share (and reseed)
    /// the original's draws.
    fn clone(&self) -> Self {
        Self {
            chunks: self.chunks.iter().map(|c| Mutex::new(lock(c).clone())).collect(),
        }
    }
}

/// Locks `m`; a panic while it was held leaves at worst a chunk not `ready`
/// (redrawn when used), so a poisoned lock is taken as it is.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}
