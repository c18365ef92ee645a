//! wespr: wind-aware quadrotor planning and experiment replay. See ARCHITECTURE.md for the map.

pub mod artifact;
pub mod checks;
pub mod cli;
pub mod config;
pub mod crazyflie;
pub mod dag;
pub mod distance;
pub mod export;
pub mod flight;
pub mod geometry;
pub mod grid;
#[cfg(test)]
mod layering;
pub mod lbm;
pub mod logging;
pub mod logs;
pub mod metrics;
pub mod output_dir;
pub mod perception;
pub mod plan;
pub mod report;
pub mod run;
pub mod scene;
pub mod scene_family;
pub mod stages;
pub mod store;
pub mod sweep;
pub mod text;
pub mod wind;
