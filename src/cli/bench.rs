//! `wespr bench lbm|plan|pipeline|capture`.

use std::path::PathBuf;

use std::time::Instant;

use anyhow::{Context, Result};

use crate::config::Pipeline;
use crate::grid::GridParams;
use crate::grid::{GridFrame, rasterise};
use crate::lbm::SolverChoice;
use crate::lbm::bench::{
    Measurement, cpu_description, last_level_cache, solver, stepping_cpu, stepping_cpu3, stepping_reference, stepping_reference3,
};
use crate::lbm::field::{FieldParams, Turbulence, compute_field};
use crate::lbm::from_scene::wind_problem;
use crate::lbm::kernel::{BYTES_PER_NODE, Isa};
use crate::lbm::reference_kernel;
use crate::perception::cloud::{CloudFormat, read_cloud, write_ply_binary};
use crate::perception::occupancy::{PerceptionParams, occupancy};
use crate::perception::outline::obstacles;
use crate::perception::synth::{CaptureNoise, render_cloud};
use crate::plan::costmap::CostModel;
use crate::plan::{CostParams, Planner, World, build_cost_map, finish, refine, search};
use crate::scene_family::Family;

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
    /// Steps timed on each 3-D room case (lbm).
    #[arg(long = "steps-3d", default_value_t = 100)]
    steps_3d: u64,
    /// Skip the 3000 × 1800 domain.
    #[arg(long)]
    no_large: bool,
    /// Steps timed on the 3000 × 1800 domain.
    #[arg(long, default_value_t = 300)]
    large_steps: u64,
    /// Backend (lbm): cpu, gpu (any adapter, software ones included), or auto (a hardware GPU if
    /// there is one, else the CPU). GPU runs report set-up (adapter, shader, upload) apart.
    #[arg(long, value_enum, default_value = "cpu")]
    solver: SolverChoice,
    /// Repetitions of each planning part (plan: the best is reported).
    #[arg(long, default_value_t = 20)]
    repeats: usize,
    /// Points of the synthetic cloud (capture).
    #[arg(long, default_value_t = 1_000_000)]
    points: usize,
    /// Scenes per family (families).
    #[arg(long, default_value_t = 20)]
    count: usize,
    /// Which families, comma-separated (families) [default: all].
    #[arg(long, value_enum, value_delimiter = ',')]
    family: Vec<Family>,
    /// Seed of the generated scenes (families).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Also write one row per scene and cost model here (families).
    #[arg(long, value_name = "FILE.csv")]
    csv: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum BenchTarget {
    /// The lattice-Boltzmann kernel and solver (MLUPS), on --solver.
    Lbm,
    /// Cost maps, A* and trajectory refinement for both planners on the scene's solved field.
    Plan,
    /// The whole pipeline (all stages, the report included) from an empty store, then again with
    /// nothing changed; --repeats times each (at most 5), best and median reported.
    Pipeline,
    /// Perception: a synthetic binary-PLY cloud of --points points of the scene, parsed, binned,
    /// cleaned and outlined into obstacles; best of --repeats.
    Capture,
    /// The planner's behaviour over --count generated scenes of each family (jet_across,
    /// headwind, tailwind, weak, random; --family for some), each run whole with both cost models: how often WESPR halves the wind it flies
    /// through, its length cost, peak crosswind and η_r with a bootstrap interval over scenes.
    Families,
}

pub fn bench(args: &BenchArgs) -> Result<()> {
    let pipeline = || Pipeline::load(&args.pipeline);
    match args.target {
        BenchTarget::Lbm => bench_lbm(&pipeline()?, args),
        BenchTarget::Plan => bench_plan(&pipeline()?, args.repeats),
        BenchTarget::Pipeline => bench_pipeline(&args.pipeline, args.repeats.clamp(1, 5)),
        BenchTarget::Capture => bench_capture(&pipeline()?, args.points, args.repeats),
        BenchTarget::Families => {
            let families = if args.family.is_empty() { Family::ALL.to_vec() } else { args.family.clone() };
            super::families::bench_families(&families, args.count.max(1), args.seed, args.csv.as_deref())
        }
    }
}

/// Best-of-`repeats` wall time of each perception step on a `points`-point cloud of the scene.
fn bench_capture(pipeline: &Pipeline, points: usize, repeats: usize) -> Result<()> {
    let scene = &pipeline.scene;
    let noise = CaptureNoise::default();
    // A percent over the expected count, so the cloud has at least `points` whatever the draw.
    let density = 1.01 * points as f64 / (scene.arena.x * scene.arena.y * (1.0 - noise.dropout + noise.outliers));
    let cloud = render_cloud(scene, density, &noise, 0);
    let bytes = write_ply_binary(&cloud);
    let r = pipeline.grid.resolution_m;
    let (nx, ny) = arena_shape(scene, r)?;

    let frame = GridFrame { nx, ny, resolution: r, origin: nalgebra::Point2::origin() };
    let params = PerceptionParams::default();
    let best = |f: &mut dyn FnMut()| best_of(repeats, f);
    let mut parsed = None;
    let t_parse = best(&mut || parsed = Some(read_cloud(&bytes, CloudFormat::Ply)));
    let parsed = parsed.expect("measured at least once")?;
    let mut perceived = None;
    let t_grid = best(&mut || perceived = Some(occupancy(&parsed, 0, frame, scene.h_min, &params)));
    let perceived = perceived.expect("measured at least once")?;
    let mut traced = None;
    let t_outline = best(&mut || traced = Some(obstacles(&perceived, scene.h_min, &params)));
    let traced = traced.expect("measured at least once").map_err(anyhow::Error::msg)?;
    println!(
        "{}: {} points ({:.1} MB binary PLY) onto {nx} × {ny} cells of {} m; best of {repeats}, {} threads",
        pipeline.name,
        parsed.len(),
        bytes.len() as f64 / 1e6,
        r,
        rayon::current_num_threads()
    );
    println!("  parse PLY                        {:>8.2} ms", 1e3 * t_parse);
    println!("  bin, height filter, clean        {:>8.2} ms", 1e3 * t_grid);
    println!("  outline {} obstacle(s)           {:>8.2} ms", traced.len(), 1e3 * t_outline);
    let total = t_parse + t_grid + t_outline;
    println!(
        "  cloud → grid and obstacles       {:>8.2} ms  ({:.0} M points/s; target < 200 ms for 1 M points)",
        1e3 * total,
        parsed.len() as f64 / total / 1e6
    );
    Ok(())
}

/// Wall time of `wespr run` in a fresh temporary store (cold) and right after it (warm), with
/// the cold run's stages; the reports go to the temporary directory too.
fn bench_pipeline(path: &std::path::Path, repeats: usize) -> Result<()> {
    let mut cold = Vec::new();
    let mut warm = Vec::new();
    let mut stages = Vec::new();
    for _ in 0..repeats {
        let tmp = tempfile::tempdir().context("cannot create a temporary store")?;
        let started = Instant::now();
        let (store, reports) = (tmp.path().join("store"), tmp.path().join("reports"));
        let record = super::run::quiet_session(&store, None, &reports)?.pipeline(&Pipeline::load(path)?)?.record;
        cold.push(started.elapsed().as_secs_f64());
        let started = Instant::now();
        super::run::quiet_session(&store, None, &reports)?.pipeline(&Pipeline::load(path)?)?;
        warm.push(started.elapsed().as_secs_f64());
        if cold.last() == cold.iter().min_by(|a, b| a.total_cmp(b)) {
            stages = record.stages.iter().map(|s| (s.stage.clone(), s.seconds)).collect();
        }
    }
    let summary = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (v[0], v[v.len() / 2])
    };
    let ((cold_best, cold_median), (warm_best, warm_median)) = (summary(&mut cold), summary(&mut warm));
    println!("{}: {repeats} run(s) from an empty store, each followed by a run with nothing changed", path.display());
    println!("  from empty  best {cold_best:.3} s  median {cold_median:.3} s");
    println!("  unchanged   best {warm_best:.3} s  median {warm_median:.3} s  ({:.0}× faster)", cold_best / warm_best);
    println!("  stages of the best run from empty:");
    for (stage, seconds) in stages {
        println!("    {stage:<10} {seconds:.3} s");
    }
    Ok(())
}

/// Best-of-`repeats` wall time of each planning part, both planners, on the pipeline's field.
fn bench_plan(pipeline: &Pipeline, repeats: usize) -> Result<()> {
    let shape = arena_shape(&pipeline.scene, pipeline.grid.resolution_m)?;
    let grid = rasterise(&pipeline.scene, pipeline.grid.resolution_m, shape, &|| ());
    println!("solving the {} field once ({} × {} cells) …", pipeline.name, shape.0, shape.1);
    let field = compute_field(&pipeline.scene, &grid, &pipeline.field, &pipeline.field.backend()?, &|_, _| indicatif::ProgressBar::hidden())?.field;
    let best = |f: &mut dyn FnMut()| best_of(repeats, f);
    let scene = &pipeline.scene;
    for model in CostModel::ALL {
        let params = CostParams { model, ..pipeline.costmap.clone() };
        let mut costmap = None;
        let t_costmap = best(&mut || costmap = Some(build_cost_map(scene, &grid, &field, &params)));
        let costmap = costmap.expect("measured at least once");
        let world = World { scene, field: &field, costmap: &costmap };
        println!(
            "\n[costmap] model = {:?}{}\n{:<8} {:>8} {:>10} {:>10} {:>9} {:>11} {:>8} {:>8} {:>11}",
            model.name(),
            if model == pipeline.costmap.model { " (the pipeline's)" } else { "" },
            "planner",
            "A* ms",
            "refine ms",
            "sample ms",
            "length m",
            "duration s",
            "v_max",
            "a_max",
            "mean jerk"
        );
        let mut total = t_costmap;
        for planner in Planner::PLANNED {
            let mut found = None;
            let t_search = best(&mut || found = Some(search(&world, planner)));
            let found = found.expect("measured")?;
            let mut refined = None;
            let t_refine = best(&mut || refined = Some(refine(&world, &found.simplified, &pipeline.plan)));
            let refined = refined.expect("measured")?;
            let mut path = None;
            let t_finish = best(&mut || path = Some(finish(&world, found.clone(), refined.clone(), &pipeline.plan)));
            let path = path.expect("measured");
            let s = &path.summary;
            println!(
                "{:<8} {:>8.2} {:>10.2} {:>10.2} {:>9.3} {:>11.2} {:>8.2} {:>8.2} {:>11.2}",
                planner.name(),
                1e3 * t_search,
                1e3 * t_refine,
                1e3 * t_finish,
                s.length_m,
                s.duration_s,
                s.max_speed,
                s.max_acceleration,
                s.jerk.mean
            );
            total += t_search + t_refine + t_finish;
        }
        println!("cost maps (both) {:.2} ms; total for both planners {:.2} ms (best of {repeats})", 1e3 * t_costmap, 1e3 * total);
    }
    Ok(())
}

/// A lattice the LBM benchmark steps: label, problem, parameters, steps timed.
struct LbmCase {
    label: String,
    domain: crate::lbm::Domain,
    params: crate::lbm::LatticeParams,
    steps: u64,
    arena: bool,
}

/// The scene's arena at its grid resolution and, unless `--no-large`, at 3000 cells across.
fn lbm_cases(pipeline: &Pipeline, args: &BenchArgs) -> Result<Vec<LbmCase>> {
    let mut resolutions = vec![(pipeline.grid.resolution_m, "arena", args.steps)];
    if !args.no_large {
        resolutions.push((pipeline.scene.arena.x / 3000.0, "large", args.large_steps));
    }
    // Each size also with the Smagorinsky model at the fans' physical Re, so the model's cost
    // is read off the same run.
    let les = FieldParams { re: None, smagorinsky_cs: None, ..pipeline.field.clone() }.with_turbulence(Turbulence::Smagorinsky);
    let fastest = pipeline.scene.fastest_fan_mps();
    let mut cases = Vec::new();
    for (resolution, name, steps) in resolutions {
        let shape = arena_shape(&pipeline.scene, resolution)?;
        let grid = rasterise(&pipeline.scene, resolution, shape, &|| ());
        let problem = wind_problem(&pipeline.scene, &grid, pipeline.field.u_lb).map_err(anyhow::Error::msg)?;
        for (field, model) in [(&pipeline.field, ""), (&les, " LES")] {
            let params = field.lattice(resolution, fastest).map_err(anyhow::Error::msg)?;
            let label = format!("{} {name}{model} ({} × {})", pipeline.name, shape.0, shape.1);
            cases.push(LbmCase { label, domain: problem.domain.clone(), params, steps, arena: name == "arena" });
        }
    }
    Ok(cases)
}

fn bench_lbm(pipeline: &Pipeline, args: &BenchArgs) -> Result<()> {
    let cases = lbm_cases(pipeline, args)?;
    match args.solver {
        SolverChoice::Cpu => {
            bench_lbm_cpu(&cases)?;
            bench_lbm_cpu3(pipeline, args.steps_3d)
        }
        SolverChoice::Gpu => bench_lbm_gpu(&cases, pipeline, args.steps_3d, false),
        SolverChoice::Auto => bench_lbm_gpu(&cases, pipeline, args.steps_3d, true),
    }
}

/// Each case stepped by wespr's kernel between two runs of the reference kernel on the same
/// lattice size (the machine is shared: the pair brackets what it was doing), then solved.
fn bench_lbm_cpu(cases: &[LbmCase]) -> Result<()> {
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    let cache = last_level_cache();
    println!("cpu:       {}", cpu_description());
    println!(
        "           {all} threads, kernel code path {}, last-level cache {}",
        Isa::detect().name(),
        cache.map_or("unknown".to_string(), |(level, bytes)| format!("L{level} {:.1} MiB", bytes as f64 / f64::from(1 << 20)))
    );
    println!("wespr:     one in-place AA lattice, TRT with forcing, boundary passes; {BYTES_PER_NODE} B per node");
    println!(
        "reference: plain fused pull kernel, two lattices, BGK, no boundaries, same code path and threads; {} B per node",
        reference_kernel::BYTES_PER_NODE
    );
    println!("ratio:     wespr's MLUPS / the mean of the reference run just before and just after it");
    println!();
    println!(
        "{:<36} {:>8} {:>7} {:>6} {:>8} {:>7} {:>15} {:>6} {:>16}",
        "case", "cells", "threads", "steps", "seconds", "MLUPS", "reference MLUPS", "ratio", "lattice"
    );
    let resident = |cells: usize| {
        let bytes = cells * BYTES_PER_NODE;
        let place = match cache {
            Some((_, llc)) if bytes <= llc => "cache",
            Some(_) => "DRAM",
            None => "?",
        };
        format!("{:.1} MB, {place}", bytes as f64 / 1e6)
    };
    let show = |m: &Measurement, reference: Option<(f64, f64)>| {
        let (reference, ratio) = match reference {
            Some((before, after)) => (format!("{before:.0} / {after:.0}"), format!("{:.2}", m.mlups() / (0.5 * (before + after)))),
            None => (String::new(), String::new()),
        };
        println!(
            "{:<36} {:>8} {:>7} {:>6} {:>8.3} {:>7.0} {:>15} {:>6} {:>16}",
            m.label,
            m.cells,
            m.threads,
            m.steps,
            m.seconds,
            m.mlups(),
            reference,
            ratio,
            resident(m.cells)
        );
    };
    for case in cases {
        let reference = |threads| stepping_reference("reference", &case.domain, &case.params, threads, case.steps, 3).mlups();
        let mut step_mlups = 0.0;
        for threads in [1, all] {
            let before = reference(threads);
            let wespr = stepping_cpu(&format!("{} step", case.label), &case.domain, &case.params, threads, case.steps, 3);
            let after = reference(threads);
            show(&wespr, Some((before, after)));
            step_mlups = wespr.mlups();
        }
        if case.arena {
            let before = reference(all);
            let solve = solver(&format!("{} solve", case.label), &case.domain, &case.params, SolverChoice::Cpu, all, case.steps)?;
            let after = reference(all);
            show(&solve, Some((before, after)));
            println!("{:<36} solve / step: {:.2}", "", solve.mlups() / step_mlups);
        }
    }
    Ok(())
}

/// One 3-D room case: the scene's room at one resolution, laminar or LES.
struct RoomCase {
    label: String,
    domain: crate::lbm::d3q19::Domain3,
    params: crate::lbm::LatticeParams,
}

/// The scene's room at 4 and 2 cm, each laminar and with the Smagorinsky model; none when the
/// scene has no `[arena] height`.
fn room_cases(pipeline: &Pipeline) -> Result<Vec<RoomCase>> {
    use crate::lbm::d3q19::from_scene::wind_problem3;
    let Some(room) = pipeline.scene.room else {
        return Ok(Vec::new());
    };
    let les = FieldParams { re: None, smagorinsky_cs: None, ..pipeline.field.clone() }.with_turbulence(Turbulence::Smagorinsky);
    let fastest = pipeline.scene.fastest_fan_mps();
    let mut cases = Vec::new();
    for resolution in [0.04, 0.02] {
        let domain = wind_problem3(&pipeline.scene, resolution, pipeline.field.u_lb).map_err(anyhow::Error::msg)?.domain;
        for (field, model) in [(&pipeline.field, ""), (&les, " LES")] {
            let params = field.lattice(resolution, fastest).map_err(anyhow::Error::msg)?;
            let label = format!("{} room{model} ({} × {} × {}, {} m)", pipeline.name, domain.nx, domain.ny, domain.nz, room.height);
            cases.push(RoomCase { label, domain: domain.clone(), params });
        }
    }
    Ok(cases)
}

/// The 3-D kernel on [`room_cases`] against the 3-D reference kernel, bracketed as
/// [`bench_lbm_cpu`] brackets the 2-D cases.
fn bench_lbm_cpu3(pipeline: &Pipeline, steps: u64) -> Result<()> {
    use crate::lbm::d3q19::{Domain3, Storage, kernel, reference};
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    let cases = room_cases(pipeline)?;
    if cases.is_empty() {
        println!("3-D: the scene has no [arena] height; no 3-D cases");
        return Ok(());
    }
    println!();
    println!(
        "3-D (D3Q19): wespr {} B per node (one lattice), {} B moved per update (19 f32 loads + 19 stores + the mask), \
         in 16 bits (rows marked f16) {} B per node, {} B per update; reference {} B per node, {} B per update",
        kernel::bytes_per_node(Storage::F32),
        19 * 8 + 4,
        kernel::bytes_per_node(Storage::F16),
        19 * 4 + 4,
        reference::BYTES_PER_NODE,
        19 * 8
    );
    println!(
        "{:<36} {:>8} {:>7} {:>6} {:>8} {:>7} {:>15} {:>6}",
        "case", "cells", "threads", "steps", "seconds", "MLUPS", "reference MLUPS", "ratio"
    );
    for RoomCase { label, domain, params } in &cases {
        for (storage, threads) in [Storage::F32, Storage::F16].into_iter().flat_map(|s| [(s, 1), (s, all)]) {
            let d = &Domain3 { storage, ..domain.clone() };
            let label = if storage.is_f32() { label.clone() } else { format!("{label} f16") };
            let reference = || stepping_reference3("reference", d, params, threads, steps, 3).mlups();
            let before = reference();
            let m = stepping_cpu3(&label, d, params, threads, steps, 3);
            let after = reference();
            println!(
                "{:<36} {:>8} {:>7} {:>6} {:>8.3} {:>7.1} {:>15} {:>6.2}",
                m.label,
                m.cells,
                m.threads,
                m.steps,
                m.seconds,
                m.mlups(),
                format!("{before:.1} / {after:.1}"),
                m.mlups() / (0.5 * (before + after))
            );
        }
    }
    Ok(())
}

/// The GPU backend: one-time set-up apart from stepping, then the same cases as the CPU, 2-D
/// and 3-D. With `hardware_only` (--solver auto) a machine without a hardware GPU benchmarks
/// the CPU.
#[cfg(feature = "gpu")]
fn bench_lbm_gpu(cases: &[LbmCase], pipeline: &Pipeline, steps_3d: u64, hardware_only: bool) -> Result<()> {
    use crate::lbm::bench::gpu::{stepping, stepping3};
    use crate::lbm::gpu::{Adapters, BYTES_PER_UPDATE, BYTES_PER_UPDATE_3D, GpuContext};
    let adapters = if hardware_only { Adapters::Hardware } else { Adapters::Any };
    let (context, setup) = match GpuContext::new(adapters) {
        Ok(made) => made,
        Err(why) if hardware_only => {
            println!("--solver auto: {why}; benchmarking the CPU");
            bench_lbm_cpu(cases)?;
            return bench_lbm_cpu3(pipeline, steps_3d);
        }
        Err(why) => anyhow::bail!("--solver gpu: {why}"),
    };
    let context = std::sync::Arc::new(context);
    let bandwidth = context.copy_bandwidth().map_err(anyhow::Error::msg)?;
    println!("gpu:     {}", context.description());
    println!(
        "set-up:  adapter and device {:.1} ms, shader compile and pipeline {:.1} ms (once per process)",
        1e3 * setup.adapter,
        1e3 * setup.compile
    );
    println!("card:    copy bandwidth {:.1} GB/s (device to device, read + write, best of 5)", bandwidth / 1e9);
    println!(
        "kernel:  {BYTES_PER_UPDATE} bytes moved per lattice update (9 f32 loads + 9 stores + the node's flag word), two population buffers, one dispatch per step"
    );
    println!();
    println!("{:<44} {:>10} {:>7} {:>10} {:>9} {:>9} {:>10}", "case", "cells", "steps", "upload ms", "seconds", "MLUPS", "bandwidth");
    let show_moving = |m: &Measurement, upload: Option<f64>, bytes_per_update: usize| {
        let fraction = m.mlups() * 1e6 * bytes_per_update as f64 / bandwidth;
        let upload = upload.map_or("".to_string(), |u| format!("{:.1}", 1e3 * u));
        println!("{:<44} {:>10} {:>7} {:>10} {:>9.3} {:>9.0} {:>9.0}%", m.label, m.cells, m.steps, upload, m.seconds, m.mlups(), 100.0 * fraction);
    };
    let show = |m: &Measurement, upload: Option<f64>| show_moving(m, upload, BYTES_PER_UPDATE);
    // The solver's own context, made before the solve is timed.
    let solving = if hardware_only { SolverChoice::Auto } else { SolverChoice::Gpu };
    GpuContext::shared(adapters)?;
    for case in cases {
        // A lattice larger than the adapter binds is refused with the reason; the rest still run.
        let measured = match stepping(&format!("{} step", case.label), &context, &case.domain, &case.params, case.steps, 3) {
            Ok(measured) => measured,
            Err(why) => {
                println!("{:<44} not run: {why}", format!("{} step", case.label));
                continue;
            }
        };
        let m = &measured.measurement;
        show(m, Some(measured.upload));
        println!("  of which encoding and submitting the {} dispatches took {:.1} ms (CPU)", m.steps, 1e3 * measured.submit);
        if case.arena {
            show(&solver(&format!("{} solve", case.label), &case.domain, &case.params, solving, 1, case.steps)?, None);
            println!("  {} arena steps: {:.3} s stepping (goal on an H100: ≤ 0.1 s)", m.steps, m.seconds);
        }
    }
    let rooms = room_cases(pipeline)?;
    if !rooms.is_empty() {
        println!();
        println!("3-D (D3Q19): {BYTES_PER_UPDATE_3D} bytes moved per lattice update (19 f32 loads + 19 stores + the node's flag word)");
    }
    for case in &rooms {
        let label = format!("{} step", case.label);
        match stepping3(&label, &context, &case.domain, &case.params, steps_3d, 3) {
            Ok(measured) => show_moving(&measured.measurement, Some(measured.upload), BYTES_PER_UPDATE_3D),
            Err(why) => println!("{label:<44} not run: {why}"),
        }
    }
    Ok(())
}

#[cfg(not(feature = "gpu"))]
fn bench_lbm_gpu(cases: &[LbmCase], pipeline: &Pipeline, steps_3d: u64, hardware_only: bool) -> Result<()> {
    if hardware_only {
        println!("--solver auto: this wespr was built without the `gpu` feature; benchmarking the CPU");
        bench_lbm_cpu(cases)?;
        return bench_lbm_cpu3(pipeline, steps_3d);
    }
    anyhow::bail!("--solver gpu: this wespr was built without the `gpu` feature; rebuild with default features")
}

/// Best wall time of `repeats` (at least one) calls of `f`, seconds: the least disturbed run on
/// a shared machine.
fn best_of(repeats: usize, f: &mut dyn FnMut()) -> f64 {
    (0..repeats.max(1))
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Cells along the arena at `resolution`, or what to change.
fn arena_shape(scene: &crate::scene::Scene, resolution: f64) -> Result<(usize, usize)> {
    GridParams { resolution_m: resolution }.shape(scene).map_err(anyhow::Error::msg)
}
