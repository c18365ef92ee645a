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

use std::ops::{ControlFlow, Range};

use super::domain::{Domain, Node};
use super::inlet_turbulence::{GustTable, InletGusts, gusted};
use super::lattice::{C, OPPOSITE, W, moments, shifted_equilibrium};
use super::team::{SpinBarrier, band, rounds};
use super::units::{LatticeParams, Subgrid};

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
    gust_table: GustTable,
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
        // Each list in the order of the rows it writes, so that `boundaries` can hand every
        // thread the entries in its own band (the order within a list is free: see there).
        let row = |slot: u32| slot as usize / (9 * width);
        bounce.sort_by_key(|b| row(b.wall));
        open.sort_by_key(|g| g.ghost.1);
        copies.iter_mut().for_each(|list| list.sort_by_key(|&(to, _)| row(to)));
        inlets.iter_mut().for_each(|list| list.sort_by_key(|i| row(i.slot)));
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
            gust_table: GustTable::default(),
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
    /// bounce-back links, periodic copies, inlets).
    pub fn advance(&mut self, n: u64) {
        self.sampled(n, 1, |_, _| (), |_, _, _| ControlFlow::Continue(()));
    }

    /// `samples` times: `every` steps, then `read(rows, lattice)` on each thread for its band of
    /// interior rows (0-based), then `after(lattice, step, reads)` on the caller's thread, with
    /// the step count reached and each band's result in row order, while the other threads
    /// wait. `after` returning `Break` ends the run after that sample. Returns the samples run.
    ///
    /// Everything runs in one [`rounds`] region: each thread owns a band of rows and its share of
    /// every boundary list, with a barrier after the sweep, after the boundaries and around each
    /// sample. A sampler so reads the new state on the threads that just wrote it, and a window
    /// of samples starts threads once, not once per sample. With `every` even from an even step
    /// count, each sample sees the canonical state (the step count the lattice reports is
    /// brought up to date only at the end, but its parity is already right). After a `Break` the
    /// inlets' gusts have been drawn for every step asked for, so the run is not resumable: a
    /// caller stops at `Break` for good (divergence).
    pub fn sampled<R: Send>(
        &mut self,
        every: u64,
        samples: u64,
        read: impl Fn(Range<usize>, &Lattice) -> R + Sync,
        mut after: impl FnMut(&Lattice, u64, Vec<R>) -> ControlFlow<()>,
    ) -> u64 {
        let threads = rayon::current_num_threads().clamp(1, self.ny);
        let first_step = self.steps;
        let mut table = std::mem::take(&mut self.gust_table);
        table.draw(self.gusts.as_mut(), every * samples);
        let base = SharedSlots(self.f.as_mut_ptr(), self.f.len());
        let this = &*self;
        // Sample k of thread t's band: its steps, then its read.
        let sample = |t: usize, k: u64, barrier: &SpinBarrier| {
            let rows = band(this.ny, t, threads);
            for s in k * every..(k + 1) * every {
                let odd = (first_step + s) % 2 == 1;
                this.sweep(base, rows.start + 1..rows.end + 1, odd);
                barrier.wait();
                this.boundaries(base, t, threads, odd, table.at(s));
                barrier.wait();
            }
            read(rows, this)
        };
        let run = rounds(threads, samples, sample, |k, bands| after(this, first_step + (k + 1) * every, bands));
        self.steps += run * every;
        self.gust_table = table;
        run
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

    /// Thread `t`'s share of every boundary list, with this step's inlet `gusts` (empty for
    /// steady outlets): the entries that write in its band of rows (the ghost rows go to the
    /// first and the last band), so its boundary work touches the cache lines its sweep just
    /// did, not another core's. Each entry of every list writes its own slot, and no entry
    /// reads a slot another writes (ghost, wall and fed-fluid slots are disjoint by node kind),
    /// so the shares and the lists need no order among themselves.
    fn boundaries(&self, f: SharedSlots, t: usize, threads: usize, odd: bool, gusts: &[[f32; 2]]) {
        let width = self.width;
        let [fx, fy] = self.force;
        let rows = band(self.ny, t, threads);
        let (first, last) = (if t == 0 { 0 } else { rows.start + 1 }, if t + 1 == threads { usize::MAX } else { rows.end + 1 });
        let row = |slot: u32| slot as usize / (9 * width);
        fn share<T>(list: &[T], first: usize, last: usize, row: impl Fn(&T) -> usize) -> &[T] {
            let (from, to) = (list.partition_point(|e| row(e) < first), list.partition_point(|e| row(e) < last));
            &list[from..to]
        }
        // SAFETY (all lists): slots are in bounds by construction in `new`; the disjointness
        // above means no slot is written by one thread while another touches it.
        for g in share(&self.open, first, last, |g| g.ghost.1) {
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
        for b in share(&self.bounce, first, last, |b| row(b.wall)) {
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
        for &(to, from) in share(copies, first, last, |&(to, _)| row(to)) {
            unsafe { f.set(to as usize, f.get(from as usize)) };
        }
        let inlets = &self.inlets[parity];
        for inlet in share(inlets, first, last, |i| row(i.slot)) {
            unsafe { f.set(inlet.slot as usize, inlet.value(gusts)) };
        }
    }

    /// Density and velocity of interior row `j` (0-based), into `rho`, `ux`, `uy` (length nx).
    pub fn row_moments(&self, j: usize, rho: &mut [f32], ux: &mut [f32], uy: &mut [f32]) {
        assert!(self.steps.is_multiple_of(2), "moments are read in the canonical state (an even step count)");
        self.canonical_row_moments(j, rho, ux, uy);
    }

    /// [`Lattice::row_moments`] for a caller that knows the state is canonical (inside
    /// [`Lattice::sampled`], where the step count is not yet updated).
    pub(super) fn canonical_row_moments(&self, j: usize, rho: &mut [f32], ux: &mut [f32], uy: &mut [f32]) {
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
pub enum Isa {
    Generic,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Isa {
    /// The widest level the CPU has, capped by `WESPR_LBM_ISA` (generic, avx2, avx512) for
    /// benchmarking one against another.
    pub fn detect() -> Isa {
        let cap = std::env::var("WESPR_LBM_ISA").unwrap_or_default();
        #[cfg(target_arch = "x86_64")]
        {
            // Both levels include F16C, the conversions of the 3-D kernel's 16-bit storage
            // (every CPU with AVX2 has it: Intel since Ivy Bridge, AMD since Piledriver).
            let f16c = std::arch::is_x86_feature_detected!("f16c");
            if (cap.is_empty() || cap == "avx512") && f16c && std::arch::is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if (cap.is_empty() || cap == "avx512" || cap == "avx2") && f16c && std::arch::is_x86_feature_detected!("avx2") {
                return Isa::Avx2;
            }
        }
        let _ = cap;
        Isa::Generic
    }

    /// The level as `wespr bench lbm` prints it.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Generic => "generic (SSE2 on x86-64)",
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => "AVX2",
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => "AVX-512",
        }
    }

    /// The row sweep for this level, parity, collision (with a subgrid model, each cell's
    /// rates come from its strain) and forcing, all monomorphised so the inner loop carries no
    /// branch.
    fn collide(self, runs: [&mut [f32]; 9], relax: &[f32], sponge: &[f32], rates: Rates, odd: bool) {
        let les = rates.subgrid.is_some();
        let forced = rates.force != [0.0; 2];
        macro_rules! level {
            ($row:ident) => {
                match (odd, les, forced) {
                    (false, false, false) => $row::<false, false, false>(runs, relax, sponge, rates),
                    (true, false, false) => $row::<true, false, false>(runs, relax, sponge, rates),
                    (false, true, false) => $row::<false, true, false>(runs, relax, sponge, rates),
                    (true, true, false) => $row::<true, true, false>(runs, relax, sponge, rates),
                    (false, false, true) => $row::<false, false, true>(runs, relax, sponge, rates),
                    (true, false, true) => $row::<true, false, true>(runs, relax, sponge, rates),
                    (false, true, true) => $row::<false, true, true>(runs, relax, sponge, rates),
                    (true, true, true) => $row::<true, true, true>(runs, relax, sponge, rates),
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
fn collide_row_avx2<const ODD: bool, const LES: bool, const FORCED: bool>(runs: [&mut [f32]; 9], relax: &[f32], sponge: &[f32], rates: Rates) {
    collide_row::<ODD, LES, FORCED>(runs, relax, sponge, rates)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn collide_row_avx512<const ODD: bool, const LES: bool, const FORCED: bool>(runs: [&mut [f32]; 9], relax: &[f32], sponge: &[f32], rates: Rates) {
    collide_row::<ODD, LES, FORCED>(runs, relax, sponge, rates)
}

/// Relaxes one row in place (TRT; BGK when the two rates agree) with the body force. Even:
/// direction q is read from run q and its result written to run opp(q). Odd: read from run
/// opp(q), written to run q. `LES`: each cell's rates come from its strain ([`Subgrid`]) and
/// its τ₀ from `sponge` (read only then). `FORCED`: the body force is not zero (without it,
/// the forcing terms are compiled out).
///
/// Per opposite pair (a along c, b against it, weight w, c·u = cu), TRT is
/// a' = a − e − o, b' = b − e + o with the even part e = ω⁺(½(a + b) − f⁺_eq) and the odd part
/// o = ω⁻(½(a − b) − f⁻_eq) − (1 − ω⁻/2)·3w c·F, f⁺_eq = w(δρ + ρ(4.5 cu² − 1.5 u²)) and
/// f⁻_eq = 3wρ cu. The products of ω, w and ρ are formed once per cell and weight class, so a
/// pair costs about as many operations as two BGK directions.
#[inline(always)]
fn collide_row<const ODD: bool, const LES: bool, const FORCED: bool>(runs: [&mut [f32]; 9], relax: &[f32], sponge: &[f32], rates: Rates) {
    let n = relax.len();
    let sponge = &sponge[..if LES { n } else { 0 }];
    // Re-sliced to exactly n, so the loop carries no bounds checks and vectorises at whatever
    // width the enclosing target feature allows.
    let [r0, r1, r2, r3, r4, r5, r6, r7, r8] = runs.map(|r| &mut r[..n]);
    let Rates { omega_plus, omega_minus, force, subgrid } = rates;
    let [fx, fy] = if FORCED { force } else { [0.0; 2] };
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
        let (jx, jy) = (f1 - f3 + f5 - f6 - f7 + f8, f2 - f4 + f5 + f6 - f7 - f8);
        // Velocity shifted by half the force (second-order forcing).
        let (ux, uy) = if FORCED { ((jx + 0.5 * fx) * inv, (jy + 0.5 * fy) * inv) } else { (jx * inv, jy * inv) };
        let usq = 1.5 * (ux * ux + uy * uy);
        let (wp, wm) = if LES {
            // Non-equilibrium momentum flux Π = Σ c c (f − f_eq) + ½(F u + u F) (the forcing's
            // share of the stress, Krüger et al. 2017, The Lattice Boltzmann Method, ch. 6); Σ c_x² w = ⅓ cancels the shift.
            let third = drho * (1.0 / 3.0);
            let mut pxx = f1 + f3 + f5 + f6 + f7 + f8 - third - rho * ux * ux;
            let mut pyy = f2 + f4 + f5 + f6 + f7 + f8 - third - rho * uy * uy;
            let mut pxy = f5 - f6 + f7 - f8 - rho * ux * uy;
            if FORCED {
                pxx += fx * ux;
                pyy += fy * uy;
                pxy += 0.5 * (fx * uy + fy * ux);
            }
            let flux = (pxx * pxx + pyy * pyy + 2.0 * pxy * pxy).sqrt();
            let omega = subgrid.rate(flux * inv, sponge[k]) * relax[k];
            (omega, omega)
        } else {
            (omega_plus * relax[k], omega_minus * relax[k])
        };
        let (hp, hm) = (0.5 * wp, 0.5 * wm);
        let base = drho - rho * usq;
        let (e1, e2) = (wp * W1 * base, wp * W2 * base);
        let quadratic = wp * 4.5 * rho;
        let (q1, q2) = (W1 * quadratic, W2 * quadratic);
        let linear = wm * 3.0 * rho;
        let (l1, l2) = (W1 * linear, W2 * linear);
        // (1 − ω⁻/2)·3 for fluid, 0 elsewhere.
        let source = (1.0 - 0.5 * wm) * 3.0 * relax[k];
        let pair = |a: f32, b: f32, e: f32, q: f32, l: f32, w: f32, cu: f32, fc: f32| {
            let even = hp * (a + b) - (e + q * cu * cu);
            let mut odd = hm * (a - b) - l * cu;
            if FORCED {
                odd -= source * w * fc;
            }
            (a - even - odd, b - even + odd)
        };
        let g0 = f0 - wp * (f0 - W0 * base);
        let (g1, g3) = pair(f1, f3, e1, q1, l1, W1, ux, fx);
        let (g2, g4) = pair(f2, f4, e1, q1, l1, W1, uy, fy);
        let (g5, g7) = pair(f5, f7, e2, q2, l2, W2, ux + uy, fx + fy);
        let (g6, g8) = pair(f6, f8, e2, q2, l2, W2, uy - ux, fy - fx);
        r0[k] = g0;
        if ODD {
            (r1[k], r2[k], r3[k], r4[k], r5[k], r6[k], r7[k], r8[k]) = (g1, g2, g3, g4, g5, g6, g7, g8);
        } else {
            (r3[k], r4[k], r1[k], r2[k], r7[k], r8[k], r5[k], r6[k]) = (g1, g2, g3, g4, g5, g6, g7, g8);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::domain::Edge;
    use super::super::units::Collision;
    use super::*;

    /// Every level the CPU has, the generic one first.
    fn levels() -> Vec<Isa> {
        let mut levels = vec![Isa::Generic];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                levels.push(Isa::Avx2);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                levels.push(Isa::Avx512);
            }
        }
        levels
    }

    /// A channel with every node kind: an open east edge, a moving-wall west inlet, periodic
    /// south and north edges, a solid block, a fan inlet; optionally a body force and the
    /// subgrid model.
    fn lattice(force: [f32; 2], smagorinsky: Option<f64>) -> Lattice {
        let (nx, ny) = (37, 23);
        let mut domain = Domain::new(nx, ny, [Edge::Wall { ux: 0.05, uy: 0.0 }, Edge::Open, Edge::Periodic, Edge::Periodic]);
        for (i, j) in (12..17).flat_map(|i| (8..13).map(move |j| (i, j))) {
            domain.set_interior(i, j, Node::Solid { ux: 0.0, uy: 0.0 });
        }
        domain.set_interior(25, 3, Node::Inlet { ux: 0.0, uy: 0.04, fan: 0 });
        domain.force = force;
        let collision = if smagorinsky.is_some() { Collision::Bgk } else { Collision::Trt };
        let params = LatticeParams::new(collision, 0.05, 80.0, 10.0, 3.0 / 16.0, smagorinsky).unwrap();
        Lattice::new(&domain, &params)
    }

    /// Bits of the populations after `steps`, on `isa` with `threads` threads.
    fn run(isa: Isa, threads: usize, force: [f32; 2], smagorinsky: Option<f64>, steps: u64) -> Vec<u32> {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut lattice = lattice(force, smagorinsky);
            lattice.isa = isa;
            lattice.advance(steps);
            lattice.f.iter().map(|v| v.to_bits()).collect()
        })
    }

    /// Samples in one region are the same steps as plain advancing; each sample sees every band's
    /// read in row order at its own step, and `Break` ends the run after that sample.
    #[test]
    fn sampling_steps_like_advancing_and_stops_where_asked() {
        let bits = |l: &Lattice| l.f.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut plain = lattice([0.0, 0.0], None);
                plain.advance(20);
                let mut sampled = lattice([0.0, 0.0], None);
                let mut seen = Vec::new();
                let run = sampled.sampled(
                    4,
                    5,
                    |rows, _| rows,
                    |_, step, bands| {
                        seen.push((step, bands));
                        ControlFlow::Continue(())
                    },
                );
                assert_eq!((run, sampled.steps), (5, 20));
                assert!(bits(&sampled) == bits(&plain), "{threads} threads");
                let steps: Vec<u64> = seen.iter().map(|(s, _)| *s).collect();
                assert_eq!(steps, [4, 8, 12, 16, 20]);
                // The bands tile the 23 interior rows in order.
                let rows: Vec<usize> = seen[0].1.iter().flat_map(|r| r.clone()).collect();
                assert_eq!(rows, (0..23).collect::<Vec<_>>());
                let mut stopped = lattice([0.0, 0.0], None);
                let run = stopped.sampled(4, 5, |_, _| (), |_, step, _| if step == 8 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) });
                let mut eight = lattice([0.0, 0.0], None);
                eight.advance(8);
                assert_eq!((run, stopped.steps), (2, 8));
                assert!(bits(&stopped) == bits(&eight));
            });
        }
    }

    /// Same bits on every instruction-set level and thread count, for each monomorphised sweep
    /// (forced or not, with the subgrid model or not), over an odd number of steps so both
    /// parities and an unfinished pair are in.
    #[test]
    fn every_level_and_thread_count_gives_the_same_bits() {
        for (force, smagorinsky) in [([0.0, 0.0], None), ([1e-6, -2e-6], None), ([0.0, 0.0], Some(0.17)), ([1e-6, 0.0], Some(0.17))] {
            let reference = run(Isa::Generic, 1, force, smagorinsky, 41);
            assert!(reference.iter().any(|&b| b != 0), "the flow moved");
            for isa in levels() {
                for threads in [1, 2, 5] {
                    assert!(
                        run(isa, threads, force, smagorinsky, 41) == reference,
                        "{isa:?}, {threads} threads, force {force:?}, LES {smagorinsky:?}"
                    );
                }
            }
        }
    }
}
