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

/// An open ghost node and the interior node whose velocity it takes (None: not fluid, u = 0).
#[derive(Debug, Clone, Copy)]
struct OpenNode {
    ghost: u32,
    neighbour: Option<u32>,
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
    open: Vec<OpenNode>,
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
        let (mut links, mut inlets, mut open) = (Vec::new(), Vec::new(), Vec::new());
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
                    Node::Open => {
                        let (ni, nj) = (pi.clamp(1, nx), pj.clamp(1, ny));
                        let neighbour = (domain.node(ni, nj) == Node::Fluid).then_some((nj * 9 * width + ni) as u32);
                        open.push(OpenNode { ghost: (pj * 9 * width + pi) as u32, neighbour });
                    }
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
            open,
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

    /// One time step.
    pub fn step(&mut self) {
        let (width, nx) = (self.width, self.nx);
        let src = &self.f;
        let relax = &self.relax;
        let rates = Rates { omega_plus: self.omega_plus, omega_minus: self.omega_minus, force: self.force };
        let isa = self.isa;
        self.next.par_chunks_mut(9 * width).enumerate().skip(1).take(self.ny).for_each(|(j, row)| {
            let args = RowArgs { src, row, relax: &relax[j * width + 1..][..nx], width, j, nx, rates };
            isa.collide_row(args);
        });
        let dst = &mut self.next;
        for link in &self.links {
            dst[link.to as usize] = dst[link.from as usize] + link.add;
        }
        for (base, feq) in &self.inlets {
            for (q, v) in feq.iter().enumerate() {
                dst[*base as usize + q * width] = *v;
            }
        }
        for node in &self.open {
            let (ux, uy) = match node.neighbour {
                Some(n) => {
                    let fs: [f32; 9] = std::array::from_fn(|q| dst[n as usize + q * width]);
                    let (_, ux, uy) = moments(&fs);
                    (ux, uy)
                }
                None => (0.0, 0.0),
            };
            for q in 0..9 {
                dst[node.ghost as usize + q * width] = shifted_equilibrium(q, 1.0, ux, uy);
            }
        }
        std::mem::swap(&mut self.f, &mut self.next);
    }

    /// Density and velocity of interior node (i, j).
    pub fn macroscopic(&self, i: usize, j: usize) -> (f32, f32, f32) {
        let base = (j + 1) * 9 * self.width + i + 1;
        let fs: [f32; 9] = std::array::from_fn(|q| self.f[base + q * self.width]);
        let (rho, ux, uy) = moments(&fs);
        // Stored populations are post-collision, which already hold the step's full force
        // impulse; the physical velocity sits half an impulse back.
        (rho, ux - 0.5 * self.force[0] / rho, uy - 0.5 * self.force[1] / rho)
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
    fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Isa::Avx2;
            }
        }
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
    let [s0, s1, s2, s3, s4, s5, s6, s7, s8] = std::array::from_fn(pull);
    let mut runs = row.chunks_exact_mut(width).map(|r| &mut r[1..1 + nx]);
    let mut next = || runs.next().expect("a row holds nine runs");
    let (d0, d1, d2, d3, d4, d5, d6, d7, d8) = (next(), next(), next(), next(), next(), next(), next(), next(), next());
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
        // One opposite pair (a along c, b against): even part relaxes at ω⁺, odd at ω⁻.
        let pair = |a: f32, b: f32, w: f32, cu: f32, fc: f32| {
            let even_eq = w * (drho + rho * (4.5 * cu * cu - usq));
            let odd_eq = w * rho * 3.0 * cu;
            let even = wp * (0.5 * (a + b) - even_eq);
            let odd = wm * (0.5 * (a - b) - odd_eq);
            // Odd-part force term, 3 w c·F; relaxation-weighted so TRT stays exact for channels.
            let source = (1.0 - 0.5 * wm) * 3.0 * w * fc * relax[k];
            (a - even - odd + source, b - even + odd - source)
        };
        (d1[k], d3[k]) = pair(f1, f3, W1, ux, fx);
        (d2[k], d4[k]) = pair(f2, f4, W1, uy, fy);
        (d5[k], d7[k]) = pair(f5, f7, W2, ux + uy, fx + fy);
        (d6[k], d8[k]) = pair(f6, f8, W2, uy - ux, fy - fx);
    }
}
