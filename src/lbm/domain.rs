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
        Domain { nx, ny, nodes, force: [0.0, 0.0], inlet_turbulence: None }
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
}
