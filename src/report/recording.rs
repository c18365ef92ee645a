//! The Rerun recording of one environment (`reports/<pipeline>/<pipeline>.rrd`, opened by `wespr view`):
//! the maps, obstacles and planned paths as static data, every flight on the `time` timeline, and a
//! default layout with one tab per map beside the flight plots.
//!
//! Everything spatial lives in one metric 3D space, `world` (metres, z up), because the flights are
//! 3D and the rasters are `GridMap`s: 0.36's archetype for a raster placed in scene units (cell size
//! and lower-left corner), drawn by the 3D view. (An `Image` under a scaling `Transform3D` is drawn
//! only in 2D views, or in 3D under a pinhole, so it could not share a view with the flights.) The
//! maps are slices at the flight altitude `h_min`, so they and the planned paths lie at z = `h_min`,
//! where the drone flies; obstacles are outlined as prisms from the floor to their height.
//!
//! ```text
//! world                        view coordinates (right-handed, z up)
//! world/arena                  arena outline at the flight altitude
//! world/occupancy              GridMap of the occupancy grid on the floor (ROS values 0 / 100, RViz map colours)
//! world/wind/speed             GridMap of the mean wind speed on the floor (viridis over 0 … max m/s; walls grey)
//! world/wind/arrows            Arrows3D of the mean wind at the flight altitude, 10 cm lattice (longest = 9 cm)
//! world/wind/rms               GridMap of the RMS fluctuation on the floor (viridis over the speed map's 0 … max m/s)
//! world/cost/{base,wespr}      GridMaps of both cost maps on the floor (one viridis range; dilated obstacles grey)
//! legend                       TextDocument: each map's colour key, its physical range
//! world/obstacles/<name>       LineStrips3D prism of each obstacle
//! world/fans/<name>            Arrows3D: outlet and jet direction, labelled with the speed
//! world/start_goal             Points3D, labelled
//! world/paths/<planner>/astar  LineStrips3D of the A* cell centres (thin)
//! world/paths/<planner>/bezier LineStrips3D of the refined curve's samples (thick)
//! world/paths/<planner>/label  Points3D: the planner's name, a third (Base) or two thirds (WESPR)
//!                              along its curve, so the labels never share a spot
//! world/flights/<flight>/track   LineStrips3D of the whole flown track (static)
//! world/flights/<flight>/pose    Points3D on `time`, the drone's radius
//! world/flights/<flight>/setpoint  Points3D on `time`, white, half the drone's radius
//! plots/deviation/<flight>       Scalars on `time`: ‖p − setpoint‖, m; named `<Planner> <condition>`, so
//!                                the legend has one entry per planner and condition
//! plots/setpoint_speed/<flight>  Scalars on `time`: ‖setpoint velocity‖, m/s
//! events/<flight>                TextLog on `time`: take-off, collisions (WARN), landing; the text names the flight
//! ```
//!
//! `<flight>` is `<planner>/<condition>/<trial>` (`wespr/wind/03`), so the entity tree and the
//! plots' legends fold by planner and condition; a flight without those labels is its name.
//! The plots are grouped by quantity, not by flight, so one time-series view per quantity can
//! select its subtree (entity queries match subtrees, not a wildcard in the middle of a path).
//! Base flights are orange, WESPR flights blue; flights without wind are drawn lighter.
//!
//! Rasters are coloured here (RGBA) rather than sent as floats with a viewer colormap: `GridMap`
//! has no value range, so how the viewer would stretch floats is unspecified, while baked colours
//! look the same in every viewer; the ranges are in the `legend` document beside the plots. The
//! maps lie on the floor, under the paths and the drone markers at the flight altitude.
//!
//! The data is deterministic, the bytes are not: row and chunk ids are time-based random ids, and
//! the blueprint (its store id, view and container ids) is random too; the view properties the
//! SDK cannot attach (camera, legend corners) are sent into that store after it. Nothing carries wall-clock
//! time: all data is static or sent as columns, which inject no `log_time`, and with an explicit
//! recording id the SDK sends no start time.

use anyhow::{Context, Result, ensure};
use nalgebra::{Point2, Vector3};
use rerun::blueprint::components::{Corner2D, Eye3DKind};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, ContainerLike, Horizontal, Spatial3DView, Tabs, TextDocumentView, TextLogView, TimePanel, TimeSeriesView,
    Vertical,
};
use rerun::components::Colormap;
use rerun::external::re_log_types::BlueprintActivationCommand;
use rerun::external::re_sdk_types::blueprint::archetypes::{EyeControls3D, PlotLegend};
use rerun::log::LogMsg;
use rerun::{
    Archetype, Arrows3D, AsComponents, ChannelDatatype, ColorModel, EntityPath, EntityPathPart, GridMap, ImageFormat, LineStrip3D, LineStrips3D,
    Points3D, RecordingStream, RecordingStreamBuilder, Scalars, SerializedComponentBatch, SeriesLines, StoreKind, TextDocument, TextLog, TimeColumn,
    ViewCoordinates,
};

use super::EnvData;
use crate::flight::{Condition, EventKind, FlightLog};
use crate::grid::GridFrame;
use crate::metrics::Track;
use crate::metrics::experiment::{flown_track, setpoint_track};
use crate::plan::Planner;

const APP_ID: &str = "wespr";
const TIMELINE: &str = "time";
/// Flights are logged at most this often: simulated logs are 100 Hz, motion capture may be denser.
const MAX_RATE_HZ: f64 = 100.0;
/// Wind arrows every this many metres.
const ARROW_SPACING_M: f64 = 0.1;
/// Arrows slower than this fraction of the fastest are left out: they would be dots.
const ARROW_MIN_FRACTION: f64 = 0.01;
/// The height of the maps: the floor, so the paths and the drone markers at the flight altitude
/// are not cut by an opaque map.
const FLOOR: f32 = 0.0;
/// Cells the planner or the flow cannot enter.
const BLOCKED: [u8; 4] = [90, 90, 90, 255];

/// The whole environment as a Rerun recording (.rrd bytes), application id "wespr", recording id
/// `wespr-<pipeline>`. Kept in memory so the report stage writes the file atomically.
pub fn recording(env: &EnvData) -> Result<Vec<u8>> {
    let (rec, storage) = RecordingStreamBuilder::new(APP_ID)
        .recording_id(format!("wespr-{}", env.pipeline))
        // Ignore the RERUN=off environment variable: a report is a file, not live logging.
        .enabled(true)
        .memory()
        .context("open an in-memory Rerun recording")?;
    let layout = Layout::of(env);
    send_blueprint(&rec, &layout)?;
    rec.send_recording_name(format!("wespr {}", env.pipeline))?;
    log_world(&rec, env, &layout)?;
    for (name, flight) in &env.flights {
        log_flight(&rec, env, name, flight).with_context(|| format!("flight {name}"))?;
    }
    storage.drain_as_bytes().context("encode the Rerun recording")
}

/// An entity path from parts, escaped: obstacle and flight names come from files.
fn entity(parts: &[&str]) -> EntityPath {
    EntityPath::new(parts.iter().map(|p| EntityPathPart::new(*p)).collect())
}

/// The colour ranges the rasters share with the legend that states them, and where the 3-D
/// views' camera starts.
struct Layout {
    speed: (f64, f64),
    rms: (f64, f64),
    cost: (f64, f64),
    /// (eye, target), m, world frame.
    camera: ([f32; 3], [f32; 3]),
}

/// A blueprint with the view properties the Rust blueprint API of Rerun 0.36 cannot attach to a
/// view (`View::add_property` is crate-private there): each is logged at `<view path>/<archetype>`
/// of the same blueprint store, where the viewer looks for it.
struct LayoutBlueprint {
    blueprint: Blueprint,
    properties: Vec<(EntityPath, Vec<SerializedComponentBatch>)>,
}

/// Sends the layout: the SDK's own messages for the blueprint, captured from a scratch stream,
/// then the view properties in the same blueprint store, then the activation.
fn send_blueprint(rec: &RecordingStream, layout: &Layout) -> Result<()> {
    let LayoutBlueprint { blueprint, properties } = layout.blueprint();
    let (scratch, captured) = RecordingStreamBuilder::new(APP_ID).enabled(true).memory().context("open a scratch Rerun stream")?;
    blueprint.send(&scratch, BlueprintActivation { make_active: false, make_default: false })?;
    let mut messages: Vec<LogMsg> = captured
        .take()
        .into_iter()
        .filter(|m| m.store_id().kind() == StoreKind::Blueprint && !matches!(m, LogMsg::BlueprintActivationCommand(_)))
        .collect();
    let blueprint_id = messages.first().map(|m| m.store_id().clone()).context("the Rerun SDK sent no blueprint")?;
    let (props, props_captured) = RecordingStreamBuilder::new(APP_ID)
        .recording_id(blueprint_id.recording_id().clone())
        .blueprint()
        .enabled(true)
        .memory()
        .context("open the blueprint's property stream")?;
    // The timeline every blueprint row is on.
    props.set_time_sequence("blueprint", 0);
    for (path, batches) in properties {
        props.log_serialized_batches(path, false, batches)?;
    }
    messages.extend(props_captured.take().into_iter().filter(|m| !matches!(m, LogMsg::SetStoreInfo(_))));
    // Active as well as default: the viewer otherwise keeps a layout it stored for "wespr" earlier.
    rec.send_blueprint(messages, BlueprintActivationCommand { blueprint_id, make_active: true, make_default: true });
    Ok(())
}

/// `view` with a view property, recorded in `properties` under the view's blueprint path.
fn with_property<P: Archetype + AsComponents>(
    view: impl Into<ContainerLike>,
    property: P,
    properties: &mut Vec<(EntityPath, Vec<SerializedComponentBatch>)>,
) -> ContainerLike {
    let view = view.into();
    if let ContainerLike::View(v) = &view {
        properties.push((v.blueprint_path().join(&EntityPath::from_single_string(P::name().short_name())), property.as_serialized_batches()));
    }
    view
}

/// Where the 3-D views' camera starts for an arena of `width` × `depth` metres: above the near
/// long side, looking at the arena's centre from 40° above the floor, 1.05 × the longer side
/// back. Both were chosen by rendering env2's recording (scripts/render-recording): at 0.85 the
/// start and goal touched the view's edges; at 1.05 the arena spans the view with a margin.
fn camera(width: f32, depth: f32) -> ([f32; 3], [f32; 3]) {
    let target = [width / 2.0, depth / 2.0, 0.0];
    let distance = 1.05 * width.max(depth);
    let elevation = 40_f32.to_radians();
    let eye = [target[0], target[1] - distance * elevation.cos(), distance * elevation.sin()];
    (eye, target)
}

impl Layout {
    fn of(env: &EnvData) -> Layout {
        let field = &env.field;
        let free = |values: &[f32], blocked: &[bool]| -> Vec<f64> {
            values.iter().zip(blocked).filter(|(v, b)| !**b && v.is_finite()).map(|(v, _)| *v as f64).collect()
        };
        let upto_max = |values: Vec<f64>| (0.0, values.into_iter().fold(0.0, f64::max));
        let costs: Vec<f64> = [&env.costmap.base, &env.costmap.wespr].into_iter().flat_map(|c| free(c, &env.costmap.obstacle)).collect();
        let lo = costs.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = costs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let speed = upto_max(free(&field.speed, &field.solid));
        Layout {
            speed,
            // The RMS on the speed's scale: a fluctuation of a few mm/s stays dark instead of
            // being stretched over the whole colour range to look like turbulence.
            rms: (0.0, speed.1.max(upto_max(free(&field.rms, &field.solid)).1)),
            cost: if lo.is_finite() { (lo, hi) } else { (0.0, 0.0) },
            camera: camera(env.scene.arena.x as f32, env.scene.arena.y as f32),
        }
    }

    /// Each map's colour key with its physical range, as Markdown.
    fn legend(&self) -> String {
        format!(
            "**Colour keys** (viridis, dark → bright; grey: blocked)\n\n\
             - Speed: mean wind {:.2} – {:.2} m/s\n\
             - RMS: fluctuation {:.2} – {:.2} m/s (the speed's scale)\n\
             - Cost: {:.2} – {:.2} (both planners' maps)\n\
             - Occupancy: free / occupied\n\n\
             Base flights orange, WESPR blue; lighter without wind. White dots: the setpoints.",
            self.speed.0, self.speed.1, self.rms.0, self.rms.1, self.cost.0, self.cost.1
        )
    }

    /// Maps in tabs (each map with the obstacles, paths and flights over it), the plots beside.
    fn blueprint(&self) -> LayoutBlueprint {
        let overlay = [
            "+ /world",
            "+ /world/arena",
            "+ /world/obstacles/**",
            "+ /world/fans/**",
            "+ /world/start_goal",
            "+ /world/paths/**",
            "+ /world/flights/**",
        ];
        let mut properties = Vec::new();
        let (eye, target) = self.camera;
        let mut map = |name: &str, maps: &[&str]| -> ContainerLike {
            let contents = overlay.iter().map(|q| q.to_string()).chain(maps.iter().map(|m| format!("+ /world/{m}")));
            let view = Spatial3DView::new(name).with_origin("/world").with_contents(contents);
            let camera = EyeControls3D::new().with_kind(Eye3DKind::Orbital).with_position(eye).with_look_target(target).with_eye_up([0.0, 0.0, 1.0]);
            with_property(view, camera, &mut properties)
        };
        // Short tab names, so every tab fits; the colour keys are in the legend.
        let tabs = Tabs::new([
            map("Speed", &["wind/speed", "wind/arrows"]),
            map("RMS", &["wind/rms", "wind/arrows"]),
            map("Cost Base", &["cost/base"]),
            map("Cost WESPR", &["cost/wespr"]),
            map("Occupancy", &["occupancy"]),
        ]);
        // The legends top right: a flight has landed by then, while the first seconds are the
        // take-off, where the deviation and the speed change most.
        let mut plot = |name: &str, origin: &str| -> ContainerLike {
            let legend = PlotLegend::new().with_corner(Corner2D::RightTop);
            with_property(TimeSeriesView::new(name).with_origin(origin), legend, &mut properties)
        };
        let deviation = plot("Tracking deviation ‖p − setpoint‖ (m)", "/plots/deviation");
        let speed = plot("Setpoint speed (m/s)", "/plots/setpoint_speed");
        let plots = Vertical::new([
            TextDocumentView::new("Colour keys").with_origin("/legend").into(),
            deviation,
            speed,
            TextLogView::new("Flight events").with_origin("/events").into(),
        ])
        .with_row_shares(vec![1.0, 1.0, 1.0, 0.8]);
        let blueprint = Blueprint::new(Horizontal::new([tabs.into(), plots.into()]).with_column_shares(vec![2.0, 1.0]))
            .with_time_panel(TimePanel::new().with_timeline(TIMELINE));
        LayoutBlueprint { blueprint, properties }
    }
}

fn log_world(rec: &RecordingStream, env: &EnvData, layout: &Layout) -> Result<()> {
    let scene = &env.scene;
    let z = scene.h_min as f32;
    rec.log_static("legend", &TextDocument::new(layout.legend()).with_media_type(rerun::components::MediaType::markdown()))?;
    let at = |p: Point2<f64>| [p.x as f32, p.y as f32, z];
    rec.log_static("world", &ViewCoordinates::RIGHT_HAND_Z_UP())?;

    let (w, h) = (scene.arena.x as f32, scene.arena.y as f32);
    let outline = LineStrip3D::from_iter([[0.0, 0.0, z], [w, 0.0, z], [w, h, z], [0.0, h, z], [0.0, 0.0, z]]);
    rec.log_static("world/arena", &LineStrips3D::new([outline]).with_colors([[160, 160, 160]]).with_radii([0.003_f32]))?;

    let grid = &env.grid;
    let occupancy: Vec<u8> = grid.solid.iter().map(|&s| if s { 100 } else { 0 }).collect();
    let occupancy = grid_map(&grid.frame(), FLOOR, occupancy, ColorModel::L).context("occupancy grid")?.with_colormap(Colormap::RvizMap);
    rec.log_static("world/occupancy", &occupancy)?;

    let field = &env.field;
    let frame = field.frame();
    let speed = coloured(&frame, &field.speed, &field.solid, layout.speed).context("wind speed")?;
    rec.log_static("world/wind/speed", &grid_map(&frame, FLOOR, speed, ColorModel::RGBA).context("wind speed")?)?;
    let rms = coloured(&frame, &field.rms, &field.solid, layout.rms).context("wind RMS")?;
    rec.log_static("world/wind/rms", &grid_map(&frame, FLOOR, rms, ColorModel::RGBA).context("wind RMS")?)?;
    rec.log_static("world/wind/arrows", &wind_arrows(env, layout.speed.1))?;

    let costmap = &env.costmap;
    for (name, values) in [("base", &costmap.base), ("wespr", &costmap.wespr)] {
        let rgba = coloured(&costmap.frame, values, &costmap.obstacle, layout.cost).with_context(|| format!("{name} cost map"))?;
        rec.log_static(
            entity(&["world", "cost", name]),
            &grid_map(&costmap.frame, FLOOR, rgba, ColorModel::RGBA).with_context(|| format!("{name} cost map"))?,
        )?;
    }

    for obstacle in &scene.obstacles {
        let top = obstacle.height as f32;
        let ring = |z: f32| {
            LineStrip3D::from_iter(
                obstacle.footprint.vertices().iter().chain(obstacle.footprint.vertices().first()).map(|v| [v.x as f32, v.y as f32, z]),
            )
        };
        let edges =
            obstacle.footprint.vertices().iter().map(|v| LineStrip3D::from_iter([[v.x as f32, v.y as f32, 0.0], [v.x as f32, v.y as f32, top]]));
        let strips: Vec<LineStrip3D> = [ring(0.0), ring(top)].into_iter().chain(edges).collect();
        let n = strips.len();
        let labels = std::iter::once(obstacle.name.clone()).chain(std::iter::repeat_n(String::new(), n - 1));
        rec.log_static(
            entity(&["world", "obstacles", &obstacle.name]),
            &LineStrips3D::new(strips).with_colors([[200, 200, 200]]).with_radii([0.004_f32]).with_labels(labels),
        )?;
    }
    for fan in &scene.fans {
        let jet = fan.direction * 0.25;
        rec.log_static(
            entity(&["world", "fans", &fan.name]),
            &Arrows3D::from_vectors([[jet.x as f32, jet.y as f32, 0.0]])
                .with_origins([at(fan.position)])
                .with_colors([[0, 200, 220]])
                .with_radii([0.01_f32])
                .with_labels([format!("{} {:.2} m/s", fan.name, fan.speed_mps)]),
        )?;
    }
    rec.log_static(
        "world/start_goal",
        &Points3D::new([at(scene.start), at(scene.goal)])
            .with_colors([[40, 200, 80], [220, 50, 50]])
            .with_radii([0.03_f32])
            .with_labels(["start", "goal"]),
    )?;

    for path in &env.plans.paths {
        let colour = planner_colour(Some(path.planner));
        let astar = LineStrip3D::from_iter(path.astar.iter().map(|&p| at(p)));
        rec.log_static(
            entity(&["world", "paths", path.planner.name(), "astar"]),
            &LineStrips3D::new([astar]).with_colors([[colour[0], colour[1], colour[2], 150]]).with_radii([0.004_f32]),
        )?;
        let curve = LineStrip3D::from_iter(path.samples.iter().map(|s| at(s.position)));
        rec.log_static(
            entity(&["world", "paths", path.planner.name(), "bezier"]),
            &LineStrips3D::new([curve]).with_colors([colour]).with_radii([0.008_f32]),
        )?;
        // Both curves share their ends: label each at its own fraction of its length.
        let fraction = if path.planner == Planner::Base { 1.0 / 3.0 } else { 2.0 / 3.0 };
        if let Some(s) = path.samples.get(((path.samples.len() as f64 - 1.0) * fraction).round() as usize) {
            rec.log_static(
                entity(&["world", "paths", path.planner.name(), "label"]),
                &Points3D::new([at(s.position)]).with_colors([colour]).with_radii([0.012_f32]).with_labels([path.planner.label()]),
            )?;
        }
    }
    Ok(())
}

/// A raster on `frame` as a `GridMap` at height `z`. Rerun reads image rows top first, the grid is
/// stored from the south row: rows are reversed here so that the south row lies at the grid origin.
fn grid_map(frame: &GridFrame, z: f32, pixels: Vec<u8>, model: ColorModel) -> Result<GridMap> {
    let channels = model.num_channels();
    let row = frame.nx * channels;
    ensure!(pixels.len() == frame.cells() * channels, "{} values for a {} × {} grid of {channels} channel(s)", pixels.len(), frame.nx, frame.ny);
    let top_first: Vec<u8> = pixels.chunks_exact(row.max(1)).rev().flatten().copied().collect();
    let format = ImageFormat::from_color_model([frame.nx as u32, frame.ny as u32], model, ChannelDatatype::U8);
    Ok(GridMap::new(top_first, format, frame.resolution as f32).with_translation([frame.origin.x as f32, frame.origin.y as f32, z]))
}

/// RGBA pixels of `values` (per cell, south row first) in viridis over `range`; blocked cells grey.
fn coloured(frame: &GridFrame, values: &[f32], blocked: &[bool], (lo, hi): (f64, f64)) -> Result<Vec<u8>> {
    ensure!(
        values.len() == frame.cells() && blocked.len() == frame.cells(),
        "{} values and {} mask cells for a {} × {} grid",
        values.len(),
        blocked.len(),
        frame.nx,
        frame.ny
    );
    let span = if hi > lo { hi - lo } else { 1.0 };
    Ok(values
        .iter()
        .zip(blocked)
        .flat_map(|(&v, &is_blocked)| {
            if is_blocked {
                BLOCKED
            } else {
                let [r, g, b] = viridis((v as f64 - lo) / span);
                [r, g, b, 255]
            }
        })
        .collect())
}

/// The figures' viridis, as RGB bytes.
fn viridis(t: f64) -> [u8; 3] {
    let c = super::figures::style::viridis(t);
    [c.0, c.1, c.2]
}

/// The mean wind on a lattice every [`ARROW_SPACING_M`], arrows scaled so the fastest spans 90 % of
/// the spacing; cells in walls and near-calm cells are left out.
fn wind_arrows(env: &EnvData, max_speed: f64) -> Arrows3D {
    let field = &env.field;
    let frame = field.frame();
    let stride = ((ARROW_SPACING_M / frame.resolution).round() as usize).max(1);
    let spacing = stride as f64 * frame.resolution;
    let scale = if max_speed > 0.0 { 0.9 * spacing / max_speed } else { 0.0 };
    let z = env.scene.h_min as f32;
    let (mut origins, mut vectors) = (Vec::new(), Vec::new());
    for j in (stride / 2..frame.ny).step_by(stride) {
        for i in (stride / 2..frame.nx).step_by(stride) {
            let k = j * frame.nx + i;
            let (Some(&ux), Some(&uy), Some(&speed)) = (field.ux.get(k), field.uy.get(k), field.speed.get(k)) else { continue };
            // NaN speeds are not fast.
            let fast = speed as f64 > ARROW_MIN_FRACTION * max_speed;
            if field.solid.get(k).copied().unwrap_or(true) || !fast {
                continue;
            }
            let c = frame.centre(i, j);
            origins.push([c.x as f32, c.y as f32, z]);
            vectors.push([(ux as f64 * scale) as f32, (uy as f64 * scale) as f32, 0.0]);
        }
    }
    Arrows3D::from_vectors(vectors).with_origins(origins).with_colors([[255, 255, 255]]).with_radii([0.004_f32])
}

fn planner_colour(planner: Option<Planner>) -> [u8; 3] {
    match planner {
        Some(Planner::Base) => [240, 130, 20],
        Some(Planner::BaseStar) => [240, 190, 40],
        Some(Planner::Wespr) => [30, 110, 230],
        Some(Planner::BaseCompensated) => [204, 121, 167],
        Some(Planner::WesprCompensated) => [0, 158, 115],
        None => [150, 150, 150],
    }
}

/// The planner's colour, halfway to white without wind, so the paired trials tell apart.
fn flight_colour(flight: &FlightLog) -> [u8; 3] {
    let c = planner_colour(flight.meta.planner);
    match flight.meta.condition {
        Some(Condition::NoWind) => c.map(|v| ((v as u16 + 255) / 2) as u8),
        _ => c,
    }
}

/// Indices of samples at least `min_dt` apart, the first kept: at most 1/`min_dt` a second. The
/// tolerance keeps every sample of a log written at exactly that rate despite rounding.
fn thin(times: &[f64], min_dt: f64) -> Vec<usize> {
    let mut kept = Vec::with_capacity(times.len());
    let mut last = f64::NEG_INFINITY;
    for (i, &t) in times.iter().enumerate() {
        if t - last >= min_dt * (1.0 - 1e-6) {
            kept.push(i);
            last = t;
        }
    }
    kept
}

/// A flight's place in the entity tree: planner / condition / trial, or its name.
fn flight_parts<'a>(name: &'a str, flight: &FlightLog) -> Vec<std::borrow::Cow<'a, str>> {
    match (flight.meta.planner, flight.meta.condition, flight.meta.trial) {
        (Some(p), Some(c), Some(k)) => vec![p.name().into(), c.name().into(), format!("{k:02}").into()],
        _ => vec![name.into()],
    }
}

fn log_flight(rec: &RecordingStream, env: &EnvData, name: &str, flight: &FlightLog) -> Result<()> {
    let parts = flight_parts(name, flight);
    let under = |prefix: &[&str], leaf: Option<&str>| {
        let mut all: Vec<&str> = prefix.to_vec();
        all.extend(parts.iter().map(|p| p.as_ref()));
        all.extend(leaf);
        entity(&all)
    };
    // The plots' legend merges series of one name: one entry per planner and condition, not
    // one per trial (the entity tree tells the trials apart).
    let legend_name = match (flight.meta.planner, flight.meta.condition) {
        (Some(p), Some(c)) => format!("{} {}", p.label(), c.name().replace('_', " ")),
        _ => name.to_owned(),
    };
    let flown = flown_track(flight).context("pose stream")?;
    let kept = thin(flown.times(), 1.0 / MAX_RATE_HZ);
    let times: Vec<f64> = kept.iter().map(|&i| flown.times()[i]).collect();
    let positions: Vec<Vector3<f64>> = kept.iter().map(|&i| flown.positions()[i]).collect();
    let xyz = |p: &Vector3<f64>| [p.x as f32, p.y as f32, p.z as f32];
    let time = || [TimeColumn::new_duration_secs(TIMELINE, times.iter().copied())];
    let colour = flight_colour(flight);

    let track = LineStrip3D::from_iter(positions.iter().map(xyz));
    rec.log_static(under(&["world", "flights"], Some("track")), &LineStrips3D::new([track]).with_colors([colour]).with_radii([0.003_f32]))?;
    let pose = under(&["world", "flights"], Some("pose"));
    rec.log_static(pose.clone(), &Points3D::update_fields().with_colors([colour]).with_radii([env.scene.drone_radius as f32]))?;
    rec.send_columns(pose, time(), Points3D::update_fields().with_positions(positions.iter().map(xyz)).columns_of_unit_batches()?)?;

    // A flight without setpoints (motion capture) has no deviation to plot.
    if let Some(reference) = setpoint_track(flight) {
        let setpoints: Vec<Vector3<f64>> = times.iter().map(|&t| reference.position_at(t)).collect();
        let setpoint = under(&["world", "flights"], Some("setpoint"));
        rec.log_static(
            setpoint.clone(),
            &Points3D::update_fields().with_colors([[255, 255, 255]]).with_radii([0.5 * env.scene.drone_radius as f32]),
        )?;
        rec.send_columns(setpoint, time(), Points3D::update_fields().with_positions(setpoints.iter().map(xyz)).columns_of_unit_batches()?)?;

        // The deviation exactly as the metrics define it (setpoint interpolated at the pose time).
        let deviation: Vec<f64> = positions.iter().zip(&setpoints).map(|(p, s)| (p - s).norm()).collect();
        // Velocities interpolate like positions; the setpoint times are already validated.
        let velocity = Track::new(flight.setpoint.iter().map(|s| s.t).collect(), flight.setpoint.iter().map(|s| s.velocity).collect())
            .context("setpoint velocities")?;
        let speed: Vec<f64> = times.iter().map(|&t| velocity.position_at(t).norm()).collect();
        for (quantity, values) in [("deviation", deviation), ("setpoint_speed", speed)] {
            let series = under(&["plots", quantity], None);
            rec.log_static(series.clone(), &SeriesLines::new().with_names([legend_name.as_str()]).with_colors([colour]))?;
            rec.send_columns(series, time(), Scalars::new(values).columns_of_unit_batches()?)?;
        }
    }

    if !flight.events.is_empty() {
        let texts = flight
            .events
            .iter()
            .map(|e| if e.detail.is_empty() { format!("{name}: {:?}", e.kind) } else { format!("{name}: {:?}: {}", e.kind, e.detail) });
        let levels = flight.events.iter().map(|e| if e.kind == EventKind::Collision { "WARN" } else { "INFO" });
        rec.send_columns(
            under(&["events"], None),
            [TimeColumn::new_duration_secs(TIMELINE, flight.events.iter().map(|e| e.t))],
            TextLog::update_fields().with_many_text(texts).with_many_level(levels).columns_of_unit_batches()?,
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;
    use std::io::Write;
    use std::path::PathBuf;
    use std::process::Command;

    use rerun::external::re_log_encoding::DecoderApp;
    use rerun::log::{Chunk, LogMsg};

    use super::*;
    use crate::report::sample_env;

    /// Rows per entity of the recording store (blueprint left out): (static rows, rows on `time`).
    /// The decoder is compiled in through rerun's own chunk store dependency.
    fn decode(bytes: &[u8]) -> BTreeMap<String, (usize, usize)> {
        let mut rows: BTreeMap<String, (usize, usize)> = BTreeMap::new();
        for msg in DecoderApp::decode_lazy(bytes) {
            let msg = msg.expect("the recording decodes");
            if let LogMsg::ArrowMsg(store, arrow) = msg
                && store.kind() == rerun::StoreKind::Recording
            {
                let chunk = Chunk::from_arrow_msg(&arrow).expect("a valid chunk");
                let entry = rows.entry(chunk.entity_path().to_string()).or_default();
                if chunk.is_static() {
                    entry.0 += chunk.num_rows();
                } else {
                    entry.1 += chunk.num_rows();
                }
            }
        }
        rows
    }

    #[test]
    fn recording_is_an_rrd_with_the_documented_entities() {
        let env = sample_env();
        let bytes = recording(env).unwrap();
        assert_eq!(&bytes[..4], b"RRF2", "an RRD stream starts with its FourCC");
        let rows = decode(&bytes);
        for path in [
            "/world",
            "/world/arena",
            "/world/occupancy",
            "/world/wind/speed",
            "/world/wind/arrows",
            "/world/wind/rms",
            "/world/cost/base",
            "/world/cost/wespr",
            "/world/obstacles/box_west",
            "/world/fans/fan_south",
            "/world/start_goal",
            "/world/paths/base/astar",
            "/world/paths/base/bezier",
            "/world/paths/wespr/astar",
            "/world/paths/wespr/bezier",
            "/world/paths/base/label",
            "/world/paths/wespr/label",
            "/legend",
        ] {
            assert!(rows.get(path).is_some_and(|r| r.0 >= 1), "{path} is logged statically: {rows:#?}");
        }
        assert_eq!(env.flights.len(), 8);
        for (name, flight) in &env.flights {
            let samples = thin(&flight.pose.iter().map(|p| p.t).collect::<Vec<_>>(), 1.0 / MAX_RATE_HZ).len();
            assert_eq!(samples, flight.pose.len(), "{name}: a 100 Hz log is kept whole");
            // wespr-wind-01 lives at wespr/wind/01.
            let place = name.replace('-', "/");
            for path in [
                format!("/world/flights/{place}/pose"),
                format!("/world/flights/{place}/setpoint"),
                format!("/plots/deviation/{place}"),
                format!("/plots/setpoint_speed/{place}"),
            ] {
                assert_eq!(rows.get(&path).map(|r| r.1), Some(samples), "{path}: one row per kept pose");
            }
            assert_eq!(rows.get(&format!("/events/{place}")).map(|r| r.1), Some(flight.events.len()), "{name}: every event");
        }
    }

    #[test]
    fn recording_twice_gives_the_same_entities_and_about_the_same_size() {
        let env = sample_env();
        let (a, b) = (recording(env).unwrap(), recording(env).unwrap());
        assert_eq!(decode(&a), decode(&b));
        let diff = a.len().abs_diff(b.len());
        assert!(diff * 100 <= a.len(), "{} vs {} bytes: only random ids should differ", a.len(), b.len());
    }

    /// The camera and the legends the SDK cannot attach: one `EyeControls3D` per map tab and one
    /// `PlotLegend` per time series, each under a view the blueprint lays out, all in the one
    /// blueprint store, and its activation after them (the viewer activates what it has by then).
    #[test]
    fn view_properties_are_in_the_blueprint_store_before_its_activation() {
        let bytes = recording(sample_env()).unwrap();
        let (mut views, mut properties, mut stores, mut activated) = (Vec::new(), Vec::new(), BTreeMap::new(), None);
        for msg in DecoderApp::decode_lazy(&bytes[..]) {
            match msg.expect("the recording decodes") {
                LogMsg::ArrowMsg(store, arrow) if store.kind() == rerun::StoreKind::Blueprint => {
                    assert!(activated.is_none(), "blueprint data after its activation");
                    *stores.entry(store.recording_id().to_string()).or_insert(0) += 1;
                    let chunk = Chunk::from_arrow_msg(&arrow).expect("a valid chunk");
                    let path = chunk.entity_path().to_string();
                    match path.rsplit_once('/') {
                        Some((view, "PlotLegend" | "EyeControls3D")) => properties.push((view.to_string(), path.clone())),
                        Some(("/view", _)) => views.push(path),
                        _ => {}
                    }
                }
                LogMsg::BlueprintActivationCommand(cmd) => activated = Some(cmd),
                _ => {}
            }
        }
        assert_eq!(stores.len(), 1, "one blueprint store: {stores:?}");
        let activated = activated.expect("the blueprint is activated");
        assert!(activated.make_active && activated.make_default);
        assert_eq!(stores.keys().next(), Some(&activated.blueprint_id.recording_id().to_string()));
        let count = |name: &str| properties.iter().filter(|(_, p)| p.ends_with(name)).count();
        assert_eq!((count("/EyeControls3D"), count("/PlotLegend")), (5, 2), "{properties:#?}");
        for (view, property) in &properties {
            assert!(views.contains(view), "{property} belongs to no view of the layout: {views:#?}");
        }
    }

    /// The camera sees the whole arena: it looks at the centre from in front of the near long
    /// side, at least as far back as the arena is wide.
    #[test]
    fn the_camera_looks_at_the_arena_from_its_near_side() {
        let (eye, target) = camera(3.0, 1.8);
        assert_eq!(target, [1.5, 0.9, 0.0]);
        assert!(eye[1] < 0.0 && eye[2] > 0.0 && eye[0] == target[0]);
        let distance = eye.iter().zip(&target).map(|(e, t)| (e - t).powi(2)).sum::<f32>().sqrt();
        assert!(distance >= 3.0, "{distance}");
    }

    /// The RMS map shares the speed map's physical range, so weak fluctuations look weak.
    #[test]
    fn the_rms_colour_range_is_the_speed_range() {
        let env = sample_env();
        let layout = Layout::of(env);
        let max = |v: &[f32]| v.iter().zip(&env.field.solid).filter(|(_, s)| !**s).map(|(x, _)| *x as f64).fold(0.0, f64::max);
        assert!(max(&env.field.rms) < max(&env.field.speed));
        assert_eq!(layout.rms, layout.speed);
        assert_eq!(layout.speed, (0.0, max(&env.field.speed)));
    }

    #[test]
    fn thinning_keeps_at_most_the_rate() {
        let times: Vec<f64> = (0..1000).map(|k| k as f64 * 1e-3).collect();
        let kept = thin(&times, 0.01);
        assert_eq!(kept.len(), 100);
        assert!(kept.windows(2).all(|w| times[w[1]] - times[w[0]] >= 0.01 - 1e-9));
        let at_rate: Vec<f64> = (0..100).map(|k| k as f64 * 0.01).collect();
        assert_eq!(thin(&at_rate, 0.01).len(), 100);
    }

    #[test]
    fn grid_maps_are_flipped_to_top_row_first() {
        let frame = GridFrame { nx: 2, ny: 2, resolution: 0.5, origin: Point2::new(1.0, 2.0) };
        // South row (0, 1), north row (2, 3): the image starts with the north row.
        let map = grid_map(&frame, 0.2, vec![0, 1, 2, 3], ColorModel::L).unwrap();
        let expected = GridMap::new(vec![2u8, 3, 0, 1], ImageFormat::from_color_model([2, 2], ColorModel::L, ChannelDatatype::U8), 0.5)
            .with_translation([1.0, 2.0, 0.2]);
        assert_eq!(map, expected);
        assert!(grid_map(&frame, 0.0, vec![0; 3], ColorModel::L).is_err(), "a raster of the wrong size is an error");
    }

    /// The official CLI: `$WESPR_RERUN`, else `<crate>/.venv/bin/rerun` (from rerun-sdk, in
    /// tests/interop/requirements.txt). Skipped visibly without it, except under `CI=true`.
    fn rerun_or_skip() -> Option<PathBuf> {
        let rerun =
            std::env::var_os("WESPR_RERUN").map(PathBuf::from).unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/rerun"));
        let why = match Command::new(&rerun).arg("--version").output() {
            Ok(out) if out.status.success() => return Some(rerun),
            Ok(out) => format!("{} --version failed: {}", rerun.display(), String::from_utf8_lossy(&out.stderr).trim()),
            Err(e) => format!("cannot run {} ({e})", rerun.display()),
        };
        let setup = "python3 -m venv .venv && .venv/bin/pip install -r tests/interop/requirements.txt";
        if std::env::var("CI").as_deref() == Ok("true") {
            panic!("the rerun CLI is needed to verify the recording: {why}. Run .ci/run, which creates the venv ({setup}), or set WESPR_RERUN");
        }
        // Straight to the process's stderr: libtest captures eprintln! of passing tests.
        let _ = writeln!(std::io::stderr(), "SKIPPED rerun: {why}; to run it: {setup} (or set WESPR_RERUN)");
        None
    }

    /// `WESPR_RERUN_KEEP=1` keeps the files (to open one: `rerun FILE`) and prints where.
    #[test]
    fn rerun_cli_verifies_the_recording() {
        let Some(rerun) = rerun_or_skip() else { return };
        let mut dir = tempfile::tempdir().unwrap();
        if std::env::var_os("WESPR_RERUN_KEEP").is_some() {
            dir.disable_cleanup(true);
        }
        let file = dir.path().join("env2.rrd");
        let bytes = recording(sample_env()).unwrap();
        std::fs::write(&file, &bytes).unwrap();
        let out = Command::new(&rerun).args(["rrd", "verify"]).arg(&file).output().expect("run rerun rrd verify");
        eprintln!("{} ({} bytes): {}{}", file.display(), bytes.len(), String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
        assert!(
            out.status.success(),
            "rerun rrd verify {} failed ({}):\nstdout:\n{}\nstderr:\n{}",
            file.display(),
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        // Only ids differ between two recordings of the same data, which `compare` ignores.
        let again = dir.path().join("env2-again.rrd");
        std::fs::write(&again, recording(sample_env()).unwrap()).unwrap();
        let out = Command::new(&rerun).args(["rrd", "compare", "--unordered"]).arg(&file).arg(&again).output().expect("run rerun rrd compare");
        assert!(
            out.status.success(),
            "two recordings of sample_env differ:\n{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
}
