//! Perception: from a capture (a point cloud, or a depth image with its camera) to the scene's
//! obstacles. Pure numerics over bytes and arrays; `config::capture` reads the files and names
//! them in errors.
//!
//! cloud bytes ─► `cloud` ─┐
//!                         ├─► PointCloud (world frame) ─► `occupancy` (bird's-eye bins, height
//! depth PNG ─► `depth` ───┘     filter, morphology, components, holes) ─► `outline` (polygons)
//!
//! `synth` renders the synthetic captures of `datasets/` from a scene.

pub mod cloud;
pub mod depth;
pub mod occupancy;
pub mod outline;
pub mod synth;

/// Points in the world frame (metres; z up, the arena floor at z = 0), structure of arrays so
/// the binning loop streams three contiguous columns.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    pub z: Vec<f32>,
}

impl PointCloud {
    pub fn with_capacity(n: usize) -> PointCloud {
        PointCloud { x: Vec::with_capacity(n), y: Vec::with_capacity(n), z: Vec::with_capacity(n) }
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    pub fn push(&mut self, x: f32, y: f32, z: f32) {
        self.x.push(x);
        self.y.push(y);
        self.z.push(z);
    }
}
