//! `wespr bench lbm`: lattice updates per second of the CPU kernel on real scenes, against the
//! machine's measured copy bandwidth in the same process.

use std::time::Instant;

use super::kernel::Lattice;
use super::{Control, Domain, LatticeParams, solve};

/// One measured configuration.
#[derive(Debug, Clone)]
pub struct Measurement {
    pub label: String,
    pub cells: usize,
    pub threads: usize,
    pub steps: u64,
    pub seconds: f64,
}

impl Measurement {
    pub fn mlups(&self) -> f64 {
        self.cells as f64 * self.steps as f64 / self.seconds / 1e6
    }
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a thread pool")
}

/// Steps `steps` times after a short warm-up; best of `reps` runs.
pub fn stepping(label: &str, domain: &Domain, params: &LatticeParams, threads: usize, steps: u64, reps: usize) -> Measurement {
    let seconds = pool(threads).install(|| {
        let mut lattice = Lattice::new(domain, params);
        lattice.advance(20);
        (0..reps)
            .map(|_| {
                let t = Instant::now();
                lattice.advance(steps);
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min)
    });
    Measurement { label: label.into(), cells: domain.nx * domain.ny, threads, steps, seconds }
}

/// The whole solver (stepping, sampling, window statistics) for exactly `steps` steps.
pub fn solver(label: &str, domain: &Domain, params: &LatticeParams, threads: usize, steps: u64) -> Measurement {
    // A tolerance no window meets, so it runs to max_steps; ten windows.
    let sample_every = Control::default().sample_every;
    let window_steps = (steps / 10 / sample_every).max(1) * sample_every;
    let control = Control { max_steps: steps, window_steps, sample_every, tolerance: f64::MIN_POSITIVE };
    let seconds = pool(threads).install(|| {
        let t = Instant::now();
        let solution = solve(domain, params, &control, &|_| ());
        let elapsed = t.elapsed().as_secs_f64();
        if let Err(e) = solution {
            panic!("benchmark solve failed: {e}");
        }
        elapsed
    });
    Measurement { label: label.into(), cells: domain.nx * domain.ny, threads, steps, seconds }
}

/// Sustained copy bandwidth (read + write bytes per second) over a buffer far larger than cache.
pub fn copy_bandwidth(threads: usize) -> f64 {
    use rayon::prelude::*;
    const LEN: usize = 64 << 20; // 256 MiB of f32 per side
    let src = vec![1.0f32; LEN];
    let mut dst = vec![0.0f32; LEN];
    let chunk = LEN / 64;
    let seconds = pool(threads).install(|| {
        (0..5)
            .map(|_| {
                let t = Instant::now();
                dst.par_chunks_mut(chunk).zip(src.par_chunks(chunk)).for_each(|(d, s)| d.copy_from_slice(s));
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min)
    });
    std::hint::black_box(&dst);
    2.0 * (LEN * 4) as f64 / seconds
}
