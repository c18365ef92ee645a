//! The CPU kernel: two lattices, a fused pull-stream-and-collide sweep, then sparse boundary
//! passes over precomputed node lists.
//!
//! Populations are stored shifted by their rest weight (`f − w`, zero at rest): the flow lives
//! in small deviations, which f32 then resolves to ~1e-7 of themselves rather than of 1/9.
//!
//! Layout: padded rows, each row holding its nine populations as nine contiguous runs
//! (`f[(row·9 + q)·width + column]`), so a row is one contiguous chunk (threads take rows) and
//! the inner loop reads nine unit-stride runs and writes nine — what the vectoriser wants.
//! Non-fluid nodes are swept too, with relaxation masked to zero (pure streaming, no branch),
//! and the boundary passes then overwrite exactly the populations fluid nodes will pull.

use rayon::prelude::*;

use super::domain::{Domain, Node};
use super::lattice::{C, OPPOSITE, W, moments, shifted_equilibrium};
use super::units::LatticeParams;

/// Bytes moved per lattice update: nine f32 loads and nine f32 stores.
pub const BYTES_PER_UPDATE: usize = 9 * 4 * 2;

/// `dst[to] = dst[from] + add` after each sweep: bounce-back and periodic copies.
#[derive(Debug, Clone, Copy)]
struct Link {
    to: u32,
    from: u32,
    add: f32,
}

pub struct Lattice {
    nx: usize,
    ny: usize,
    width: usize,
    /// Current populations (post-collision, post-boundary).
    f: Vec<f32>,
    /// Scratch for the next step.
    next: Vec<f32>,
    /// Per padded node: 1 where fluid relaxes, 0 elsewhere.
    relax: Vec<f32>,
    links: Vec<Link>,
    inlets: Vec<(u32, [f32; 9])>,
    omega_plus: f32,
    omega_minus: f32,
    force: [f32; 2],
    isa: Isa,
}

/// Population index of direction q at padded node (pi, pj).
#[inline(always)]
fn pop(width: usize, pi: usize, pj: usize, q: usize) -> usize {
    (pj * 9 + q) * width + pi
}

impl Lattice {
    /// A lattice at rest (ρ = 1, u = 0) with inlets at their equilibrium.
    pub fn new(domain: &Domain, params: &LatticeParams) -> Lattice {
        let (nx, ny, width) = (domain.nx, domain.ny, domain.padded_width());
        let height = ny + 2;
        let mut f = vec![0.0f32; 9 * width * height];
        let relax = domain.nodes.iter().map(|n| if *n == Node::Fluid { 1.0 } else { 0.0 }).collect();
        let (mut links, mut inlets) = (Vec::new(), Vec::new());
        let inside = |pi: isize, pj: isize| pi >= 0 && pj >= 0 && (pi as usize) < width && (pj as usize) < height;
        for pj in 0..height {
            for pi in 0..width {
                match domain.node(pi, pj) {
                    Node::Fluid => {}
                    Node::Solid { ux, uy } => {
                        for q in 1..9 {
                            let (xi, xj) = (pi as isize + C[q].0 as isize, pj as isize + C[q].1 as isize);
                            if inside(xi, xj) && domain.node(xi as usize, xj as usize) == Node::Fluid {
                                let cu = C[q].0 as f32 * ux + C[q].1 as f32 * uy;
                                links.push(Link {
                                    to: pop(width, pi, pj, q) as u32,
                                    from: pop(width, xi as usize, xj as usize, OPPOSITE[q]) as u32,
                                    add: 6.0 * W[q] * cu,
                                });
                            }
                        }
                    }
                    Node::Inlet { ux, uy } => {
                        let feq = std::array::from_fn(|q| shifted_equilibrium(q, 1.0, ux, uy));
                        for (q, v) in feq.iter().enumerate() {
                            f[pop(width, pi, pj, q)] = *v;
                        }
                        inlets.push(((pj * 9 * width + pi) as u32, feq));
                    }
                    // Every ghost is first set open by the sweep; other kinds overwrite it.
                    Node::Open => {}
                    Node::Periodic => {
                        let wrap = |p: usize, n: usize| {
                            if p == 0 {
                                n
                            } else if p == n + 1 {
                                1
                            } else {
                                p
                            }
                        };
                        let (si, sj) = (wrap(pi, nx), wrap(pj, ny));
                        for q in 0..9 {
                            links.push(Link { to: pop(width, pi, pj, q) as u32, from: pop(width, si, sj, q) as u32, add: 0.0 });
                        }
                    }
                }
            }
        }
        Lattice {
            nx,
            ny,
            width,
            next: f.clone(),
            f,
            relax,
            links,
            inlets,
            omega_plus: params.omega_plus as f32,
            omega_minus: params.omega_minus as f32,
            force: domain.force,
            isa: Isa::detect(),
        }
    }

    pub fn nx(&self) -> usize {
        self.nx
    }

    pub fn ny(&self) -> usize {
        self.ny
    }

    /// Bytes held for populations and flags.
    pub fn bytes_per_node(&self) -> usize {
        2 * 9 * 4 + 4
    }

    /// One time step: the sweep (which also sets the west and east ghosts of each row open),
    /// the south and north ghost rows, then bounce-back and periodic links, then inlets. Every
    /// ghost gets the open condition first; the later passes overwrite walls, periodic edges
    /// and inlets, so no pass branches on the node kind.
    pub fn step(&mut self) {
        let (width, nx, ny) = (self.width, self.nx, self.ny);
        let src = &self.f;
        let relax = &self.relax;
        let rates = Rates { omega_plus: self.omega_plus, omega_minus: self.omega_minus, force: self.force };
        let isa = self.isa;
        // Contiguous bands of rows, two per thread: few enough that scheduling costs nothing,
        // enough to balance. Band boundaries do not affect the result.
        let band = ny.div_ceil(2 * rayon::current_num_threads()).max(1);
        let interior = &mut self.next[9 * width..9 * width * (ny + 1)];
        interior.par_chunks_mut(9 * width * band).enumerate().for_each(|(b, rows)| {
            for (r, row) in rows.chunks_exact_mut(9 * width).enumerate() {
                let j = 1 + b * band + r;
                let relax_row = &relax[j * width + 1..][..nx];
                isa.collide_row(RowArgs { src, row, relax: relax_row, width, j, nx, rates });
                set_open(row, width, 0, gather(row, width, 1), relax_row[0]);
                set_open(row, width, nx + 1, gather(row, width, nx), relax_row[nx - 1]);
            }
        });
        let dst = &mut self.next;
        for (ghost_row, inner_row) in [(0, 1), (ny + 1, ny)] {
            let (lo, hi) = dst.split_at_mut(9 * width * ghost_row.max(inner_row));
            let (ghost, inner) =
                if ghost_row < inner_row { (&mut lo[..9 * width], &hi[..9 * width]) } else { (&mut hi[..9 * width], &lo[9 * width * inner_row..]) };
            for pi in 0..width {
                let n = pi.clamp(1, nx);
                set_open(ghost, width, pi, gather(inner, width, n), relax[inner_row * width + n]);
            }
        }
        for link in &self.links {
            dst[link.to as usize] = dst[link.from as usize] + link.add;
        }
        for (base, feq) in &self.inlets {
            for (q, v) in feq.iter().enumerate() {
                dst[*base as usize + q * width] = *v;
            }
        }
        std::mem::swap(&mut self.f, &mut self.next);
    }

    /// Density and velocity of interior row `j` (0-based), into `rho`, `ux`, `uy` (length nx).
    pub fn row_moments(&self, j: usize, rho: &mut [f32], ux: &mut [f32], uy: &mut [f32]) {
        let (width, nx) = (self.width, self.nx);
        let base = (j + 1) * 9 * width + 1;
        let run = |q: usize| &self.f[base + q * width..][..nx];
        let (h0, h1, h2, h3, h4, h5, h6, h7, h8) = (run(0), run(1), run(2), run(3), run(4), run(5), run(6), run(7), run(8));
        let (rho, ux, uy) = (&mut rho[..nx], &mut ux[..nx], &mut uy[..nx]);
        let [fx, fy] = self.force;
        for k in 0..nx {
            let r = 1.0 + (h0[k] + h1[k] + h2[k] + h3[k] + h4[k] + h5[k] + h6[k] + h7[k] + h8[k]);
            let inv = 1.0 / r;
            rho[k] = r;
            // Post-collision populations hold the step's whole force impulse; the physical
            // velocity sits half an impulse back.
            ux[k] = (h1[k] - h3[k] + h5[k] - h6[k] - h7[k] + h8[k] - 0.5 * fx) * inv;
            uy[k] = (h2[k] - h4[k] + h5[k] + h6[k] - h7[k] - h8[k] - 0.5 * fy) * inv;
        }
    }

    /// Density and velocity of interior node (i, j).
    pub fn macroscopic(&self, i: usize, j: usize) -> (f32, f32, f32) {
        let base = (j + 1) * 9 * self.width + i + 1;
        let fs: [f32; 9] = std::array::from_fn(|q| self.f[base + q * self.width]);
        let (rho, ux, uy) = moments(&fs);
        (rho, ux - 0.5 * self.force[0] / rho, uy - 0.5 * self.force[1] / rho)
    }
}

/// The nine populations of node `i` of a padded row.
#[inline(always)]
fn gather(row: &[f32], width: usize, i: usize) -> [f32; 9] {
    std::array::from_fn(|q| row[q * width + i])
}

/// Ghost node `gi` of a padded row to equilibrium at ρ = 1 with the velocity of populations
/// `h` (times `fluid`: 1 when they belong to a fluid node, 0 otherwise).
#[inline(always)]
fn set_open(ghost: &mut [f32], width: usize, gi: usize, h: [f32; 9], fluid: f32) {
    let (_, ux, uy) = moments(&h);
    for q in 0..9 {
        ghost[q * width + gi] = shifted_equilibrium(q, 1.0, ux * fluid, uy * fluid);
    }
}

#[derive(Clone, Copy)]
struct Rates {
    omega_plus: f32,
    omega_minus: f32,
    force: [f32; 2],
}

struct RowArgs<'a> {
    src: &'a [f32],
    row: &'a mut [f32],
    relax: &'a [f32],
    width: usize,
    j: usize,
    nx: usize,
    rates: Rates,
}

/// Instruction-set level for the row sweep, picked once at start-up. Every level runs the same
/// scalar code (no fused multiply-add contraction), so results are bit-identical across them.
#[derive(Debug, Clone, Copy)]
enum Isa {
    Generic,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Isa {
    /// The widest level the CPU has, capped by `WESPR_LBM_ISA` (generic, avx2, avx512) for
    /// benchmarking one against another.
    fn detect() -> Isa {
        let cap = std::env::var("WESPR_LBM_ISA").unwrap_or_default();
        #[cfg(target_arch = "x86_64")]
        {
            if (cap.is_empty() || cap == "avx512") && std::arch::is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if (cap.is_empty() || cap == "avx512" || cap == "avx2") && std::arch::is_x86_feature_detected!("avx2") {
                return Isa::Avx2;
            }
        }
        let _ = cap;
        Isa::Generic
    }

    fn collide_row(self, args: RowArgs) {
        match self {
            Isa::Generic => collide_row(args),
            // SAFETY: `detect` chose these levels only where the CPU reports the features.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { collide_row_avx2(args) },
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { collide_row_avx512(args) },
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn collide_row_avx2(args: RowArgs) {
    collide_row(args)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn collide_row_avx512(args: RowArgs) {
    collide_row(args)
}

/// Pulls row `j`'s populations from `src`, relaxes them (TRT; BGK when the two rates agree),
/// adds the body force, and writes them into `row`.
#[inline(always)]
fn collide_row(RowArgs { src, row, relax, width, j, nx, rates }: RowArgs) {
    let pull = |q: usize| {
        let (cx, cy) = C[q];
        let start = ((j as isize - cy as isize) as usize * 9 + q) * width + (1 - cx) as usize;
        &src[start..start + nx]
    };
    // Every run re-sliced to exactly `nx`, so the loop below carries no bounds checks and
    // vectorises at whatever width the enclosing target feature allows.
    let (s0, s1, s2, s3, s4, s5, s6, s7, s8) = (pull(0), pull(1), pull(2), pull(3), pull(4), pull(5), pull(6), pull(7), pull(8));
    let (s0, s1, s2, s3, s4, s5, s6, s7, s8) = (&s0[..nx], &s1[..nx], &s2[..nx], &s3[..nx], &s4[..nx], &s5[..nx], &s6[..nx], &s7[..nx], &s8[..nx]);
    let relax = &relax[..nx];
    let (d0, rest) = row.split_at_mut(width);
    let (d1, rest) = rest.split_at_mut(width);
    let (d2, rest) = rest.split_at_mut(width);
    let (d3, rest) = rest.split_at_mut(width);
    let (d4, rest) = rest.split_at_mut(width);
    let (d5, rest) = rest.split_at_mut(width);
    let (d6, rest) = rest.split_at_mut(width);
    let (d7, d8) = rest.split_at_mut(width);
    let (d0, d1, d2, d3, d4, d5, d6, d7, d8) = (
        &mut d0[1..1 + nx],
        &mut d1[1..1 + nx],
        &mut d2[1..1 + nx],
        &mut d3[1..1 + nx],
        &mut d4[1..1 + nx],
        &mut d5[1..1 + nx],
        &mut d6[1..1 + nx],
        &mut d7[1..1 + nx],
        &mut d8[1..1 + nx],
    );
    let Rates { omega_plus, omega_minus, force: [fx, fy] } = rates;
    const W0: f32 = 4.0 / 9.0;
    const W1: f32 = 1.0 / 9.0;
    const W2: f32 = 1.0 / 36.0;
    for k in 0..nx {
        let (f0, f1, f2, f3, f4, f5, f6, f7, f8) = (s0[k], s1[k], s2[k], s3[k], s4[k], s5[k], s6[k], s7[k], s8[k]);
        let drho = f0 + f1 + f2 + f3 + f4 + f5 + f6 + f7 + f8;
        let rho = 1.0 + drho;
        let inv = 1.0 / rho;
        // Velocity shifted by half the force (second-order forcing).
        let ux = (f1 - f3 + f5 - f6 - f7 + f8 + 0.5 * fx) * inv;
        let uy = (f2 - f4 + f5 + f6 - f7 - f8 + 0.5 * fy) * inv;
        let usq = 1.5 * (ux * ux + uy * uy);
        let (wp, wm) = (omega_plus * relax[k], omega_minus * relax[k]);

        d0[k] = f0 - wp * (f0 - W0 * (drho - rho * usq));
        let p = PairState { drho, rho, usq, wp, wm, source_scale: (1.0 - 0.5 * wm) * 3.0 * relax[k] };
        (d1[k], d3[k]) = relax_pair(&p, f1, f3, W1, ux, fx);
        (d2[k], d4[k]) = relax_pair(&p, f2, f4, W1, uy, fy);
        (d5[k], d7[k]) = relax_pair(&p, f5, f7, W2, ux + uy, fx + fy);
        (d6[k], d8[k]) = relax_pair(&p, f6, f8, W2, uy - ux, fy - fx);
    }
}

/// What relaxing one opposite pair needs from its node.
struct PairState {
    drho: f32,
    rho: f32,
    usq: f32,
    wp: f32,
    wm: f32,
    /// (1 − ω⁻/2)·3 for fluid, 0 elsewhere.
    source_scale: f32,
}

/// One opposite pair (`a` along c, `b` against it), weight `w`, with `cu` = c·u and `fc` = c·F:
/// the even part relaxes at ω⁺, the odd at ω⁻, and the odd part takes the force (weighted so
/// the forcing is second order).
#[inline(always)]
fn relax_pair(p: &PairState, a: f32, b: f32, w: f32, cu: f32, fc: f32) -> (f32, f32) {
    let even_eq = w * (p.drho + p.rho * (4.5 * cu * cu - p.usq));
    let odd_eq = w * p.rho * 3.0 * cu;
    let even = p.wp * (0.5 * (a + b) - even_eq);
    let odd = p.wm * (0.5 * (a - b) - odd_eq);
    let source = p.source_scale * w * fc;
    (a - even - odd + source, b - even + odd - source)
}
