//! The surface-mounted cube in a channel (issue 33's test of the 3-D LES around an obstacle):
//! a cube of side H on the floor of a channel 2H high, in the flow of Martinuzzi & Tropea 1993
//! (J. Fluids Eng. 115:85) at Re_H = U_b H/ν = 40 000 on the bulk velocity, solved with the
//! Smagorinsky LES and measured on the floor along the channel's centreline:
//!
//! - the horseshoe vortex's primary separation ahead of the front face, X_F/H = 1.04;
//! - the wake's reattachment behind the rear face, X_R/H = 1.61.
//!
//! Both are Martinuzzi & Tropea's oil-film figures, the ones the LES workshop on this flow
//! (Rodi, Ferziger, Breuer & Pourquié 1997, J. Fluids Eng. 119:248) compares its entries with.
//! The domain is that workshop's: 3H from the inlet to the cube, 6H behind it (here plus the
//! outlet's absorbing layer), 7H across with periodic sides.
//!
//! The inflow is the mean profile of a fully developed turbulent channel, the 1/7-power law
//! u/U_max = (d/H)^(1/7) at distance d from the nearer wall (Schlichting & Gersten, Boundary-Layer
//! Theory, 8th ed. 2000, §20.2), whose bulk velocity is 7/8 of U_max. The experiment's inflow
//! also carries the channel's turbulence; this one is steady (the solver's fluctuating inlets
//! are one gust per outlet, not a channel's eddies), so the approaching boundary layer is
//! calmer than the measured one.

use super::domain::{Domain3, Face, Node3};
use super::solver::{Solution3, solve3};
use super::storage::Storage;
use crate::lbm::solver::Control;
use crate::lbm::units::{Collision, LatticeParams, MAX_LATTICE_SPEED};

/// Re_H of Martinuzzi & Tropea 1993.
pub const REYNOLDS: f64 = 40_000.0;
/// Martinuzzi & Tropea 1993: separation ahead of the front face and reattachment behind the
/// rear face, in H.
pub const SEPARATION_H: f64 = 1.04;
pub const REATTACHMENT_H: f64 = 1.61;

/// The workshop's domain, in H (Rodi et al. 1997).
const UPSTREAM_H: usize = 3;
const DOWNSTREAM_H: usize = 6;
const SPAN_H: usize = 7;

/// Where the cube stands in a channel of `h`-cell cubes; cells are interior indices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CubeChannel {
    /// H in cells.
    pub h: usize,
    /// The outlet's absorbing layer, cells, beyond the workshop's 6H.
    pub sponge_cells: usize,
}

impl CubeChannel {
    pub fn dims(&self) -> [usize; 3] {
        [(UPSTREAM_H + 1 + DOWNSTREAM_H) * self.h + self.sponge_cells, SPAN_H * self.h, 2 * self.h]
    }

    /// The first cell column of the cube (its front face is this column's west side).
    fn front(&self) -> usize {
        UPSTREAM_H * self.h
    }

    /// The cube's span, centred (7H across leaves 3H each side).
    fn span(&self) -> std::ops::Range<usize> {
        let j0 = (SPAN_H - 1) / 2 * self.h;
        j0..j0 + self.h
    }

    /// The channel with the cube, a 1/7-law inlet of peak `u_max` on the west face, an open
    /// east face behind the absorbing layer, periodic sides, floor and ceiling still walls.
    pub fn domain(&self, u_max: f32) -> Domain3 {
        let [nx, ny, nz] = self.dims();
        let faces = [Face::Open, Face::Open, Face::Periodic, Face::Periodic, Face::STILL_WALL, Face::STILL_WALL];
        let mut d = Domain3::new(nx, ny, nz, faces);
        let h = self.h as f64;
        for k in 0..nz {
            // Walls lie halfway outside the outermost cells.
            let wall_distance = (k as f64 + 0.5).min(nz as f64 - k as f64 - 0.5);
            let u = u_max * (wall_distance / h).powf(1.0 / 7.0) as f32;
            for j in 0..ny {
                d.set(0, j + 1, k + 1, Node3::Inlet { u: [u, 0.0, 0.0], fan: 0 });
            }
        }
        for (i, j, k) in (self.front()..self.front() + self.h).flat_map(|i| self.span().flat_map(move |j| (0..self.h).map(move |k| (i, j, k)))) {
            d.set_interior(i, j, k, Node3::Solid { u: [0.0; 3] });
        }
        d.sponge_cells = self.sponge_cells;
        d
    }
}

/// The measured lengths, in H, and the run.
#[derive(Debug, Clone, PartialEq)]
pub struct CubeFlow {
    pub separation_h: f64,
    pub reattachment_h: f64,
    pub steps: u64,
    pub converged: bool,
    pub cells: [usize; 3],
}

/// The inlet's peak runs at the solver's fastest lattice speed, the bulk at 7/8 of it.
const U_MAX: f64 = MAX_LATTICE_SPEED;
const U_BULK: f64 = U_MAX * 7.0 / 8.0;

/// The run in flow-through times L/U_b of the whole channel: five to wash out the start from
/// rest, then batch means of half a flow-through each for ten more, converged once the mean's
/// relative standard error is 1 %.
pub fn control(channel: &CubeChannel) -> Control {
    let flow_through = (channel.dims()[0] as f64 / U_BULK).ceil() as u64;
    let window_steps = (flow_through / 2).next_multiple_of(10);
    Control {
        max_steps: 15 * 2 * window_steps,
        window_steps,
        sample_every: 10,
        tolerance: 0.01,
        spin_up_steps: Some(5 * 2 * window_steps),
        min_steps: 0,
    }
}

/// Solves the channel on cubes of `h` cells with the Smagorinsky LES at C_s `cs`, populations
/// stored as `storage` says, and measures it.
pub fn cube(h: usize, cs: f64, storage: Storage, on_step: &(dyn Fn(u64) + Sync)) -> Result<CubeFlow, String> {
    let channel = CubeChannel { h, sponge_cells: crate::lbm::field::OPEN_EDGE_SPONGE_CELLS };
    let params = LatticeParams::new(Collision::Bgk, U_BULK, REYNOLDS, h as f64, 3.0 / 16.0, Some(cs))?;
    let domain = Domain3 { storage, ..channel.domain(U_MAX as f32) };
    let solution = solve3(&domain, &params, &control(&channel), on_step).map_err(|e| e.to_string())?;
    measure(&channel, &solution)
}

/// Reads the mean streamwise velocity in the floor's first layer of cells on the centreline:
/// X_F where, coming from the inlet, it first turns back ahead of the cube; X_R where, coming
/// from the outlet, it first turns back behind it. Zero crossings are interpolated linearly
/// between cell centres.
pub fn measure(channel: &CubeChannel, solution: &Solution3) -> Result<CubeFlow, String> {
    let nx = solution.dims[0];
    if solution.dims != channel.dims() {
        return Err(format!("the solution is {:?} cells, the channel {:?}", solution.dims, channel.dims()));
    }
    // The centreline lies between the cube's middle columns when H is even.
    let span = channel.span();
    let middle = [span.start + (channel.h - 1) / 2, span.start + channel.h / 2];
    let ux = |i: usize| middle.iter().map(|&j| solution.mean_u[0][j * nx + i] as f64).sum::<f64>() / 2.0;
    let h = channel.h as f64;
    let crossing = |a: usize, b: usize| {
        let (ua, ub) = (ux(a), ux(b));
        a as f64 + 0.5 + (b as f64 - a as f64) * ua / (ua - ub)
    };
    let (front, rear) = (channel.front(), channel.front() + channel.h);
    // Ahead: from the inlet to the face.
    let ahead = (0..front).find(|&i| ux(i) < 0.0).ok_or("the flow on the floor ahead of the cube never turns back: no horseshoe vortex")?;
    if ahead == 0 {
        return Err(format!("the flow on the floor turns back at the inlet, {} H ahead of the cube; the domain is too short", UPSTREAM_H));
    }
    let separation_h = (front as f64 - crossing(ahead - 1, ahead)) / h;
    // Behind: from the workshop's outlet (the layer's start) back to the rear face.
    let end = nx - channel.sponge_cells;
    let behind = (rear..end).rev().find(|&i| ux(i) < 0.0).ok_or("the flow on the floor behind the cube never turns back: no recirculation")?;
    if behind == end - 1 {
        return Err(format!("the wake has not reattached {:.1} H behind the cube, where the domain ends", (end - rear) as f64 / h));
    }
    let reattachment_h = (crossing(behind, behind + 1) - rear as f64) / h;
    Ok(CubeFlow { separation_h, reattachment_h, steps: solution.steps, converged: solution.converged, cells: solution.dims })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn solution(channel: &CubeChannel, floor: impl Fn(f64) -> f64) -> Solution3 {
        let [nx, ny, nz] = channel.dims();
        let n = nx * ny * nz;
        let mut ux = vec![1.0f32; n];
        for (j, i) in (0..ny).flat_map(|j| (0..nx).map(move |i| (j, i))) {
            ux[j * nx + i] = floor(i as f64 + 0.5) as f32;
        }
        Solution3 {
            dims: [nx, ny, nz],
            mean_u: [ux, vec![0.0; n], vec![0.0; n]],
            rms: vec![0.0; n],
            mean_rho: vec![1.0; n],
            steps: 1,
            residual: 0.0,
            converged: true,
        }
    }

    #[test]
    fn the_domain_is_the_workshops_with_a_seventh_power_inlet() {
        let channel = CubeChannel { h: 4, sponge_cells: 8 };
        let d = channel.domain(0.1);
        assert_eq!([d.nx, d.ny, d.nz], [48, 28, 8]);
        // The cube: columns 12–15, rows 12–15, layers 0–3.
        assert!(matches!(d.interior(12, 12, 0), Node3::Solid { .. }) && matches!(d.interior(15, 15, 3), Node3::Solid { .. }));
        assert_eq!(d.interior(12, 12, 4), Node3::Fluid);
        assert_eq!(d.interior(11, 13, 0), Node3::Fluid);
        // The profile is symmetric about mid-height and peaks there.
        let u = |k: usize| match d.node(0, 5, k + 1) {
            Node3::Inlet { u, .. } => u[0],
            other => panic!("{other:?}"),
        };
        assert_eq!(u(0), u(7));
        assert!((u(3) - 0.1 * (3.5f32 / 4.0).powf(1.0 / 7.0)).abs() < 1e-7);
        assert!(u(0) < u(1) && u(1) < u(2));
    }

    /// A floor velocity with a reverse-flow patch ahead of the front face and a wake behind
    /// the rear face, crossing zero at known distances, measures back to them.
    #[test]
    fn the_floor_crossings_measure_back() {
        let channel = CubeChannel { h: 10, sponge_cells: 16 };
        let (front, rear) = (30.0, 40.0);
        let s = solution(&channel, |x| {
            if x < front {
                (front - 1.04 * 10.0 - x) / 10.0
            } else if x > rear {
                (x - rear - 1.61 * 10.0) / 10.0
            } else {
                0.0
            }
        });
        let flow = measure(&channel, &s).unwrap();
        assert!((flow.separation_h - 1.04).abs() < 1e-9, "{flow:?}");
        assert!((flow.reattachment_h - 1.61).abs() < 1e-9, "{flow:?}");
    }

    #[test]
    fn a_flow_without_recirculation_is_refused() {
        let channel = CubeChannel { h: 4, sponge_cells: 8 };
        let s = solution(&channel, |_| 1.0);
        assert!(measure(&channel, &s).unwrap_err().contains("no horseshoe vortex"));
        let s = solution(&channel, |x| if x < 12.0 && x > 10.0 { -1.0 } else { 1.0 });
        assert!(measure(&channel, &s).unwrap_err().contains("no recirculation"));
    }
}
