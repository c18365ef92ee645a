//! The CPU kernel: one lattice streamed in place by the AA pattern, a fused
//! stream-and-collide sweep per step, then sparse boundary passes over precomputed lists.
//!
//! AA pattern (Bailey et al. 2009): even steps are local — each node reads its nine
//! populations and writes the post-collision ones back into its own slots, direction-swapped;
//! odd steps read the swapped values from the neighbours and write the results into the
//! neighbours' slots. Each odd-step node reads and writes only its own nine slots, so the
//! update is in place and rows never race. One lattice instead of two halves the memory, and
//! the arena's working set then fits in the cores' L2 caches.
//!
//! After an even number of steps (the "canonical" state every reader sees) slot `A[q][x]`
//! holds the pre-collision population `f_q(x)` of every fluid node.
//!
//! Populations are stored shifted by their rest weight (`f − w`, zero at rest): the flow lives
//! in small deviations, which f32 then resolves to ~1e-7 of themselves rather than of 1/9.
//!
//! Layout: padded rows, each row holding its nine populations as nine contiguous runs
//! (`f[(row·9 + q)·width + column]`): the inner loop reads nine unit-stride runs and writes
//! nine, which is what the vectoriser wants. Non-fluid nodes are swept too, with relaxation
//! masked to zero (pure streaming, no branch); the boundary passes then set exactly the slots
//! fluid nodes read next.

use std::sync::atomic::{AtomicUsize, Ordering};

use super::domain::{Domain, Node};
use super::inlet_turbulence::{InletGusts, gusted};
use super::lattice::{C, OPPOSITE, W, moments, shifted_equilibrium};
use super::units::{LatticeParams, Subgrid};

/// Bytes moved per lattice update: nine f32 loads and nine f32 stores.
pub const BYTES_PER_UPDATE: usize = 9 * 4 * 2;

/// Bytes held per node: one lattice of nine f32 and the f32 relaxation flag.
pub const BYTES_PER_NODE: usize = 9 * 4 + 4;

/// A bounce-back link between solid node s and fluid node x = s + c_q. `wall` is slot
/// `A[opp q][s]`, `fluid` is `A[q][x]`. After an even step the fluid's post-collision
/// population is bounced into the wall slot (`wall = fluid + add`); after an odd step the
/// bounced value streams back (`fluid = wall + add`). `add` carries a moving wall's momentum.
#[derive(Debug, Clone, Copy)]
struct Bounce {
    wall: u32,
    fluid: u32,
    add: f32,
}

/// A slot an inlet sets after each step: the equilibrium of direction `q` at the outlet's
/// velocity, moved by fan `fan`'s gust when the inlets fluctuate.
#[derive(Debug, Clone, Copy)]
struct InletSlot {
    slot: u32,
    q: u8,
    fan: u16,
    ux: f32,
    uy: f32,
}

impl InletSlot {
    /// The slot's value this step; `gusts` holds each fan's (or is empty: steady outlets).
    #[inline(always)]
    fn value(&self, gusts: &[[f32; 2]]) -> f32 {
        let (ux, uy) = if gusts.is_empty() { (self.ux, self.uy) } else { gusted(self.ux, self.uy, gusts[self.fan as usize]) };
        shifted_equilibrium(self.q as usize, 1.0, ux, uy)
    }
}

/// An open ghost node: the edge of a still room. Equilibrium at ρ = 1 with the outward part
/// of its interior neighbour's velocity: flow leaves freely, and what enters, enters at rest.
/// (Copying the full velocity lets an inflow edge feed itself: a jet's entrainment then drags
/// the whole domain along at more than the jet speed.)
#[derive(Debug, Clone, Copy)]
struct OpenGhost {
    ghost: (usize, usize),
    neighbour: (usize, usize),
    /// Outward unit normal of the edge (diagonal at corners), times 1 when the neighbour is
    /// fluid and 0 otherwise (then u = 0).
    normal: [f32; 2],
    /// Bit q set when ghost + c_q is a fluid node.
    feeds: u16,
}

pub struct Lattice {
    nx: usize,
    ny: usize,
    width: usize,
    f: Vec<f32>,
    /// Per padded node: 1 where fluid relaxes, 0 elsewhere.
    relax: Vec<f32>,
    /// Per padded node with the subgrid model: what the absorbing layer adds to τ₀ (empty
    /// without the model).
    sponge: Vec<f32>,
    steps: u64,
    bounce: Vec<Bounce>,
    open: Vec<OpenGhost>,
    /// Slot copies (to, from) after even and after odd steps: periodic edges.
    copies: [Vec<(u32, u32)>; 2],
    /// Slots set after even and after odd steps: inlets.
    inlets: [Vec<InletSlot>; 2],
    /// Fluctuating inlets: the fans' processes, and one step's gusts per fan for each step
    /// of the current `advance` (drawn before the sweep threads start).
    gusts: Option<InletGusts>,
    gust_table: Vec<[f32; 2]>,
    omega_plus: f32,
    omega_minus: f32,
    force: [f32; 2],
    subgrid: Option<Subgrid>,
    isa: Isa,
}

/// Slot of direction q at padded node (pi, pj).
#[inline(always)]
fn pop(width: usize, pi: usize, pj: usize, q: usize) -> usize {
    (pj * 9 + q) * width + pi
}

impl Lattice {
    /// A lattice at rest (ρ = 1, u = 0).
    pub fn new(domain: &Domain, params: &LatticeParams) -> Lattice {
        let (nx, ny, width) = (domain.nx, domain.ny, domain.padded_width());
        let height = ny + 2;
        let relax = domain.nodes.iter().map(|n| if *n == Node::Fluid { 1.0 } else { 0.0 }).collect();
        let fluid_at = |pi: isize, pj: isize| {
            pi >= 0 && pj >= 0 && (pi as usize) < width && (pj as usize) < height && domain.node(pi as usize, pj as usize) == Node::Fluid
        };
        // Directions q along which node (pi, pj) feeds a fluid node.
        let feeds = |pi: usize, pj: usize| (1..9).filter(move |&q| fluid_at(pi as isize + C[q].0 as isize, pj as isize + C[q].1 as isize));
        let (mut bounce, mut open) = (Vec::new(), Vec::new());
        let (mut copies, mut inlets) = ([Vec::new(), Vec::new()], [Vec::new(), Vec::new()]);
        let mut fans = 0;
        for pj in 0..height {
            for pi in 0..width {
                match domain.node(pi, pj) {
                    Node::Fluid => {}
                    Node::Solid { ux, uy } => {
                        for q in feeds(pi, pj) {
                            let (xi, xj) = ((pi as isize + C[q].0 as isize) as usize, (pj as isize + C[q].1 as isize) as usize);
                            let cu = C[q].0 as f32 * ux + C[q].1 as f32 * uy;
                            bounce.push(Bounce {
                                wall: pop(width, pi, pj, OPPOSITE[q]) as u32,
                                fluid: pop(width, xi, xj, q) as u32,
                                add: 6.0 * W[q] * cu,
                            });
                        }
                    }
                    Node::Inlet { ux, uy, fan } => {
                        fans = fans.max(fan as usize + 1);
                        let entry = |slot: usize, q: usize| InletSlot { slot: slot as u32, q: q as u8, fan, ux, uy };
                        // Read by the neighbours' odd step: f_q stored swapped, in A[opp q].
                        inlets[0].extend((0..9).map(|q| entry(pop(width, pi, pj, OPPOSITE[q]), q)));
                        // Read by the neighbours' even step: f_q in the neighbour's own slot.
                        for q in feeds(pi, pj) {
                            let (xi, xj) = ((pi as isize + C[q].0 as isize) as usize, (pj as isize + C[q].1 as isize) as usize);
                            inlets[1].push(entry(pop(width, xi, xj, q), q));
                        }
                    }
                    Node::Open => {
                        let neighbour = (pi.clamp(1, nx), pj.clamp(1, ny));
                        let fluid = if domain.node(neighbour.0, neighbour.1) == Node::Fluid { 1.0 } else { 0.0 };
                        let feeds = feeds(pi, pj).fold(0u16, |bits, q| bits | (1 << q));
                        let (nx_, ny_) = (pi as f32 - neighbour.0 as f32, pj as f32 - neighbour.1 as f32);
                        let length = nx_.hypot(ny_);
                        let normal = [fluid * nx_ / length, fluid * ny_ / length];
                        open.push(OpenGhost { ghost: (pi, pj), neighbour, normal, feeds });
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
                        copies[0].extend((0..9).map(|q| (pop(width, pi, pj, q) as u32, pop(width, si, sj, q) as u32)));
                        for q in feeds(pi, pj) {
                            let to = pop(width, (pi as isize + C[q].0 as isize) as usize, (pj as isize + C[q].1 as isize) as usize, q);
                            let from = pop(width, (si as isize + C[q].0 as isize) as usize, (sj as isize + C[q].1 as isize) as usize, q);
                            copies[1].push((to as u32, from as u32));
                        }
                    }
                }
            }
        }
        let subgrid = Subgrid::of(params);
        let sponge = match subgrid {
            Some(s) => domain.sponge_tau0(s.tau0),
            None => Vec::new(),
        };
        Lattice {
            nx,
            ny,
            width,
            f: vec![0.0; 9 * width * height],
            relax,
            sponge,
            steps: 0,
            bounce,
            open,
            copies,
            inlets,
            gusts: domain.inlet_turbulence.map(|spec| InletGusts::new(&spec, fans)),
            gust_table: Vec::new(),
            omega_plus: params.omega_plus as f32,
            omega_minus: params.omega_minus as f32,
            force: domain.force,
            subgrid,
            isa: Isa::detect(),
        }
    }

    pub fn nx(&self) -> usize {
        self.nx
    }

    pub fn ny(&self) -> usize {
        self.ny
    }

    /// One time step.
    pub fn step(&mut self) {
        self.advance(1);
    }

    /// `n` time steps, each the sweep and then the boundary passes of its parity (open edges,
    /// bounce-back links, periodic copies, inlets). With several threads the steps run in one
    /// parallel region — each thread owns a band of rows and a share of every boundary list,
    /// with a spin barrier after the sweep and after the boundaries — because a small lattice
    /// steps in ~100 µs, and waking a thread pool twice per step would cost more than that.
    pub fn advance(&mut self, n: u64) {
        let threads = rayon::current_num_threads().clamp(1, self.ny);
        let first_step = self.steps;
        let mut table = std::mem::take(&mut self.gust_table);
        table.clear();
        if let Some(gusts) = &mut self.gusts {
            (0..n).for_each(|_| gusts.next_step(&mut table));
        }
        let fans = self.gusts.as_ref().map_or(0, InletGusts::fans);
        let gusts = |s: u64| if table.is_empty() { &[][..] } else { &table[s as usize * fans..][..fans] };
        let base = SharedSlots(self.f.as_mut_ptr(), self.f.len());
        let this = &*self;
        if threads == 1 {
            for s in 0..n {
                let odd = (first_step + s) % 2 == 1;
                this.sweep(base, 1..this.ny + 1, odd);
                this.boundaries(base, 0, 1, odd, gusts(s));
            }
        } else {
            let barrier = SpinBarrier::new(threads);
            let band = this.ny.div_ceil(threads);
            std::thread::scope(|scope| {
                let worker = |t: usize| {
                    let rows = 1 + t * band..(1 + (t + 1) * band).min(this.ny + 1);
                    for s in 0..n {
                        let odd = (first_step + s) % 2 == 1;
                        this.sweep(base, rows.clone(), odd);
                        barrier.wait();
                        this.boundaries(base, t, threads, odd, gusts(s));
                        barrier.wait();
                    }
                };
                for t in 1..threads {
                    scope.spawn(move || worker(t));
                }
                worker(0);
            });
        }
        self.steps += n;
        self.gust_table = table;
    }

    /// Collides and streams padded rows `rows`.
    fn sweep(&self, base: SharedSlots, rows: std::ops::Range<usize>, odd: bool) {
        let (width, nx) = (self.width, self.nx);
        let rates = Rates { omega_plus: self.omega_plus, omega_minus: self.omega_minus, force: self.force, subgrid: self.subgrid };
        for pj in rows {
            // SAFETY: an even step touches only row pj's own slots; an odd step touches, per
            // run r, row pj + c_r.y at columns 1 + c_r.x ..= nx + c_r.x. The pair (row − c_r.y,
            // r) identifies pj, so no two rows share a slot, and all lie inside the buffer (the
            // ghost ring absorbs the ±1 offsets). Boundary passes run only between sweeps.
            let runs = unsafe { base.runs(width, nx, pj, odd) };
            let sponge = if self.sponge.is_empty() { &[][..] } else { &self.sponge[pj * width + 1..][..nx] };
            self.isa.collide(runs, &self.relax[pj * width + 1..][..nx], sponge, rates, odd);
        }
    }

    /// Share `t` of `threads` of every boundary list, with this step's inlet `gusts` (empty
    /// for steady outlets). Each entry of every list writes its own
    /// slot, and no entry reads a slot another writes (ghost, wall and fed-fluid slots are
    /// disjoint by node kind), so the shares and the lists need no order among themselves.
    fn boundaries(&self, f: SharedSlots, t: usize, threads: usize, odd: bool, gusts: &[[f32; 2]]) {
        let width = self.width;
        let [fx, fy] = self.force;
        let share = |len: usize| len * t / threads..len * (t + 1) / threads;
        // SAFETY (all lists): slots are in bounds by construction in `new`; the disjointness
        // above means no slot is written by one thread while another touches it.
        for g in &self.open[share(self.open.len())] {
            let (ni, nj) = g.neighbour;
            // The neighbour's post-collision populations: swapped in its own slots after an
            // even step, streamed into the slots ahead of it after an odd one.
            let h: [f32; 9] = std::array::from_fn(|p| unsafe {
                if odd {
                    f.get(pop(width, (ni as isize + C[p].0 as isize) as usize, (nj as isize + C[p].1 as isize) as usize, p))
                } else {
                    f.get(pop(width, ni, nj, OPPOSITE[p]))
                }
            });
            let (rho, ux, uy) = moments(&h);
            // Post-collision momentum holds the step's whole force impulse: take half back.
            let (ux, uy) = (ux - 0.5 * fx / rho, uy - 0.5 * fy / rho);
            let [nx_, ny_] = g.normal;
            let outward = (ux * nx_ + uy * ny_).max(0.0);
            let (ux, uy) = (outward * nx_, outward * ny_);
            let (gi, gj) = g.ghost;
            for q in 0..9 {
                let feq = shifted_equilibrium(q, 1.0, ux, uy);
                if !odd {
                    unsafe { f.set(pop(width, gi, gj, OPPOSITE[q]), feq) };
                } else if g.feeds & (1 << q) != 0 {
                    unsafe { f.set(pop(width, (gi as isize + C[q].0 as isize) as usize, (gj as isize + C[q].1 as isize) as usize, q), feq) };
                }
            }
        }
        for b in &self.bounce[share(self.bounce.len())] {
            let (wall, fluid) = (b.wall as usize, b.fluid as usize);
            unsafe {
                if odd {
                    f.set(fluid, f.get(wall) + b.add);
                } else {
                    f.set(wall, f.get(fluid) + b.add);
                }
            }
        }
        let parity = odd as usize;
        let copies = &self.copies[parity];
        for &(to, from) in &copies[share(copies.len())] {
            unsafe { f.set(to as usize, f.get(from as usize)) };
        }
        let inlets = &self.inlets[parity];
        for inlet in &inlets[share(inlets.len())] {
            unsafe { f.set(inlet.slot as usize, inlet.value(gusts)) };
        }
    }

    /// Density and velocity of interior row `j` (0-based), into `rho`, `ux`, `uy` (length nx).
    pub fn row_moments(&self, j: usize, rho: &mut [f32], ux: &mut [f32], uy: &mut [f32]) {
        assert!(self.steps.is_multiple_of(2), "moments are read in the canonical state (an even step count)");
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
            // Pre-collision populations: the physical velocity adds half the force impulse.
            ux[k] = (h1[k] - h3[k] + h5[k] - h6[k] - h7[k] + h8[k] + 0.5 * fx) * inv;
            uy[k] = (h2[k] - h4[k] + h5[k] + h6[k] - h7[k] - h8[k] + 0.5 * fy) * inv;
        }
    }

    /// Density and velocity of interior node (i, j).
    pub fn macroscopic(&self, i: usize, j: usize) -> (f32, f32, f32) {
        assert!(self.steps.is_multiple_of(2), "moments are read in the canonical state (an even step count)");
        let base = (j + 1) * 9 * self.width + i + 1;
        let h: [f32; 9] = std::array::from_fn(|q| self.f[base + q * self.width]);
        let (rho, ux, uy) = moments(&h);
        (rho, ux + 0.5 * self.force[0] / rho, uy + 0.5 * self.force[1] / rho)
    }

    /// Force (lattice units) the fluid exerts on the solid nodes for which `is_body(pi, pj)`
    /// holds, by momentum exchange over their bounce-back links: the population that went into
    /// the wall and the one that came back, both along the link. Canonical state only.
    pub fn force_on(&self, is_body: &dyn Fn(usize, usize) -> bool) -> [f64; 2] {
        assert!(self.steps.is_multiple_of(2), "forces are read in the canonical state (an even step count)");
        let mut force = [0.0f64; 2];
        for b in &self.bounce {
            let wall = b.wall as usize;
            let (row, pi) = (wall / self.width, wall % self.width);
            let (pj, into_wall) = (row / 9, row % 9);
            if !is_body(pi, pj) {
                continue;
            }
            // Full populations are stored minus the weight: add it back on both legs.
            let exchanged = (self.f[wall] + self.f[b.fluid as usize] + 2.0 * W[into_wall]) as f64;
            force[0] += C[into_wall].0 as f64 * exchanged;
            force[1] += C[into_wall].1 as f64 * exchanged;
        }
        force
    }
}

/// The lattice buffer shared by the row tasks of one sweep, which touch disjoint slots.
#[derive(Clone, Copy)]
struct SharedSlots(*mut f32, usize);

// SAFETY: only used inside `Lattice::advance`, whose threads touch disjoint slots between
// barriers (see `sweep` and `boundaries`).
unsafe impl Send for SharedSlots {}
unsafe impl Sync for SharedSlots {}

impl SharedSlots {
    /// # Safety
    /// `k` in bounds, and no other thread writing slot `k` now.
    #[inline(always)]
    unsafe fn get(self, k: usize) -> f32 {
        debug_assert!(k < self.1);
        unsafe { *self.0.add(k) }
    }

    /// # Safety
    /// `k` in bounds, and no other thread reading or writing slot `k` now.
    #[inline(always)]
    unsafe fn set(self, k: usize, value: f32) {
        debug_assert!(k < self.1);
        unsafe { *self.0.add(k) = value }
    }

    /// The nine runs row `pj` reads and writes in this step's parity.
    ///
    /// # Safety
    /// No other live reference may touch these slots; `Lattice::step` guarantees it.
    unsafe fn runs<'a>(self, width: usize, nx: usize, pj: usize, odd: bool) -> [&'a mut [f32]; 9] {
        std::array::from_fn(|r| {
            let (row, column) = if odd { (pj as isize + C[r].1 as isize, 1 + C[r].0 as isize) } else { (pj as isize, 1) };
            let start = (row as usize * 9 + r) * width + column as usize;
            assert!(start + nx <= self.1);
            // SAFETY: in bounds (asserted) and exclusive for this row (the caller's contract).
            unsafe { std::slice::from_raw_parts_mut(self.0.add(start), nx) }
        })
    }
}

#[derive(Clone, Copy)]
struct Rates {
    omega_plus: f32,
    omega_minus: f32,
    force: [f32; 2],
    /// Local rates from each cell's strain; read only by the `LES` sweep.
    subgrid: Option<Subgrid>,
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

    /// The row sweep for this level, parity and collision (with a subgrid model, each cell's
    /// rates come from its strain), all monomorphised so the inner loop carries no branch.
    fn collide(self, runs: [&mut [f32]; 9], relax: &[f32], sponge: &[f32], rates: Rates, odd: bool) {
        let les = rates.subgrid.is_some();
        macro_rules! level {
            ($row:ident) => {
                match (odd, les) {
                    (false, false) => $row::<false, false>(runs, relax, sponge, rates),
                    (true, false) => $row::<true, false>(runs, relax, sponge, rates),
                    (false, true) => $row::<false, true>(runs, relax, sponge, rates),
                    (true, true) => $row::<true, true>(runs, relax, sponge, rates),
                }
            };
        }
        match self {
            Isa::Generic => level!(collide_row),
            // SAFETY: `detect` chose these levels only where the CPU reports the features.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { level!(collide_row_avx2) },
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { level!(collide_row_avx512) },
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn collide_row_avx2<const ODD: bool, const LES: bool>(runs: [&mut [f32]; 9], relax: &[f32], sponge: &[f32], rates: Rates) {
    collide_row::<ODD, LES>(runs, relax, sponge, rates)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn collide_row_avx512<const ODD: bool, const LES: bool>(runs: [&mut [f32]; 9], relax: &[f32], sponge: &[f32], rates: Rates) {
    collide_row::<ODD, LES>(runs, relax, sponge, rates)
}

/// Relaxes one row in place (TRT; BGK when the two rates agree) with the body force. Even:
/// direction q is read from run q and its result written to run opp(q). Odd: read from run
/// opp(q), written to run q. `LES`: each cell's rates come from its strain ([`Subgrid`]) and
/// its τ₀ from `sponge` (read only then).
#[inline(always)]
fn collide_row<const ODD: bool, const LES: bool>(runs: [&mut [f32]; 9], relax: &[f32], sponge: &[f32], rates: Rates) {
    let n = relax.len();
    let sponge = &sponge[..if LES { n } else { 0 }];
    let [r0, r1, r2, r3, r4, r5, r6, r7, r8] = runs;
    // Re-sliced to exactly n, so the loop carries no bounds checks and vectorises at whatever
    // width the enclosing target feature allows.
    let (r0, r1, r2, r3, r4, r5, r6, r7, r8) =
        (&mut r0[..n], &mut r1[..n], &mut r2[..n], &mut r3[..n], &mut r4[..n], &mut r5[..n], &mut r6[..n], &mut r7[..n], &mut r8[..n]);
    let Rates { omega_plus, omega_minus, force: [fx, fy], subgrid } = rates;
    // Set whenever `LES` is (`Isa::collide` picks the sweep by it); the default is never read.
    let subgrid = subgrid.unwrap_or_default();
    const W0: f32 = 4.0 / 9.0;
    const W1: f32 = 1.0 / 9.0;
    const W2: f32 = 1.0 / 36.0;
    for k in 0..n {
        // Opposite pairs swap runs between the parities; the rest population never moves.
        let (f0, f1, f2, f3, f4, f5, f6, f7, f8) = if ODD {
            (r0[k], r3[k], r4[k], r1[k], r2[k], r7[k], r8[k], r5[k], r6[k])
        } else {
            (r0[k], r1[k], r2[k], r3[k], r4[k], r5[k], r6[k], r7[k], r8[k])
        };
        let drho = f0 + f1 + f2 + f3 + f4 + f5 + f6 + f7 + f8;
        let rho = 1.0 + drho;
        let inv = 1.0 / rho;
        // Velocity shifted by half the force (second-order forcing).
        let ux = (f1 - f3 + f5 - f6 - f7 + f8 + 0.5 * fx) * inv;
        let uy = (f2 - f4 + f5 + f6 - f7 - f8 + 0.5 * fy) * inv;
        let usq = 1.5 * (ux * ux + uy * uy);
        let (wp, wm) = if LES {
            // Non-equilibrium momentum flux Π = Σ c c (f − f_eq) + ½(F u + u F) (the forcing's
            // share of the stress, Krüger et al. 2017, The Lattice Boltzmann Method, ch. 6); Σ c_x² w = ⅓ cancels the shift.
            let third = drho * (1.0 / 3.0);
            let pxx = f1 + f3 + f5 + f6 + f7 + f8 - third - rho * ux * ux + fx * ux;
            let pyy = f2 + f4 + f5 + f6 + f7 + f8 - third - rho * uy * uy + fy * uy;
            let pxy = f5 - f6 + f7 - f8 - rho * ux * uy + 0.5 * (fx * uy + fy * ux);
            let flux = (pxx * pxx + pyy * pyy + 2.0 * pxy * pxy).sqrt();
            let omega = subgrid.rate(flux * inv, sponge[k]) * relax[k];
            (omega, omega)
        } else {
            (omega_plus * relax[k], omega_minus * relax[k])
        };
        let p = PairState { drho, rho, usq, wp, wm, source_scale: (1.0 - 0.5 * wm) * 3.0 * relax[k] };
        let g0 = f0 - wp * (f0 - W0 * (drho - rho * usq));
        let (g1, g3) = relax_pair(&p, f1, f3, W1, ux, fx);
        let (g2, g4) = relax_pair(&p, f2, f4, W1, uy, fy);
        let (g5, g7) = relax_pair(&p, f5, f7, W2, ux + uy, fx + fy);
        let (g6, g8) = relax_pair(&p, f6, f8, W2, uy - ux, fy - fx);
        r0[k] = g0;
        if ODD {
            (r1[k], r2[k], r3[k], r4[k], r5[k], r6[k], r7[k], r8[k]) = (g1, g2, g3, g4, g5, g6, g7, g8);
        } else {
            (r3[k], r4[k], r1[k], r2[k], r7[k], r8[k], r5[k], r6[k]) = (g1, g2, g3, g4, g5, g6, g7, g8);
        }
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

/// A barrier that spins first: a balanced wait here lasts microseconds, far below a futex
/// wake-up. A waiter still waiting after a few thousand spins (more threads than free cores,
/// say under a parallel test run) sleeps on a condition variable instead of burning the core
/// the late thread needs.
struct SpinBarrier {
    threads: usize,
    arrived: AtomicUsize,
    generation: AtomicUsize,
    sleep: std::sync::Mutex<()>,
    wake: std::sync::Condvar,
}

impl SpinBarrier {
    const SPINS: u32 = 4096;

    fn new(threads: usize) -> SpinBarrier {
        SpinBarrier {
            threads,
            arrived: AtomicUsize::new(0),
            generation: AtomicUsize::new(0),
            sleep: std::sync::Mutex::new(()),
            wake: std::sync::Condvar::new(),
        }
    }

    fn wait(&self) {
        let generation = self.generation.load(Ordering::Acquire);
        if self.arrived.fetch_add(1, Ordering::AcqRel) + 1 == self.threads {
            self.arrived.store(0, Ordering::Relaxed);
            // Under the lock, so a waiter between its check and its sleep cannot miss it.
            let _guard = self.sleep.lock().unwrap_or_else(|e| e.into_inner());
            self.generation.fetch_add(1, Ordering::Release);
            self.wake.notify_all();
            return;
        }
        for _ in 0..Self::SPINS {
            if self.generation.load(Ordering::Acquire) != generation {
                return;
            }
            std::hint::spin_loop();
        }
        let mut guard = self.sleep.lock().unwrap_or_else(|e| e.into_inner());
        while self.generation.load(Ordering::Acquire) == generation {
            guard = self.wake.wait(guard).unwrap_or_else(|e| e.into_inner());
        }
    }
}
