//! `wespr bench lbm`: lattice updates per second of the CPU kernel and the GPU backend on real
//! scenes, against the machine's (or the card's) measured copy bandwidth in the same process.

use std::time::Instant;

use super::kernel::Lattice;
use super::{Control, Domain, LatticeParams, SolveError, SolverChoice, solve_with};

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
pub fn stepping_cpu(label: &str, domain: &Domain, params: &LatticeParams, threads: usize, steps: u64, reps: usize) -> Measurement {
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

/// Ten windows that run to `steps` (a tolerance no window meets).
fn fixed_run(steps: u64) -> Control {
    let sample_every = Control::default().sample_every;
    let window_steps = (steps / 10 / sample_every).max(1) * sample_every;
    Control { max_steps: steps, window_steps, sample_every, tolerance: f64::MIN_POSITIVE, spin_up_steps: None, min_steps: 0 }
}

/// The whole solver (stepping, sampling, window statistics) on `solver` for exactly `steps`
/// steps; `threads` sizes the CPU's pool.
pub fn solver(
    label: &str,
    domain: &Domain,
    params: &LatticeParams,
    solver: SolverChoice,
    threads: usize,
    steps: u64,
) -> Result<Measurement, SolveError> {
    let control = fixed_run(steps);
    let seconds = pool(threads).install(|| {
        let t = Instant::now();
        solve_with(solver, domain, params, &control, &|_| ()).map(|_| t.elapsed().as_secs_f64())
    })?;
    Ok(Measurement { label: label.into(), cells: domain.nx * domain.ny, threads, steps, seconds })
}

/// The GPU backend's one-time costs and its stepping rate.
#[cfg(feature = "gpu")]
pub mod gpu {
    use std::sync::Arc;
    use std::time::Instant;

    use super::super::gpu::{GpuContext, GpuLattice};
    use super::{Domain, LatticeParams, Measurement};

    /// What one GPU stepping run measured, seconds.
    pub struct Stepping {
        pub measurement: Measurement,
        /// Making the buffers and uploading the domain.
        pub upload: f64,
        /// Of the best run, the CPU's part: encoding the dispatches and submitting them.
        pub submit: f64,
    }

    /// Uploads `domain` (timed) and steps it `steps` times after a short warm-up; best of `reps`
    /// runs, each ending when the GPU has finished.
    pub fn stepping(
        label: &str,
        context: &Arc<GpuContext>,
        domain: &Domain,
        params: &LatticeParams,
        steps: u64,
        reps: usize,
    ) -> Result<Stepping, String> {
        let t = Instant::now();
        let mut lattice = GpuLattice::new(context.clone(), domain, params, 1)?;
        let upload = t.elapsed().as_secs_f64();
        lattice.advance(20)?;
        let (mut best, mut submit) = (f64::INFINITY, 0.0);
        for _ in 0..reps.max(1) {
            let t = Instant::now();
            lattice.submit(steps);
            let submitted = t.elapsed().as_secs_f64();
            lattice.finish()?;
            let total = t.elapsed().as_secs_f64();
            if total < best {
                (best, submit) = (total, submitted);
            }
        }
        let measurement = Measurement { label: label.into(), cells: domain.nx * domain.ny, threads: 0, steps, seconds: best };
        Ok(Stepping { measurement, upload, submit })
    }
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
