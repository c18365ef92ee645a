//! `wespr capture render`: the synthetic captures of `datasets/` (a point cloud, a depth image
//! with its camera, the tag list, and a capture TOML for each), rendered from a pipeline's scene.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Result, bail};

use crate::config::Pipeline;
use crate::output_dir::{OutputDir, Overwrite};
use crate::perception::cloud::{write_pcd, write_ply_binary};
use crate::perception::depth::write_depth_png;
use crate::perception::synth::{CaptureNoise, overhead_camera, render_cloud, render_depth};
use crate::scene::Scene;

#[derive(Debug, clap::Args)]
pub struct CaptureArgs {
    #[command(subcommand)]
    command: CaptureCommand,
}

#[derive(Debug, clap::Subcommand)]
enum CaptureCommand {
    /// Render a synthetic capture of a pipeline's scene: cloud.{ply,pcd} (surfaces sampled with
    /// noise, dropouts, holes and outliers), depth.png (16-bit millimetres from an overhead camera
    /// with lens distortion, stereo-like noise, dropouts and flying pixels), tags.csv (start, goal
    /// and fans at the scene's positions) and cloud.toml / depth.toml to point a pipeline's
    /// `[scene] capture` at. Deterministic for a seed.
    Render(RenderArgs),
}

#[derive(Debug, clap::Args)]
struct RenderArgs {
    /// Pipeline whose scene to render (its [scene] must be a scene file or inline).
    pipeline: PathBuf,
    /// Directory for the capture's files (created if missing). A file there of the same name is
    /// replaced only if wespr wrote it and it is unedited (or holds the same bytes).
    #[arg(long)]
    out: PathBuf,
    /// Replace capture files in OUT that wespr did not write there or that were edited since.
    #[arg(long)]
    force: bool,
    /// Surface density of the point cloud, points per m².
    #[arg(long, default_value_t = 20_000.0)]
    points_per_m2: f64,
    /// Cloud file format.
    #[arg(long, value_enum, default_value_t = CloudFile::Ply)]
    cloud_format: CloudFile,
    /// Height of the overhead depth camera above the floor, m.
    #[arg(long, default_value_t = 3.0)]
    camera_height: f64,
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum CloudFile {
    /// Binary little-endian PLY.
    Ply,
    /// Binary PCD.
    Pcd,
}

pub fn capture(args: &CaptureArgs) -> Result<()> {
    match &args.command {
        CaptureCommand::Render(r) => render(r),
    }
}

fn render(args: &RenderArgs) -> Result<()> {
    if !(args.points_per_m2.is_finite() && args.points_per_m2 > 0.0) {
        bail!("--points-per-m2 must be a positive number, got {}", args.points_per_m2);
    }
    if !(args.camera_height.is_finite() && args.camera_height > 0.5) {
        bail!("--camera-height must be above 0.5 m, got {}", args.camera_height);
    }
    let pipeline = Pipeline::load(&args.pipeline)?;
    let scene = &pipeline.scene;
    let noise = CaptureNoise::default();
    let cloud = render_cloud(scene, args.points_per_m2, &noise, args.seed);
    let (cloud_name, cloud_bytes) = match args.cloud_format {
        CloudFile::Ply => ("cloud.ply", write_ply_binary(&cloud)),
        CloudFile::Pcd => ("cloud.pcd", write_pcd(&cloud, true)),
    };
    let (intrinsics, pose) = overhead_camera(scene.arena, args.camera_height);
    let depth = render_depth(scene, &intrinsics, &pose, &noise, args.seed.wrapping_add(1));
    let out = &args.out;
    // Named without the pipeline's path, so a render from anywhere writes the same bytes.
    let source = format!("wespr capture render --seed {}", args.seed);
    let depth_png = write_depth_png(&depth, 0.001);
    let tags = tags_csv(scene, &source);
    let cloud_toml = format!("{}\n[cloud]\nfile = \"{cloud_name}\"   # world frame, metres\n", header(scene, &source, "a point cloud"));
    let [w, x, y, z] = [pose.rotation.w, pose.rotation.i, pose.rotation.j, pose.rotation.k].map(tidy);
    let d = intrinsics.distortion.map(tidy);
    let depth_toml = format!(
        "{}\n[depth]\nfile = \"depth.png\"        # 16-bit, depth along the optical axis\nmetres_per_unit = 0.001   # millimetres\n\n\
         [depth.intrinsics]        # pinhole, OpenCV axes (x right, y down, z forward)\nwidth = {}\nheight = {}\nfx = {}\nfy = {}\ncx = {}\ncy = {}\n\
         distortion = [{}, {}, {}, {}, {}]   # k1, k2, p1, p2, k3\n\n\
         [depth.pose]              # camera to world: world = rotation · camera + position\nposition = [{}, {}, {}]\nrotation_wxyz = [{w}, {x}, {y}, {z}]\n",
        header(scene, &source, "a depth image"),
        intrinsics.width,
        intrinsics.height,
        tidy(intrinsics.fx),
        tidy(intrinsics.fy),
        tidy(intrinsics.cx),
        tidy(intrinsics.cy),
        d[0],
        d[1],
        d[2],
        d[3],
        d[4],
        tidy(pose.position.x),
        tidy(pose.position.y),
        tidy(pose.position.z),
    );
    let mut dir = OutputDir::open(out)?;
    dir.put_all(
        &[
            (cloud_name, &cloud_bytes),
            ("depth.png", &depth_png),
            ("tags.csv", tags.as_bytes()),
            ("cloud.toml", cloud_toml.as_bytes()),
            ("depth.toml", depth_toml.as_bytes()),
        ],
        Overwrite { allowed: args.force, flag: "--force" },
    )?;
    dir.save()?;
    let measured = depth.depth_m.iter().filter(|&&v| v.is_finite() && v > 0.0).count();
    println!(
        "{}: {} points in {cloud_name}, {} × {} depth.png ({:.1} % of pixels measured), tags.csv, cloud.toml, depth.toml",
        out.display(),
        cloud.len(),
        depth.width,
        depth.height,
        100.0 * measured as f64 / depth.depth_m.len() as f64
    );
    Ok(())
}

/// The scene facts a capture does not show, common to both capture files.
fn header(scene: &Scene, source: &str, what: &str) -> String {
    let walls: Vec<String> = scene.walls.iter().map(|s| format!("\"{}\"", s.name())).collect();
    format!(
        "# A synthetic capture of scene {:?}: {what}, rendered by `{source}`.\n\
         # Obstacles come from the capture; start, goal and fans from the tags.\n\
         name = \"{}\"\nh_min = {}          # flight altitude, m\ndrone_radius = {}\ntags = \"tags.csv\"\n\n\
         [arena]\nsize = [{}, {}]\nwalls = [{}]\n",
        scene.name,
        scene.name,
        scene.h_min,
        scene.drone_radius,
        scene.arena.x,
        scene.arena.y,
        walls.join(", ")
    )
}

/// One AprilTag per start, goal and fan, at the scene's positions (detector error is not modelled).
fn tags_csv(scene: &Scene, source: &str) -> String {
    let mut csv = format!("# Tags of scene {:?}, written by `{source}`.\nid,role,x,y,yaw_deg,speed,outlet_width\n", scene.name);
    let _ = writeln!(csv, "0,start,{},{},0,,", scene.start.x, scene.start.y);
    let _ = writeln!(csv, "1,goal,{},{},0,,", scene.goal.x, scene.goal.y);
    for (k, fan) in scene.fans.iter().enumerate() {
        let yaw = fan.direction.y.atan2(fan.direction.x).to_degrees();
        let speed = fan.setting.map_or_else(|| fan.speed_mps.to_string(), |s| s.name().to_owned());
        let _ = writeln!(csv, "{},fan,{},{},{},{speed},{}", 10 + k, fan.position.x, fan.position.y, tidy(yaw), fan.outlet_width);
    }
    csv
}

/// To 1e-9, so a fan at 90° is written 90, not 90.00000000000001, and a zero quaternion part 0,
/// not 6e-17 (or -0).
fn tidy(v: f64) -> f64 {
    (v * 1e9).round() / 1e9 + 0.0
}
