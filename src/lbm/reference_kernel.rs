//! The yardstick `wespr bench lbm` measures the kernel against: the plainest fast D2Q9 loop —
//! a fused pull step (stream in, BGK collide, store), two lattices, populations in the same
//! padded row layout as [`super::kernel`], no boundary conditions (the ghost ring stays at
//! rest), the same instruction-set level and the same threads in lockstep. What wespr's kernel
//! adds to this — in-place streaming, TRT with forcing, the relaxation mask, the turbulence
//! model, the boundary passes — is what the ratio between the two prices.

use super::kernel::Isa;
use super::lattice::{C, W};
use super::team::{band, lockstep};

/// Bytes held per node: two lattices of nine f32.
pub const BYTES_PER_NODE: usize = 2 * 9 * 4;

pub struct ReferenceKernel {
    nx: usize,
    ny: usize,
    width: usize,
    /// Even steps read `lattices[0]` and write `lattices[1]`; odd steps the other way round.
    lattices: [Vec<f32>; 2],
    omega: f32,
    steps: u64,
    isa: Isa,
}

impl ReferenceKernel {
    /// `nx` × `ny` nodes at rest, relaxing at `omega`.
    pub fn new(nx: usize, ny: usize, omega: f32) -> ReferenceKernel {
        let width = nx + 2;
        let rest: Vec<f32> = (0..(ny + 2) * 9).flat_map(|row| std::iter::repeat_n(W[row % 9], width)).collect();
        ReferenceKernel { nx, ny, width, lattices: [rest.clone(), rest], omega, steps: 0, isa: Isa::detect() }
    }

    /// Sets every interior node to the equilibrium at (`rho`, `ux`, `uy`) plus `offset[q]`.
    #[cfg(test)]
    fn fill(&mut self, rho: f32, ux: f32, uy: f32, offset: [f32; 9]) {
        let current = (self.steps % 2) as usize;
        let width = self.width;
        for pj in 1..=self.ny {
            for (q, offset) in offset.iter().enumerate() {
                let value = equilibrium(q, rho, ux, uy) + offset;
                self.lattices[current][(pj * 9 + q) * width + 1..][..self.nx].fill(value);
            }
        }
    }

    /// The populations of interior node (i, j), 0-based.
    #[cfg(test)]
    fn populations(&self, i: usize, j: usize) -> [f32; 9] {
        let current = &self.lattices[(self.steps % 2) as usize];
        std::array::from_fn(|q| current[((j + 1) * 9 + q) * self.width + i + 1])
    }

    /// `n` steps on the current rayon pool's thread count.
    pub fn advance(&mut self, n: u64) {
        let threads = rayon::current_num_threads().clamp(1, self.ny);
        let (nx, width, omega, isa, first) = (self.nx, self.width, self.omega, self.isa, self.steps);
        let [a, b] = &mut self.lattices;
        let pointers = [Lattice(a.as_mut_ptr(), a.len()), Lattice(b.as_mut_ptr(), b.len())];
        let ny = self.ny;
        lockstep(threads, |t, barrier| {
            let rows = band(ny, t, threads);
            for s in first..first + n {
                let (src, dst) = (pointers[(s % 2) as usize], pointers[(s % 2 + 1) as usize % 2]);
                for pj in rows.start + 1..rows.end + 1 {
                    // SAFETY: rows are split between threads, so each writes its own rows of
                    // `dst`; `src` is only read in this step, and the barrier orders the steps.
                    let (from, to) = unsafe { (src.pulled(width, nx, pj), dst.row(width, nx, pj)) };
                    isa.reference_row(from, to, omega);
                }
                barrier.wait();
            }
        });
        self.steps += n;
    }
}

/// Second-order equilibrium of direction `q` (full populations, not shifted).
#[cfg(test)]
fn equilibrium(q: usize, rho: f32, ux: f32, uy: f32) -> f32 {
    let cu = C[q].0 as f32 * ux + C[q].1 as f32 * uy;
    W[q] * rho * (1.0 + 3.0 * cu + 4.5 * cu * cu - 1.5 * (ux * ux + uy * uy))
}

/// One lattice, shared by the row bands of a step.
#[derive(Clone, Copy)]
struct Lattice(*mut f32, usize);

// SAFETY: used only inside `ReferenceKernel::advance`, whose threads write disjoint rows.
unsafe impl Send for Lattice {}
unsafe impl Sync for Lattice {}

impl Lattice {
    /// The nine runs that stream into row `pj`: run q from row pj − c_q.y, columns shifted by −c_q.x.
    ///
    /// # Safety
    /// Nobody writes this lattice while the runs live.
    unsafe fn pulled<'a>(self, width: usize, nx: usize, pj: usize) -> [&'a [f32]; 9] {
        std::array::from_fn(|q| {
            let start = ((pj as isize - C[q].1 as isize) as usize * 9 + q) * width + (1 - C[q].0 as isize) as usize;
            assert!(start + nx <= self.1);
            // SAFETY: in bounds (asserted); read-only under the caller's contract.
            unsafe { std::slice::from_raw_parts(self.0.add(start), nx) }
        })
    }

    /// Row `pj`'s nine interior runs, to write.
    ///
    /// # Safety
    /// No other live reference touches row `pj` of this lattice.
    unsafe fn row<'a>(self, width: usize, nx: usize, pj: usize) -> [&'a mut [f32]; 9] {
        std::array::from_fn(|q| {
            let start = (pj * 9 + q) * width + 1;
            assert!(start + nx <= self.1);
            // SAFETY: in bounds (asserted); exclusive under the caller's contract.
            unsafe { std::slice::from_raw_parts_mut(self.0.add(start), nx) }
        })
    }
}

impl Isa {
    /// [`reference_row`] compiled for this level, as the kernel's sweep is.
    fn reference_row(self, from: [&[f32]; 9], to: [&mut [f32]; 9], omega: f32) {
        match self {
            Isa::Generic => reference_row(from, to, omega),
            // SAFETY: `Isa::detect` chose these levels only where the CPU reports the features.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { reference_row_avx2(from, to, omega) },
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { reference_row_avx512(from, to, omega) },
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn reference_row_avx2(from: [&[f32]; 9], to: [&mut [f32]; 9], omega: f32) {
    reference_row(from, to, omega)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn reference_row_avx512(from: [&[f32]; 9], to: [&mut [f32]; 9], omega: f32) {
    reference_row(from, to, omega)
}

/// Collides one row of pulled populations into `to` (BGK at `omega`).
#[inline(always)]
fn reference_row(from: [&[f32]; 9], to: [&mut [f32]; 9], omega: f32) {
    let n = to[0].len();
    let [s0, s1, s2, s3, s4, s5, s6, s7, s8] = from.map(|s| &s[..n]);
    let [d0, d1, d2, d3, d4, d5, d6, d7, d8] = to.map(|d| &mut d[..n]);
    const W0: f32 = 4.0 / 9.0;
    const W1: f32 = 1.0 / 9.0;
    const W2: f32 = 1.0 / 36.0;
    for k in 0..n {
        let (f0, f1, f2, f3, f4, f5, f6, f7, f8) = (s0[k], s1[k], s2[k], s3[k], s4[k], s5[k], s6[k], s7[k], s8[k]);
        let rho = f0 + f1 + f2 + f3 + f4 + f5 + f6 + f7 + f8;
        let inv = 1.0 / rho;
        let ux = (f1 - f3 + f5 - f6 - f7 + f8) * inv;
        let uy = (f2 - f4 + f5 + f6 - f7 - f8) * inv;
        let base = 1.0 - 1.5 * (ux * ux + uy * uy);
        let eq = |w: f32, cu: f32| w * rho * (base + 3.0 * cu + 4.5 * cu * cu);
        d0[k] = f0 + omega * (W0 * rho * base - f0);
        d1[k] = f1 + omega * (eq(W1, ux) - f1);
        d2[k] = f2 + omega * (eq(W1, uy) - f2);
        d3[k] = f3 + omega * (eq(W1, -ux) - f3);
        d4[k] = f4 + omega * (eq(W1, -uy) - f4);
        d5[k] = f5 + omega * (eq(W2, ux + uy) - f5);
        d6[k] = f6 + omega * (eq(W2, uy - ux) - f6);
        d7[k] = f7 + omega * (eq(W2, -ux - uy) - f7);
        d8[k] = f8 + omega * (eq(W2, ux - uy) - f8);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn moments(f: &[f32; 9]) -> (f32, f32, f32) {
        let rho: f32 = f.iter().sum();
        let jx: f32 = (0..9).map(|q| C[q].0 as f32 * f[q]).sum();
        let jy: f32 = (0..9).map(|q| C[q].1 as f32 * f[q]).sum();
        (rho, jx / rho, jy / rho)
    }

    /// A uniform state off equilibrium: streaming leaves the interior uniform, and BGK keeps
    /// the moments while removing a fraction ω of the non-equilibrium part per step.
    #[test]
    fn bgk_relaxes_a_uniform_state_and_keeps_its_moments() {
        let (rho, ux, uy, omega) = (1.02, 0.05, -0.03, 1.6);
        // An offset with no mass or momentum: equal on the four axis directions, opposite on the diagonals.
        let offset = [0.0, 1e-3, 1e-3, 1e-3, 1e-3, -1e-3, -1e-3, -1e-3, -1e-3];
        let mut kernel = ReferenceKernel::new(16, 12, omega);
        kernel.fill(rho, ux, uy, offset);
        kernel.advance(1);
        let f = kernel.populations(8, 6);
        let (r, x, y) = moments(&f);
        assert!((r - rho).abs() < 1e-6 && (x - ux).abs() < 1e-6 && (y - uy).abs() < 1e-6, "{r} {x} {y}");
        for q in 0..9 {
            let left = f[q] - equilibrium(q, rho, ux, uy);
            assert!((left - (1.0 - omega) * offset[q]).abs() < 1e-6, "q {q}: {left} left of {}", offset[q]);
        }
    }

    /// Pull streaming moves each population one node along its velocity.
    #[test]
    fn populations_stream_along_their_velocity() {
        let mut kernel = ReferenceKernel::new(8, 8, 0.0);
        // ω = 0: pure streaming. Mark node (3, 4)'s populations.
        let width = kernel.width;
        for q in 0..9 {
            kernel.lattices[0][((4 + 1) * 9 + q) * width + 3 + 1] = 10.0 + q as f32;
        }
        kernel.advance(1);
        for (q, (cx, cy)) in C.iter().enumerate() {
            let (i, j) = ((3 + cx) as usize, (4 + cy) as usize);
            assert_eq!(kernel.populations(i, j)[q], 10.0 + q as f32, "q {q}");
        }
    }

    #[test]
    fn threads_do_not_change_the_result() {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut kernel = ReferenceKernel::new(40, 30, 1.7);
                kernel.fill(1.0, 0.0, 0.0, [0.0; 9]);
                kernel.lattices[0][(10 * 9 + 1) * kernel.width + 20] += 0.01;
                kernel.advance(25);
                kernel.lattices[1].clone()
            })
        };
        assert_eq!(run(1), run(3));
    }
}
