//! The lattice problem, independent of any backend: what every node of the padded lattice is.
//! The lattice has one ghost layer around the `nx × ny` interior; ghosts carry the domain-edge
//! conditions, so the fused kernel never tests for an edge.

use super::inlet_turbulence::InletTurbulence;

/// Velocities are lattice units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Node {
    Fluid,
    /// Halfway bounce-back; a moving wall (a cavity lid) adds its momentum.
    Solid {
        ux: f32,
        uy: f32,
    },
    /// Equilibrium at ρ = 1 with this velocity (a fan outlet); `fan` numbers the outlet whose
    /// fluctuation it shares under [`Domain::inlet_turbulence`].
    Inlet {
        ux: f32,
        uy: f32,
        fan: u16,
    },
    /// Ghost only: equilibrium at ρ = 1 with the velocity of the adjacent interior node.
    Open,
    /// Ghost only: the populations of the interior node on the opposite side.
    Periodic,
}

/// What a whole domain edge is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Edge {
    Open,
    Wall { ux: f32, uy: f32 },
    Periodic,
}

impl Edge {
    pub const STILL_WALL: Edge = Edge::Wall { ux: 0.0, uy: 0.0 };
}

#[derive(Debug, Clone, PartialEq)]
pub struct Domain {
    pub nx: usize,
    pub ny: usize,
    /// Padded row-major nodes, `(nx + 2) × (ny + 2)`; interior (i, j) is at (i + 1, j + 1).
    pub nodes: Vec<Node>,
    /// Uniform body force (lattice units), for channel validation cases.
    pub force: [f32; 2],
    /// Synthetic turbulence at the inlets (None: steady outlets).
    pub inlet_turbulence: Option<InletTurbulence>,
    /// Width in cells of the absorbing layer inside every open edge (0: none); read by the
    /// subgrid model only (see [`Domain::sponge`]).
    pub sponge_cells: usize,
}

impl Domain {
    /// An all-fluid interior with the given edges (west, east, south, north).
    pub fn new(nx: usize, ny: usize, [west, east, south, north]: [Edge; 4]) -> Domain {
        let (w, h) = (nx + 2, ny + 2);
        let ghost = |e: Edge| match e {
            Edge::Open => Node::Open,
            Edge::Wall { ux, uy } => Node::Solid { ux, uy },
            Edge::Periodic => Node::Periodic,
        };
        let mut nodes = vec![Node::Fluid; w * h];
        for pj in 0..h {
            for pi in 0..w {
                let x_edge = if pi == 0 {
                    Some(west)
                } else if pi == w - 1 {
                    Some(east)
                } else {
                    None
                };
                let y_edge = if pj == 0 {
                    Some(south)
                } else if pj == h - 1 {
                    Some(north)
                } else {
                    None
                };
                nodes[pj * w + pi] = match (x_edge, y_edge) {
                    (None, None) => Node::Fluid,
                    (Some(e), None) | (None, Some(e)) => ghost(e),
                    // Corners: a wall wins (still, so a lid does not drag its corners), then open.
                    (Some(a), Some(b)) => match (a, b) {
                        (Edge::Wall { .. }, _) | (_, Edge::Wall { .. }) => Node::Solid { ux: 0.0, uy: 0.0 },
                        (Edge::Periodic, Edge::Periodic) => Node::Periodic,
                        _ => Node::Open,
                    },
                };
            }
        }
        Domain { nx, ny, nodes, force: [0.0, 0.0], inlet_turbulence: None, sponge_cells: 0 }
    }

    pub fn padded_width(&self) -> usize {
        self.nx + 2
    }

    /// The node at padded coordinates.
    pub fn node(&self, pi: usize, pj: usize) -> Node {
        self.nodes[pj * self.padded_width() + pi]
    }

    pub fn set(&mut self, pi: usize, pj: usize, node: Node) {
        let w = self.padded_width();
        self.nodes[pj * w + pi] = node;
    }

    /// Sets interior node (i, j).
    pub fn set_interior(&mut self, i: usize, j: usize, node: Node) {
        self.set(i + 1, j + 1, node);
    }

    pub fn interior(&self, i: usize, j: usize) -> Node {
        self.node(i + 1, j + 1)
    }

    /// Per padded node, what the absorbing layer adds to a subgrid model's τ₀: its depth there
    /// times the way from `tau0` to 1 (ν = 1/6 in lattice units). The depth is ((N − d)/N)² at
    /// distance d (cells) from the nearest open ghost node, 0 beyond N = `sponge_cells`,
    /// tapered by (d/N)² within N of an inlet. Eddies leaving a turbulent room are damped before
    /// the open edge, whose inflow enters at rest (a sponge layer: Israeli & Orszag 1981,
    /// J. Comput. Phys. 41:115; the quadratic ramp keeps the layer itself from reflecting); the
    /// taper leaves a fan's shear layers to develop where they leave its outlet.
    pub fn sponge_tau0(&self, tau0: f32) -> Vec<f32> {
        let open = self.ramp(|node| node == Node::Open);
        let inlet = self.ramp(|node| matches!(node, Node::Inlet { .. }));
        let reach = (1.0 - tau0).max(0.0);
        // The inlet ramp is ((N − d)/N)²: tapering by (d/N)² fades the layer to nothing at an inlet.
        open.iter().zip(&inlet).map(|(o, i)| reach * o * (1.0 - i.sqrt()).powi(2)).collect()
    }

    /// Per padded node, ((N − d)/N)² at distance d from the nearest node that `is_source`.
    fn ramp(&self, is_source: impl Fn(Node) -> bool) -> Vec<f32> {
        let (width, height, n) = (self.padded_width(), self.ny + 2, self.sponge_cells as isize);
        let mut depth = vec![0.0f32; width * height];
        for (k, _) in self.nodes.iter().enumerate().filter(|(_, node)| n > 0 && is_source(**node)) {
            let (pi, pj) = ((k % width) as isize, (k / width) as isize);
            for qj in (pj - n).max(0)..=(pj + n).min(height as isize - 1) {
                for qi in (pi - n).max(0)..=(pi + n).min(width as isize - 1) {
                    let d = (((qi - pi).pow(2) + (qj - pj).pow(2)) as f32).sqrt();
                    let s = ((n as f32 - d).max(0.0) / n as f32).powi(2);
                    let q = qj as usize * width + qi as usize;
                    depth[q] = depth[q].max(s);
                }
            }
        }
        depth
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ghost_ring_carries_the_edges_and_walls_win_corners() {
        let d = Domain::new(4, 3, [Edge::Periodic, Edge::Periodic, Edge::STILL_WALL, Edge::Wall { ux: 0.1, uy: 0.0 }]);
        assert_eq!(d.node(0, 2), Node::Periodic);
        assert_eq!(d.node(2, 0), Node::Solid { ux: 0.0, uy: 0.0 });
        assert_eq!(d.node(2, 4), Node::Solid { ux: 0.1, uy: 0.0 });
        assert_eq!(d.node(5, 4), Node::Solid { ux: 0.0, uy: 0.0 });
        let fluid = (0..3).flat_map(|j| (0..4).map(move |i| (i, j))).filter(|&(i, j)| d.interior(i, j) == Node::Fluid).count();
        assert_eq!(fluid, 12);
    }

    #[test]
    fn the_sponge_deepens_towards_open_edges_and_spares_outlets() {
        // Open west and north edges, walls elsewhere, an outlet in the middle of the west edge.
        let mut d = Domain::new(40, 40, [Edge::Open, Edge::STILL_WALL, Edge::STILL_WALL, Edge::Open]);
        for pj in 16..=25 {
            d.set(0, pj, Node::Inlet { ux: 0.1, uy: 0.0, fan: 0 });
        }
        d.sponge_cells = 8;
        // τ₀ = 0 makes the added τ₀ the layer's depth.
        let s = d.sponge_tau0(0.0);
        let at = |pi: usize, pj: usize| s[pj * d.padded_width() + pi];
        // Beside the north edge (ghost row 41), away from the outlet: ((8 − d)/8)².
        assert!((at(30, 40) - (7.0f32 / 8.0).powi(2)).abs() < 1e-6 && (at(30, 37) - (4.0f32 / 8.0).powi(2)).abs() < 1e-6);
        assert_eq!(at(30, 33), 0.0);
        // The wall edges absorb nothing; in front of the outlet the layer is gone.
        assert_eq!(at(39, 5), 0.0);
        // 5 cells from the open ghosts beside the outlet, 1 from the outlet: 0.13 · (1/8)².
        assert!(at(1, 20) < 0.003, "{}", at(1, 20));
        // Without a width, no layer.
        d.sponge_cells = 0;
        assert!(d.sponge_tau0(0.5).iter().all(|&v| v == 0.0));
    }
}
