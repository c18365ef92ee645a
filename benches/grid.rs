//! Rasterisation speed: the scanline rasteriser against the obvious reference (a containment test
//! per cell and obstacle), in the same process, on the env2 scene. Run with `cargo bench --bench grid`.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use wespr::config::Pipeline;
use wespr::grid::{cells_along, centre_offset, rasterise};
use wespr::scene::Scene;

/// Best of `reps` wall times, seconds.
fn best_of(reps: usize, mut f: impl FnMut()) -> f64 {
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn reference(scene: &Scene, resolution: f64, (nx, ny): (usize, usize)) -> usize {
    let mut solid = 0;
    for j in 0..ny {
        for i in 0..nx {
            let c = nalgebra::Point2::new(centre_offset(i, resolution), centre_offset(j, resolution));
            solid += scene.blocking_obstacles().any(|o| o.footprint.contains(c)) as usize;
        }
    }
    solid
}

fn main() {
    let pipeline = Pipeline::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/env2.toml")).expect("env2 loads");
    let scene = &pipeline.scene;
    println!("{:<10} {:>12} {:>14} {:>14} {:>8}", "resolution", "cells", "scanline (ms)", "reference (ms)", "ratio");
    for resolution in [0.01, 0.005, 0.002] {
        let shape = (cells_along(scene.arena.x, resolution).unwrap(), cells_along(scene.arena.y, resolution).unwrap());
        let fast = best_of(10, || {
            black_box(rasterise(scene, resolution, shape, &|| ()));
        });
        let slow = best_of(3, || {
            black_box(reference(scene, resolution, shape));
        });
        assert_eq!(rasterise(scene, resolution, shape, &|| ()).solid_count(), reference(scene, resolution, shape));
        println!("{resolution:<10} {:>12} {:>14.3} {:>14.3} {:>7.0}×", shape.0 * shape.1, fast * 1e3, slow * 1e3, slow / fast);
    }
}
