//! The 3-D lattice problem, independent of any backend: what every node of the padded lattice
//! is. One ghost layer surrounds the `nx × ny × nz` interior, so the fused kernel never tests
//! for a face; a ghost's kind is its face's condition.

use super::storage::Storage;
use crate::lbm::inlet_turbulence::InletTurbulence;

/// Velocities are lattice units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Node3 {
    Fluid,
    /// Halfway bounce-back; a moving wall adds its momentum.
    Solid {
        u: [f32; 3],
    },
    /// Equilibrium at ρ = 1 with this velocity (a fan outlet); `fan` numbers the outlet whose
    /// fluctuation it shares under [`Domain3::inlet_turbulence`].
    Inlet {
        u: [f32; 3],
        fan: u16,
    },
    /// Ghost only: equilibrium at ρ = 1 with the outward part of the adjacent interior node's
    /// velocity (a still room beyond the face).
    Open,
    /// Ghost only: the populations of the interior node on the opposite face.
    Periodic,
}

/// What a whole face of the domain is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Face {
    Open,
    Wall { u: [f32; 3] },
    Periodic,
}

impl Face {
    pub const STILL_WALL: Face = Face::Wall { u: [0.0; 3] };
}

#[derive(Debug, Clone, PartialEq)]
pub struct Domain3 {
    pub nx: usize,
    pub ny: usize,
    pub nz: usize,
    /// Padded nodes, x fastest, then y, then z: `((pk·(ny + 2) + pj)·(nx + 2) + pi`; interior
    /// (i, j, k) is at (i + 1, j + 1, k + 1).
    pub nodes: Vec<Node3>,
    /// Uniform body force (lattice units), for channel validation cases.
    pub force: [f32; 3],
    pub inlet_turbulence: Option<InletTurbulence>,
    /// Width in cells of the absorbing layer inside every open face (0: none); read by the
    /// subgrid model only, as in 2-D (`crate::lbm::Domain::sponge_tau0`).
    pub sponge_cells: usize,
    /// How the CPU lattice stores its populations.
    pub storage: Storage,
}

impl Domain3 {
    /// An all-fluid interior with the given faces: west, east (x), south, north (y), floor and
    /// top (z). Where faces meet, a wall wins (still), then periodic (both periodic), then open.
    pub fn new(nx: usize, ny: usize, nz: usize, faces: [Face; 6]) -> Domain3 {
        let (w, h, d) = (nx + 2, ny + 2, nz + 2);
        let ghost = |f: Face| match f {
            Face::Open => Node3::Open,
            Face::Wall { u } => Node3::Solid { u },
            Face::Periodic => Node3::Periodic,
        };
        let side = |p: usize, n: usize, low: Face, high: Face| {
            if p == 0 {
                Some(low)
            } else if p == n + 1 {
                Some(high)
            } else {
                None
            }
        };
        let mut nodes = Vec::with_capacity(w * h * d);
        for pk in 0..d {
            for pj in 0..h {
                for pi in 0..w {
                    let touching: Vec<Face> = [side(pi, nx, faces[0], faces[1]), side(pj, ny, faces[2], faces[3]), side(pk, nz, faces[4], faces[5])]
                        .into_iter()
                        .flatten()
                        .collect();
                    nodes.push(match touching.as_slice() {
                        [] => Node3::Fluid,
                        [f] => ghost(*f),
                        many if many.iter().any(|f| matches!(f, Face::Wall { .. })) => Node3::Solid { u: [0.0; 3] },
                        many if many.iter().all(|f| *f == Face::Periodic) => Node3::Periodic,
                        _ => Node3::Open,
                    });
                }
            }
        }
        Domain3 { nx, ny, nz, nodes, force: [0.0; 3], inlet_turbulence: None, sponge_cells: 0, storage: Storage::F32 }
    }

    pub fn padded(&self) -> [usize; 3] {
        [self.nx + 2, self.ny + 2, self.nz + 2]
    }

    pub fn index(&self, pi: usize, pj: usize, pk: usize) -> usize {
        (pk * (self.ny + 2) + pj) * (self.nx + 2) + pi
    }

    pub fn node(&self, pi: usize, pj: usize, pk: usize) -> Node3 {
        self.nodes[self.index(pi, pj, pk)]
    }

    pub fn set(&mut self, pi: usize, pj: usize, pk: usize, node: Node3) {
        let k = self.index(pi, pj, pk);
        self.nodes[k] = node;
    }

    pub fn set_interior(&mut self, i: usize, j: usize, k: usize, node: Node3) {
        self.set(i + 1, j + 1, k + 1, node);
    }

    pub fn interior(&self, i: usize, j: usize, k: usize) -> Node3 {
        self.node(i + 1, j + 1, k + 1)
    }

    /// Interior cells that are fluid, in storage order (x fastest, then y, then z).
    pub fn fluid_mask(&self) -> Vec<bool> {
        let mut mask = Vec::with_capacity(self.nx * self.ny * self.nz);
        for k in 0..self.nz {
            for j in 0..self.ny {
                mask.extend((0..self.nx).map(|i| self.interior(i, j, k) == Node3::Fluid));
            }
        }
        mask
    }

    /// Per padded node, what the absorbing layer adds to a subgrid model's τ₀: the 2-D layer's
    /// rule (Israeli & Orszag 1981; see `crate::lbm::Domain::sponge_tau0`) with distances in
    /// three dimensions: ((N − d)/N)² at distance d from the nearest open ghost, tapered by
    /// (d/N)² within N of an inlet.
    pub fn sponge_tau0(&self, tau0: f32) -> Vec<f32> {
        let open = self.ramp(|node| node == Node3::Open);
        let inlet = self.ramp(|node| matches!(node, Node3::Inlet { .. }));
        let reach = (1.0 - tau0).max(0.0);
        open.iter().zip(&inlet).map(|(o, i)| reach * o * (1.0 - i.sqrt()).powi(2)).collect()
    }

    /// Per padded node, ((N − d)/N)² at distance d from the nearest node that `is_source`, by
    /// one pass of an exact distance transform per axis (squared distances, Felzenszwalb &
    /// Huttenlocher 2012 through [`crate::distance`]), so a large room costs O(nodes).
    fn ramp(&self, is_source: impl Fn(Node3) -> bool) -> Vec<f32> {
        let n = self.sponge_cells as f32;
        if self.sponge_cells == 0 {
            return vec![0.0; self.nodes.len()];
        }
        let [w, h, d] = self.padded();
        let squared = crate::distance::squared_distance_3d(&self.nodes.iter().map(|&node| is_source(node)).collect::<Vec<_>>(), [w, h, d]);
        squared.iter().map(|&s| ((n - s.sqrt()).max(0.0) / n).powi(2)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ghosts_carry_the_faces_and_walls_win_edges() {
        let d = Domain3::new(4, 3, 2, [Face::Periodic, Face::Periodic, Face::Open, Face::Open, Face::STILL_WALL, Face::Open]);
        assert_eq!(d.node(0, 2, 1), Node3::Periodic);
        assert_eq!(d.node(2, 0, 1), Node3::Open);
        assert_eq!(d.node(2, 2, 0), Node3::Solid { u: [0.0; 3] });
        // Floor meets the periodic west face: the wall wins; periodic meets open: open.
        assert_eq!(d.node(0, 2, 0), Node3::Solid { u: [0.0; 3] });
        assert_eq!(d.node(0, 0, 1), Node3::Open);
        assert_eq!(d.fluid_mask().iter().filter(|&&f| f).count(), 24);
    }

    #[test]
    fn the_sponge_deepens_towards_open_faces_and_spares_outlets() {
        let mut d = Domain3::new(30, 30, 20, [Face::Open, Face::STILL_WALL, Face::STILL_WALL, Face::STILL_WALL, Face::STILL_WALL, Face::STILL_WALL]);
        for (pj, pk) in (12..=18).flat_map(|j| (8..=12).map(move |k| (j, k))) {
            d.set(0, pj, pk, Node3::Inlet { u: [0.1, 0.0, 0.0], fan: 0 });
        }
        d.sponge_cells = 8;
        let s = d.sponge_tau0(0.0);
        // Three cells inside the open west face, far from the outlet: ((8 − 3)/8)².
        assert!((s[d.index(3, 3, 3)] - (5.0f32 / 8.0).powi(2)).abs() < 1e-6, "{}", s[d.index(3, 3, 3)]);
        assert_eq!(s[d.index(20, 3, 3)], 0.0);
        // In front of the outlet the layer is nearly gone.
        assert!(s[d.index(1, 15, 10)] < 0.01, "{}", s[d.index(1, 15, 10)]);
    }
}
