//! `wespr bench lbm`.

use std::path::PathBuf;

use anyhow::{Context, Result};

use crate::config::Pipeline;
use crate::grid::{cells_along, rasterise};
use crate::lbm::bench::{Measurement, copy_bandwidth, solver, stepping};
use crate::lbm::from_scene::wind_problem;
use crate::lbm::kernel::{BYTES_PER_NODE, BYTES_PER_UPDATE};

#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// What to measure.
    #[arg(value_enum)]
    target: BenchTarget,
    /// Scene to measure on (its pipeline's [field] parameters are used).
    #[arg(long, default_value = "pipelines/env2.toml")]
    pipeline: PathBuf,
    /// Steps timed on the arena.
    #[arg(long, default_value_t = 10_000)]
    steps: u64,
    /// Skip the 3000 × 1800 domain.
    #[arg(long)]
    no_large: bool,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum BenchTarget {
    /// The lattice-Boltzmann kernel and solver (MLUPS).
    Lbm,
}

pub fn bench(args: &BenchArgs) -> Result<()> {
    let BenchTarget::Lbm = args.target;
    let pipeline = Pipeline::load(&args.pipeline)?;
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    let bandwidth = copy_bandwidth(all);
    println!("machine: {all} threads, copy bandwidth {:.1} GB/s (read + write, 256 MiB buffers)", bandwidth / 1e9);
    println!(
        "kernel:  {BYTES_PER_UPDATE} bytes moved per lattice update (9 f32 loads + 9 stores), {BYTES_PER_NODE} B held per node (one in-place AA lattice)"
    );
    println!();
    println!("{:<34} {:>10} {:>7} {:>7} {:>9} {:>9} {:>10}", "case", "cells", "threads", "steps", "seconds", "MLUPS", "bandwidth");
    let show = |m: &Measurement| {
        let fraction = m.mlups() * 1e6 * BYTES_PER_UPDATE as f64 / bandwidth;
        println!("{:<34} {:>10} {:>7} {:>7} {:>9.3} {:>9.0} {:>9.0}%", m.label, m.cells, m.threads, m.steps, m.seconds, m.mlups(), 100.0 * fraction);
    };
    let mut resolutions = vec![(pipeline.grid.resolution_m, "arena", args.steps)];
    if !args.no_large {
        resolutions.push((pipeline.scene.arena.x / 3000.0, "large 3000 × 1800", 300));
    }
    for (resolution, name, steps) in resolutions {
        let shape = (
            cells_along(pipeline.scene.arena.x, resolution).context("resolution must divide the arena")?,
            cells_along(pipeline.scene.arena.y, resolution).context("resolution must divide the arena")?,
        );
        let grid = rasterise(&pipeline.scene, resolution, shape, &|| ());
        let problem = wind_problem(&pipeline.scene, &grid, pipeline.field.u_lb).map_err(anyhow::Error::msg)?;
        let params = pipeline.field.lattice(resolution).map_err(anyhow::Error::msg)?;
        let label = format!("{} {name} ({} × {})", pipeline.name, shape.0, shape.1);
        for threads in [1, all] {
            show(&stepping(&format!("{label} step"), &problem.domain, &params, threads, steps, 3));
        }
        if name == "arena" {
            show(&solver(&format!("{label} solve"), &problem.domain, &params, all, steps));
        }
    }
    Ok(())
}
