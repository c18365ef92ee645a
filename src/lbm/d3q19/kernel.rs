//! The CPU D3Q19 kernel: the 2-D kernel's scheme (`crate::lbm::kernel`) in three dimensions.
//!
//! - **AA pattern** (Bailey et al. 2009): one lattice, streamed in place. Even steps are local
//!   (each node reads its own slots and writes the post-collision populations back
//!   direction-swapped); odd steps read the neighbours' swapped slots and write the results
//!   into the neighbours' slots ahead. Each node touches only its own 19 slots in either
//!   parity, so rows never race, and after an even step count slot `A[q][x]` holds `f_q(x)`.
//! - **Layout**: a row is a line along x at one (y, z); each row holds its 19 populations as 19
//!   contiguous runs, `f[((pk·(ny + 2) + pj)·19 + q)·(nx + 2) + pi]`, in f32 or 16 bits
//!   ([`Storage`]; every function that touches slots is generic over the stored type).
//! - **Tiles**: the sweep copies 16 cells of the 19 runs into a small array, collides them
//!   there and copies them back. Nineteen distinct output slices defeat the vectoriser's alias
//!   checks; one local tile has none, and it stays in L1, so the copies cost little next to the
//!   memory traffic (measured in `wespr bench lbm`).
//! - **Collision**: TRT (BGK when both rates agree) with the body force's odd source term, or
//!   BGK at each cell's Smagorinsky rate; every variant monomorphised, so the cell loop carries
//!   no branch. Non-fluid nodes are swept too with relaxation masked to zero; the boundary
//!   passes then set exactly the slots fluid nodes read next.
//! - **Boundaries**: halfway bounce-back (moving walls add 6wρ c·u_w), inlets (equilibrium at
//!   the outlet's velocity), open faces (equilibrium at ρ = 1 with the outward part of the
//!   neighbour's velocity), periodic copies; each a precomputed list of slots.

use std::ops::{ControlFlow, Range};

use half::f16;

use super::domain::{Domain3, Node3};
use super::storage::{MAX_RUN, Population, Slots, Storage};
use super::{C, OPPOSITE, W, W0, W1, W2, moments, shifted_equilibrium};
use crate::lbm::inlet_turbulence::{GustTable, InletGusts};
use crate::lbm::kernel::Isa;
use crate::lbm::team::{SpinBarrier, band, rounds};
use crate::lbm::units::{LatticeParams, Subgrid};

/// Bytes held per node: one lattice of 19 populations and the f32 relaxation flag.
pub const fn bytes_per_node(storage: Storage) -> usize {
    19 * storage.bytes() + 4
}

/// Cells collided together, the width of one AVX-512 vector of f32.
const TILE: usize = 16;
const _: () = assert!(TILE <= MAX_RUN);

#[derive(Debug, Clone, Copy)]
struct Bounce {
    wall: u32,
    fluid: u32,
    add: f32,
}

#[derive(Debug, Clone, Copy)]
struct InletSlot {
    slot: u32,
    q: u8,
    fan: u16,
    u: [f32; 3],
}

impl InletSlot {
    #[inline(always)]
    fn value(&self, gusts: &[[f32; 2]]) -> f32 {
        let u = if gusts.is_empty() { self.u } else { gusted(self.u, gusts[self.fan as usize]) };
        shifted_equilibrium(self.q as usize, 1.0, u)
    }
}

/// The outlet velocity `u` under its fan's scaled fluctuation `[a, b]`: a·u along the jet and
/// b·|u_h| across it, horizontally (the 2-D inlets' rule, `crate::lbm::inlet_turbulence`).
#[inline(always)]
fn gusted(u: [f32; 3], [a, b]: [f32; 2]) -> [f32; 3] {
    [u[0] + a * u[0] - b * u[1], u[1] + a * u[1] + b * u[0], u[2] + a * u[2]]
}

#[derive(Debug, Clone, Copy)]
struct OpenGhost {
    ghost: [usize; 3],
    neighbour: [usize; 3],
    /// Outward unit normal (diagonal at edges and corners); zero when the neighbour is not fluid.
    normal: [f32; 3],
    /// Bit q set when ghost + c_q is a fluid node.
    feeds: u32,
}

#[derive(Clone, Copy)]
struct Rates {
    omega_plus: f32,
    omega_minus: f32,
    force: [f32; 3],
    subgrid: Subgrid,
}

pub struct Lattice3 {
    nx: usize,
    ny: usize,
    nz: usize,
    width: usize,
    height: usize,
    f: Slots,
    relax: Vec<f32>,
    sponge: Vec<f32>,
    steps: u64,
    bounce: Vec<Bounce>,
    open: Vec<OpenGhost>,
    copies: [Vec<(u32, u32)>; 2],
    inlets: [Vec<InletSlot>; 2],
    gusts: Option<InletGusts>,
    gust_table: GustTable,
    omega_plus: f32,
    omega_minus: f32,
    force: [f32; 3],
    subgrid: Option<Subgrid>,
    isa: Isa,
}

/// Slot of direction q at padded node (pi, pj, pk).
#[inline(always)]
fn pop(width: usize, height: usize, [pi, pj, pk]: [usize; 3], q: usize) -> usize {
    ((pk * height + pj) * 19 + q) * width + pi
}

fn shifted(p: [usize; 3], q: usize) -> [usize; 3] {
    std::array::from_fn(|d| (p[d] as isize + C[q][d] as isize) as usize)
}

impl Lattice3 {
    /// A lattice at rest (ρ = 1, u = 0).
    pub fn new(domain: &Domain3, params: &LatticeParams) -> Lattice3 {
        let (nx, ny, nz) = (domain.nx, domain.ny, domain.nz);
        let [width, height, depth] = domain.padded();
        let relax = domain.nodes.iter().map(|n| if *n == Node3::Fluid { 1.0 } else { 0.0 }).collect();
        let fluid_at = |p: [isize; 3]| {
            (0..3).all(|d| p[d] >= 0 && (p[d] as usize) < [width, height, depth][d])
                && domain.node(p[0] as usize, p[1] as usize, p[2] as usize) == Node3::Fluid
        };
        let feeds = |p: [usize; 3]| (1..19).filter(move |&q| fluid_at(std::array::from_fn(|d| p[d] as isize + C[q][d] as isize)));
        let slot = |p: [usize; 3], q: usize| pop(width, height, p, q) as u32;
        let (mut bounce, mut open) = (Vec::new(), Vec::new());
        let (mut copies, mut inlets) = ([Vec::new(), Vec::new()], [Vec::new(), Vec::new()]);
        let mut fans = 0;
        for pk in 0..depth {
            for pj in 0..height {
                for pi in 0..width {
                    let p = [pi, pj, pk];
                    match domain.node(pi, pj, pk) {
                        Node3::Fluid => {}
                        Node3::Solid { u } => {
                            for q in feeds(p) {
                                let cu: f32 = (0..3).map(|d| C[q][d] as f32 * u[d]).sum();
                                bounce.push(Bounce { wall: slot(p, OPPOSITE[q]), fluid: slot(shifted(p, q), q), add: 6.0 * W[q] * cu });
                            }
                        }
                        Node3::Inlet { u, fan } => {
                            fans = fans.max(fan as usize + 1);
                            let entry = |slot: u32, q: usize| InletSlot { slot, q: q as u8, fan, u };
                            inlets[0].extend((0..19).map(|q| entry(slot(p, OPPOSITE[q]), q)));
                            for q in feeds(p) {
                                inlets[1].push(entry(slot(shifted(p, q), q), q));
                            }
                        }
                        Node3::Open => {
                            let neighbour = [pi.clamp(1, nx), pj.clamp(1, ny), pk.clamp(1, nz)];
                            let fluid = if domain.node(neighbour[0], neighbour[1], neighbour[2]) == Node3::Fluid { 1.0 } else { 0.0 };
                            let out: [f32; 3] = std::array::from_fn(|d| p[d] as f32 - neighbour[d] as f32);
                            let length = (out[0] * out[0] + out[1] * out[1] + out[2] * out[2]).sqrt();
                            let feeds = feeds(p).fold(0u32, |bits, q| bits | (1 << q));
                            open.push(OpenGhost { ghost: p, neighbour, normal: out.map(|o| fluid * o / length), feeds });
                        }
                        Node3::Periodic => {
                            let wrap = |p: usize, n: usize| {
                                if p == 0 {
                                    n
                                } else if p == n + 1 {
                                    1
                                } else {
                                    p
                                }
                            };
                            let source = [wrap(pi, nx), wrap(pj, ny), wrap(pk, nz)];
                            copies[0].extend((0..19).map(|q| (slot(p, q), slot(source, q))));
                            for q in feeds(p) {
                                copies[1].push((slot(shifted(p, q), q), slot(shifted(source, q), q)));
                            }
                        }
                    }
                }
            }
        }
        // Each list in the order of the rows it writes, so that every thread's share is a
        // contiguous run (see `boundaries`).
        let row = |slot: u32| slot as usize / (19 * width);
        bounce.sort_by_key(|b| row(b.wall));
        open.sort_by_key(|g| g.ghost[2] * height + g.ghost[1]);
        copies.iter_mut().for_each(|list| list.sort_by_key(|&(to, _)| row(to)));
        inlets.iter_mut().for_each(|list| list.sort_by_key(|i| row(i.slot)));
        let subgrid = Subgrid::of(params);
        let sponge = subgrid.map_or_else(Vec::new, |s| domain.sponge_tau0(s.tau0));
        Lattice3 {
            nx,
            ny,
            nz,
            width,
            height,
            f: Slots::zeroed(domain.storage, 19 * width * height * depth),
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

    pub fn dims(&self) -> [usize; 3] {
        [self.nx, self.ny, self.nz]
    }

    /// Interior rows (lines along x), z-major: row r is (j, k) = (r mod ny, r div ny).
    pub fn rows(&self) -> usize {
        self.ny * self.nz
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    pub fn advance(&mut self, n: u64) {
        self.sampled(n, 1, |_, _| (), |_, _, _| ControlFlow::Continue(()));
    }

    /// `samples` times: `every` steps, then `read(rows, lattice)` on each thread for its band
    /// of interior rows, then `after(lattice, step, reads)` on the caller's thread with each
    /// band's result in row order; `Break` ends the run after that sample. The 2-D kernel's
    /// contract (`crate::lbm::kernel::Lattice::sampled`), over rows of both y and z.
    pub fn sampled<R: Send>(
        &mut self,
        every: u64,
        samples: u64,
        read: impl Fn(Range<usize>, &Lattice3) -> R + Sync,
        mut after: impl FnMut(&Lattice3, u64, Vec<R>) -> ControlFlow<()>,
    ) -> u64 {
        let threads = rayon::current_num_threads().clamp(1, self.rows());
        let first_step = self.steps;
        let mut table = std::mem::take(&mut self.gust_table);
        table.draw(self.gusts.as_mut(), every * samples);
        let base = Shared::of(&mut self.f);
        let this = &*self;
        // Sample k of thread t's band: its steps, then its read.
        let sample = |t: usize, k: u64, barrier: &SpinBarrier| {
            let rows = band(this.rows(), t, threads);
            for s in k * every..(k + 1) * every {
                let odd = (first_step + s) % 2 == 1;
                match base {
                    Shared::F32(base) => this.step(base, rows.clone(), t, threads, odd, table.at(s), barrier),
                    Shared::F16(base) => this.step(base, rows.clone(), t, threads, odd, table.at(s), barrier),
                }
            }
            read(rows, this)
        };
        let run = rounds(threads, samples, sample, |k, bands| after(this, first_step + (k + 1) * every, bands));
        self.steps += run * every;
        self.gust_table = table;
        run
    }

    /// Padded row index of interior row r.
    fn padded_row(&self, r: usize) -> usize {
        (r / self.ny + 1) * self.height + r % self.ny + 1
    }

    /// One step of thread `t`'s band `rows`: its sweep, then (after every band's) its share of
    /// the boundary passes.
    #[allow(clippy::too_many_arguments)]
    fn step<P: Population>(
        &self,
        base: SharedSlots<P>,
        rows: Range<usize>,
        t: usize,
        threads: usize,
        odd: bool,
        gusts: &[[f32; 2]],
        barrier: &SpinBarrier,
    ) {
        self.sweep(base, rows, odd);
        barrier.wait();
        self.boundaries(base, t, threads, odd, gusts);
        barrier.wait();
    }

    /// Collides and streams interior rows `rows`.
    fn sweep<P: Population>(&self, base: SharedSlots<P>, rows: Range<usize>, odd: bool) {
        let rates =
            Rates { omega_plus: self.omega_plus, omega_minus: self.omega_minus, force: self.force, subgrid: self.subgrid.unwrap_or_default() };
        let (width, nx) = (self.width, self.nx);
        for r in rows {
            let row = self.padded_row(r);
            // SAFETY: an even step touches only this row's own slots; an odd step touches, per
            // run q, row (pj + c_q.y, pk + c_q.z) at columns 1 + c_q.x ..= nx + c_q.x. The pair
            // (that row − c_q, q) identifies this row, so no two rows share a slot, and the
            // ghost layer keeps every offset in the buffer. Boundary passes run between sweeps.
            let runs = unsafe { base.runs(width, self.height, nx, row, odd) };
            let cells = row * width + 1..row * width + 1 + nx;
            let sponge = if self.sponge.is_empty() { &[][..] } else { &self.sponge[cells.clone()] };
            self.isa_sweep(runs, &self.relax[cells], sponge, rates, odd);
        }
    }

    fn isa_sweep<P: Population>(&self, runs: [&mut [P]; 19], relax: &[f32], sponge: &[f32], rates: Rates, odd: bool) {
        let les = self.subgrid.is_some();
        let forced = self.force != [0.0; 3];
        macro_rules! level {
            ($row:ident, $hw:literal) => {
                match (odd, les, forced) {
                    (false, false, false) => $row::<P, $hw, false, false, false>(runs, relax, sponge, rates),
                    (true, false, false) => $row::<P, $hw, true, false, false>(runs, relax, sponge, rates),
                    (false, true, false) => $row::<P, $hw, false, true, false>(runs, relax, sponge, rates),
                    (true, true, false) => $row::<P, $hw, true, true, false>(runs, relax, sponge, rates),
                    (false, false, true) => $row::<P, $hw, false, false, true>(runs, relax, sponge, rates),
                    (true, false, true) => $row::<P, $hw, true, false, true>(runs, relax, sponge, rates),
                    (false, true, true) => $row::<P, $hw, false, true, true>(runs, relax, sponge, rates),
                    (true, true, true) => $row::<P, $hw, true, true, true>(runs, relax, sponge, rates),
                }
            };
        }
        match self.isa {
            Isa::Generic => level!(collide_row, false),
            // SAFETY: `Isa::detect` chose these levels only where the CPU reports the features.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { level!(collide_row_avx2, true) },
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { level!(collide_row_avx512, true) },
        }
    }

    /// Thread `t`'s share of every boundary list: the entries writing in its band of padded
    /// rows (the ghost rows and planes between bands go to the band that follows them, the
    /// last ones to the last band). Each entry writes its own slot, and no entry reads a slot
    /// another writes (ghost, wall and fed-fluid slots are disjoint by node kind), so the
    /// shares need no order among themselves.
    fn boundaries<P: Population>(&self, f: SharedSlots<P>, t: usize, threads: usize, odd: bool, gusts: &[[f32; 2]]) {
        let (width, height) = (self.width, self.height);
        let rows = band(self.rows(), t, threads);
        let first = if t == 0 { 0 } else { self.padded_row(rows.start) };
        let last = if t + 1 == threads { usize::MAX } else { self.padded_row(rows.end) };
        let row = |slot: u32| slot as usize / (19 * width);
        fn share<T>(list: &[T], first: usize, last: usize, row: impl Fn(&T) -> usize) -> &[T] {
            let (from, to) = (list.partition_point(|e| row(e) < first), list.partition_point(|e| row(e) < last));
            &list[from..to]
        }
        let force = self.force;
        // SAFETY (all lists): slots are in bounds by construction in `new`; the disjointness
        // above means no slot is written by one thread while another touches it.
        for g in share(&self.open, first, last, |g| g.ghost[2] * height + g.ghost[1]) {
            let h: [f32; 19] = std::array::from_fn(|p| unsafe {
                if odd { f.get(pop(width, height, shifted(g.neighbour, p), p)) } else { f.get(pop(width, height, g.neighbour, OPPOSITE[p])) }
            });
            let (rho, u) = moments(&h);
            // Post-collision momentum holds the step's whole force impulse: take half back.
            let u: [f32; 3] = std::array::from_fn(|d| u[d] - 0.5 * force[d] / rho);
            let outward = (u[0] * g.normal[0] + u[1] * g.normal[1] + u[2] * g.normal[2]).max(0.0);
            let u = g.normal.map(|n| outward * n);
            for (q, &opposite) in OPPOSITE.iter().enumerate() {
                let feq = shifted_equilibrium(q, 1.0, u);
                if !odd {
                    unsafe { f.set(pop(width, height, g.ghost, opposite), feq) };
                } else if g.feeds & (1 << q) != 0 {
                    unsafe { f.set(pop(width, height, shifted(g.ghost, q), q), feq) };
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
        for &(to, from) in share(&self.copies[parity], first, last, |&(to, _)| row(to)) {
            unsafe { f.set(to as usize, f.get(from as usize)) };
        }
        for inlet in share(&self.inlets[parity], first, last, |i| row(i.slot)) {
            unsafe { f.set(inlet.slot as usize, inlet.value(gusts)) };
        }
    }

    /// Density and velocity of interior row `r` (see [`Lattice3::rows`]) into `rho` and `u`
    /// (each of length nx), in the canonical state (an even step count; inside
    /// [`Lattice3::sampled`] the caller knows it is).
    pub(super) fn canonical_row_moments(&self, r: usize, rho: &mut [f32], u: [&mut [f32]; 3]) {
        match &self.f {
            Slots::F32(f) => self.row_moments(f, r, rho, u),
            Slots::F16(f) => self.row_moments(f, r, rho, u),
        }
    }

    fn row_moments<P: Population>(&self, f: &[P], r: usize, rho: &mut [f32], u: [&mut [f32]; 3]) {
        let (width, nx) = (self.width, self.nx);
        let base = self.padded_row(r) * 19 * width + 1;
        let h: [&[P]; 19] = std::array::from_fn(|q| &f[base + q * width..][..nx]);
        let [ux, uy, uz] = u;
        let [fx, fy, fz] = self.force;
        let mut tile = [[0.0f32; TILE]; 19];
        for start in (0..nx).step_by(TILE) {
            let len = TILE.min(nx - start);
            for q in 0..19 {
                P::load_run::<false>(&h[q][start..start + len], &mut tile[q][..len]);
            }
            for i in start..start + len {
                let f: [f32; 19] = std::array::from_fn(|q| tile[q][i - start]);
                let r = 1.0 + f.iter().sum::<f32>();
                let inv = 1.0 / r;
                let [jx, jy, jz] = momentum(&f);
                rho[i] = r;
                // Pre-collision populations: the physical velocity adds half the force impulse.
                ux[i] = (jx + 0.5 * fx) * inv;
                uy[i] = (jy + 0.5 * fy) * inv;
                uz[i] = (jz + 0.5 * fz) * inv;
            }
        }
    }

    /// Density and velocity of interior node (i, j, k).
    pub fn macroscopic(&self, i: usize, j: usize, k: usize) -> (f32, [f32; 3]) {
        assert!(self.steps.is_multiple_of(2), "moments are read in the canonical state (an even step count)");
        let h: [f32; 19] = std::array::from_fn(|q| self.f.get(pop(self.width, self.height, [i + 1, j + 1, k + 1], q)));
        let (rho, u) = moments(&h);
        (rho, std::array::from_fn(|d| u[d] + 0.5 * self.force[d] / rho))
    }

    /// Sets every interior fluid node to the equilibrium at `rho(i, j, k)`, `u(i, j, k)`
    /// (analytic initial states of validation cases).
    pub fn initialise(&mut self, state: impl Fn(usize, usize, usize) -> (f32, [f32; 3])) {
        assert!(self.steps.is_multiple_of(2), "the state is set in the canonical state (an even step count)");
        for k in 0..self.nz {
            for j in 0..self.ny {
                for i in 0..self.nx {
                    let (rho, u) = state(i, j, k);
                    for q in 0..19 {
                        self.f.set(pop(self.width, self.height, [i + 1, j + 1, k + 1], q), shifted_equilibrium(q, rho, u));
                    }
                }
            }
        }
    }
}

/// Σ c f of shifted populations, as explicit sums (no multiplications by zero).
#[inline(always)]
fn momentum(f: &[f32; 19]) -> [f32; 3] {
    [
        (f[1] - f[2]) + (f[7] - f[8]) + (f[9] - f[10]) + (f[11] - f[12]) + (f[13] - f[14]),
        (f[3] - f[4]) + (f[7] - f[8]) - (f[9] - f[10]) + (f[15] - f[16]) + (f[17] - f[18]),
        (f[5] - f[6]) + (f[11] - f[12]) - (f[13] - f[14]) + (f[15] - f[16]) - (f[17] - f[18]),
    ]
}

/// The lattice buffer shared by the row tasks of one sweep, which touch disjoint slots.
struct SharedSlots<P>(*mut P, usize);

impl<P> Clone for SharedSlots<P> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<P> Copy for SharedSlots<P> {}

// SAFETY: only used inside `Lattice3::sampled`, whose threads touch disjoint slots between
// barriers (see `sweep` and `boundaries`).
unsafe impl<P> Send for SharedSlots<P> {}
unsafe impl<P> Sync for SharedSlots<P> {}

/// [`SharedSlots`] of either storage.
#[derive(Clone, Copy)]
enum Shared {
    F32(SharedSlots<f32>),
    F16(SharedSlots<f16>),
}

impl Shared {
    fn of(slots: &mut Slots) -> Shared {
        match slots {
            Slots::F32(f) => Shared::F32(SharedSlots(f.as_mut_ptr(), f.len())),
            Slots::F16(f) => Shared::F16(SharedSlots(f.as_mut_ptr(), f.len())),
        }
    }
}

impl<P: Population> SharedSlots<P> {
    /// # Safety
    /// `k` in bounds, and no other thread writing slot `k` now.
    #[inline(always)]
    unsafe fn get(self, k: usize) -> f32 {
        debug_assert!(k < self.1);
        unsafe { (*self.0.add(k)).load() }
    }

    /// # Safety
    /// `k` in bounds, and no other thread reading or writing slot `k` now.
    #[inline(always)]
    unsafe fn set(self, k: usize, value: f32) {
        debug_assert!(k < self.1);
        unsafe { *self.0.add(k) = P::store(value) }
    }

    /// The 19 runs padded row `row` reads and writes in this step's parity.
    ///
    /// # Safety
    /// No other live reference may touch these slots; `Lattice3::sweep` guarantees it.
    unsafe fn runs<'a>(self, width: usize, height: usize, nx: usize, row: usize, odd: bool) -> [&'a mut [P]; 19] {
        std::array::from_fn(|q| {
            let (target, column) =
                if odd { (row as isize + C[q][1] as isize + C[q][2] as isize * height as isize, 1 + C[q][0] as isize) } else { (row as isize, 1) };
            let start = (target as usize * 19 + q) * width + column as usize;
            assert!(start + nx <= self.1);
            // SAFETY: in bounds (asserted) and exclusive for this row (the caller's contract).
            unsafe { std::slice::from_raw_parts_mut(self.0.add(start), nx) }
        })
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,f16c")]
fn collide_row_avx2<P: Population, const F16C: bool, const ODD: bool, const LES: bool, const FORCED: bool>(
    runs: [&mut [P]; 19],
    relax: &[f32],
    sponge: &[f32],
    rates: Rates,
) {
    collide_row::<P, F16C, ODD, LES, FORCED>(runs, relax, sponge, rates)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,f16c")]
fn collide_row_avx512<P: Population, const F16C: bool, const ODD: bool, const LES: bool, const FORCED: bool>(
    runs: [&mut [P]; 19],
    relax: &[f32],
    sponge: &[f32],
    rates: Rates,
) {
    collide_row::<P, F16C, ODD, LES, FORCED>(runs, relax, sponge, rates)
}

/// One row, tile by tile: gather the populations into direction order (even: run q holds
/// f_q; odd: run opp(q) does), collide, scatter (even: g_q to run opp(q); odd: to run q).
#[inline(always)]
fn collide_row<P: Population, const F16C: bool, const ODD: bool, const LES: bool, const FORCED: bool>(
    runs: [&mut [P]; 19],
    relax: &[f32],
    sponge: &[f32],
    rates: Rates,
) {
    let n = relax.len();
    let mut tile = [[0.0f32; TILE]; 19];
    let (mut mask, mut layer) = ([0.0f32; TILE], [0.0f32; TILE]);
    let mut start = 0;
    while start < n {
        let len = TILE.min(n - start);
        for q in 0..19 {
            let from = if ODD { OPPOSITE[q] } else { q };
            P::load_run::<F16C>(&runs[from][start..start + len], &mut tile[q][..len]);
        }
        mask[..len].copy_from_slice(&relax[start..start + len]);
        mask[len..].fill(0.0);
        if LES {
            layer[..len].copy_from_slice(&sponge[start..start + len]);
        }
        collide_tile::<LES, FORCED>(&mut tile, &mask, &layer, rates);
        for q in 0..19 {
            let to = if ODD { q } else { OPPOSITE[q] };
            P::store_run::<F16C>(&tile[q][..len], &mut runs[to][start..start + len]);
        }
        start += len;
    }
}

/// Relaxes a tile in direction order. Per opposite pair (a along c, b against it, weight w,
/// cu = c·u), TRT is a' = a − e − o, b' = b − e + o with the even part
/// e = ω⁺(½(a + b) − w(δρ + ρ(4.5 cu² − 1.5 u²))) and the odd part
/// o = ω⁻(½(a − b) − 3wρ cu) − (1 − ω⁻/2)·3w c·F; the rest population relaxes at ω⁺. With
/// `LES`, both rates are the cell's Smagorinsky rate from its non-equilibrium momentum flux
/// Π = Σ c c (f − f_eq) + ½(F u + u F) ([`Subgrid`]). The same scheme as the 2-D kernel.
#[inline(always)]
fn collide_tile<const LES: bool, const FORCED: bool>(tile: &mut [[f32; TILE]; 19], relax: &[f32; TILE], sponge: &[f32; TILE], rates: Rates) {
    let Rates { omega_plus, omega_minus, force, subgrid } = rates;
    let [fx, fy, fz] = if FORCED { force } else { [0.0; 3] };
    for k in 0..TILE {
        let f: [f32; 19] = std::array::from_fn(|q| tile[q][k]);
        let drho = f.iter().sum::<f32>();
        let rho = 1.0 + drho;
        let inv = 1.0 / rho;
        let [jx, jy, jz] = momentum(&f);
        let u = if FORCED { [(jx + 0.5 * fx) * inv, (jy + 0.5 * fy) * inv, (jz + 0.5 * fz) * inv] } else { [jx * inv, jy * inv, jz * inv] };
        let [ux, uy, uz] = u;
        let usq = 1.5 * (ux * ux + uy * uy + uz * uz);
        let (wp, wm) = if LES {
            let third = drho * (1.0 / 3.0);
            let mut pxx = (f[1] + f[2]) + (f[7] + f[8]) + (f[9] + f[10]) + (f[11] + f[12]) + (f[13] + f[14]) - third - rho * ux * ux;
            let mut pyy = (f[3] + f[4]) + (f[7] + f[8]) + (f[9] + f[10]) + (f[15] + f[16]) + (f[17] + f[18]) - third - rho * uy * uy;
            let mut pzz = (f[5] + f[6]) + (f[11] + f[12]) + (f[13] + f[14]) + (f[15] + f[16]) + (f[17] + f[18]) - third - rho * uz * uz;
            let mut pxy = (f[7] + f[8]) - (f[9] + f[10]) - rho * ux * uy;
            let mut pxz = (f[11] + f[12]) - (f[13] + f[14]) - rho * ux * uz;
            let mut pyz = (f[15] + f[16]) - (f[17] + f[18]) - rho * uy * uz;
            if FORCED {
                pxx += fx * ux;
                pyy += fy * uy;
                pzz += fz * uz;
                pxy += 0.5 * (fx * uy + fy * ux);
                pxz += 0.5 * (fx * uz + fz * ux);
                pyz += 0.5 * (fy * uz + fz * uy);
            }
            let flux = (pxx * pxx + pyy * pyy + pzz * pzz + 2.0 * (pxy * pxy + pxz * pxz + pyz * pyz)).sqrt();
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
        let source = (1.0 - 0.5 * wm) * 3.0 * relax[k];
        let cu = [ux, uy, uz, ux + uy, ux - uy, ux + uz, ux - uz, uy + uz, uy - uz];
        let cf = [fx, fy, fz, fx + fy, fx - fy, fx + fz, fx - fz, fy + fz, fy - fz];
        tile[0][k] = f[0] - wp * (f[0] - W0 * base);
        for p in 0..9 {
            let (e, q, l, w) = if p < 3 { (e1, q1, l1, W1) } else { (e2, q2, l2, W2) };
            let (a, b) = (f[2 * p + 1], f[2 * p + 2]);
            let even = hp * (a + b) - (e + q * cu[p] * cu[p]);
            let mut odd = hm * (a - b) - l * cu[p];
            if FORCED {
                odd -= source * w * cf[p];
            }
            tile[2 * p + 1][k] = a - even - odd;
            tile[2 * p + 2][k] = b - even + odd;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::domain::Face;
    use super::*;
    use crate::lbm::units::Collision;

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

    /// A duct with every node kind: a moving-wall west face, an open east face, periodic
    /// south and north faces, a still floor and an open top, a solid block and an inlet.
    fn lattice(force: [f32; 3], smagorinsky: Option<f64>, storage: Storage) -> Lattice3 {
        let (nx, ny, nz) = (21, 9, 11);
        let faces = [Face::Wall { u: [0.0, 0.03, 0.0] }, Face::Open, Face::Periodic, Face::Periodic, Face::STILL_WALL, Face::Open];
        let mut domain = Domain3::new(nx, ny, nz, faces);
        for (i, j, k) in (8..12).flat_map(|i| (3..6).flat_map(move |j| (0..4).map(move |k| (i, j, k)))) {
            domain.set_interior(i, j, k, Node3::Solid { u: [0.0; 3] });
        }
        domain.set_interior(3, 4, 5, Node3::Inlet { u: [0.04, 0.0, 0.01], fan: 0 });
        domain.force = force;
        domain.storage = storage;
        domain.sponge_cells = if smagorinsky.is_some() { 3 } else { 0 };
        let collision = if smagorinsky.is_some() { Collision::Bgk } else { Collision::Trt };
        let params = LatticeParams::new(collision, 0.05, 40.0, 10.0, 3.0 / 16.0, smagorinsky).unwrap();
        Lattice3::new(&domain, &params)
    }

    fn run(isa: Isa, threads: usize, force: [f32; 3], smagorinsky: Option<f64>, storage: Storage, steps: u64) -> Vec<u32> {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut lattice = lattice(force, smagorinsky, storage);
            lattice.isa = isa;
            lattice.advance(steps);
            lattice.f.bits()
        })
    }

    /// Same bits on every instruction-set level and thread count, for each monomorphised sweep
    /// and both storages, over an odd number of steps so both parities and an unfinished pair
    /// are in.
    #[test]
    fn every_level_and_thread_count_gives_the_same_bits() {
        for storage in [Storage::F32, Storage::F16] {
            for (force, smagorinsky) in [([0.0; 3], None), ([1e-6, -2e-6, 1e-6], None), ([0.0; 3], Some(0.17)), ([1e-6, 0.0, 0.0], Some(0.17))] {
                let reference = run(Isa::Generic, 1, force, smagorinsky, storage, 31);
                assert!(reference.iter().any(|&b| b != 0), "the flow moved");
                for isa in levels() {
                    for threads in [1, 2, 4] {
                        assert!(
                            run(isa, threads, force, smagorinsky, storage, 31) == reference,
                            "{isa:?}, {threads} threads, force {force:?}, LES {smagorinsky:?}, {storage:?}"
                        );
                    }
                }
            }
        }
    }

    /// In 16 bits the flow is the f32 flow to within half precision's rounding: the stored
    /// shifted populations carry 11 significant bits, so each step adds a relative error of
    /// about 2⁻¹² of a population's deviation, and the velocity after a few dozen steps
    /// stays within a few 10⁻³ of the f32 run's largest speed.
    #[test]
    fn sixteen_bits_follow_the_f32_flow() {
        let velocity = |storage| {
            let mut l = lattice([1e-6, 0.0, 0.0], None, storage);
            l.advance(40);
            let [nx, ny, nz] = l.dims();
            (0..nz)
                .flat_map(|k| (0..ny).flat_map(move |j| (0..nx).map(move |i| (i, j, k))))
                .map(|(i, j, k)| l.macroscopic(i, j, k).1)
                .collect::<Vec<_>>()
        };
        let (full, half) = (velocity(Storage::F32), velocity(Storage::F16));
        let peak = full.iter().map(|u| u.iter().map(|v| v * v).sum::<f32>().sqrt()).fold(0.0, f32::max);
        let worst = full.iter().zip(&half).map(|(a, b)| (0..3).map(|d| (a[d] - b[d]).abs()).fold(0.0, f32::max)).fold(0.0, f32::max);
        assert!(peak > 0.01, "the flow moved: {peak}");
        assert!(worst < 5e-3 * peak, "worst {worst} of peak {peak}");
    }

    /// A fluid at rest stays at rest (every boundary kind but the inlet keeps ρ = 1, u = 0),
    /// and mass is conserved in a closed periodic box under a uniform force's impulse.
    #[test]
    fn rest_stays_rest_and_a_closed_box_keeps_its_mass() {
        let params = LatticeParams::new(Collision::Trt, 0.05, 40.0, 10.0, 3.0 / 16.0, None).unwrap();
        let faces = [Face::Open, Face::Open, Face::Periodic, Face::Periodic, Face::STILL_WALL, Face::STILL_WALL];
        let mut still = Lattice3::new(&Domain3::new(8, 6, 5, faces), &params);
        still.advance(20);
        let Slots::F32(f) = &still.f else { unreachable!("the default storage is f32") };
        assert!(f.iter().all(|&v| v.abs() < 1e-7));
        let mut domain = Domain3::new(8, 6, 5, [Face::Periodic; 6]);
        domain.force = [1e-5, 0.0, 0.0];
        let mut boxed = Lattice3::new(&domain, &params);
        boxed.advance(100);
        let (mut mass, mut momentum) = (0.0f64, 0.0f64);
        for (i, j, k) in (0..8).flat_map(|i| (0..6).flat_map(move |j| (0..5).map(move |k| (i, j, k)))) {
            let (rho, u) = boxed.macroscopic(i, j, k);
            mass += rho as f64 - 1.0;
            momentum += (rho * u[0]) as f64;
        }
        assert!(mass.abs() < 1e-4, "mass drifted by {mass}");
        // 100 steps of force 1e-5 on 240 nodes: a momentum of 100.5 impulses (the half step).
        assert!((momentum / 240.0 - 100.5e-5).abs() < 1e-7, "momentum per node {}", momentum / 240.0);
    }
}
