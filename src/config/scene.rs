//! The scene TOML: its serde shape (with spans for errors) and the semantic checks that
//! turn it into a [`Scene`].

use std::collections::BTreeSet;

use nalgebra::{Point2, Vector2};
use serde::Deserialize;
use toml::Spanned;

use super::source::{ConfigError, SourceFile};
use crate::geometry::Polygon;
use crate::scene::{Fan, FanSetting, Obstacle, Scene, Side};

/// A scene document as written. Lengths are in `length_unit` (default metres), angles in degrees.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneDoc {
    pub name: Spanned<String>,
    #[serde(default)]
    pub length_unit: Option<Spanned<String>>,
    /// Flight altitude.
    pub h_min: Spanned<f64>,
    pub drone_radius: Spanned<f64>,
    pub arena: ArenaDoc,
    pub start: Spanned<[f64; 2]>,
    pub goal: Spanned<[f64; 2]>,
    #[serde(default)]
    pub boxes: Vec<Spanned<BoxDoc>>,
    #[serde(default)]
    pub polygons: Vec<Spanned<PolygonDoc>>,
    #[serde(default)]
    pub fans: Vec<Spanned<FanDoc>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArenaDoc {
    /// Width (x) and depth (y); the arena's lower-left corner is the origin.
    pub size: Spanned<[f64; 2]>,
    #[serde(default)]
    pub walls: Vec<Spanned<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxDoc {
    pub name: Option<String>,
    pub centre: Spanned<[f64; 2]>,
    pub size: Spanned<[f64; 2]>,
    #[serde(default)]
    pub yaw_deg: f64,
    pub height: Spanned<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolygonDoc {
    pub name: Option<String>,
    pub vertices: Spanned<Vec<[f64; 2]>>,
    pub height: Spanned<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FanDoc {
    pub name: Option<String>,
    pub position: Spanned<[f64; 2]>,
    /// Jet direction, degrees counter-clockwise from +x.
    pub direction_deg: Spanned<f64>,
    pub outlet_width: Spanned<f64>,
    pub speed: Spanned<FanSpeedDoc>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged, expecting = "fan speed must be a speed in m/s (a number) or a measured setting, one of \"low\", \"high\"")]
pub enum FanSpeedDoc {
    MetresPerSecond(f64),
    Setting(String),
}

const LENGTH_UNITS: [(&str, f64); 3] = [("m", 1.0), ("cm", 0.01), ("mm", 0.001)];

/// Tolerance for "on the arena edge", metres.
const EDGE_TOLERANCE: f64 = 1e-9;

impl SceneDoc {
    /// Checks everything a stage would otherwise trip over later; errors point into `src`.
    pub fn validate(&self, src: &SourceFile) -> Result<Scene, ConfigError> {
        let err = |span: std::ops::Range<usize>, msg: String| src.error(Some(span), msg);
        let name = self.name.get_ref();
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') {
            return Err(err(self.name.span(), format!("scene name {name:?} must be non-empty letters, digits, '-' or '_'")));
        }
        let scale = match &self.length_unit {
            None => 1.0,
            Some(unit) => LENGTH_UNITS
                .iter()
                .find(|(u, _)| u == unit.get_ref())
                .map(|(_, s)| *s)
                .ok_or_else(|| err(unit.span(), format!("unknown length_unit {:?}: allowed are \"m\", \"cm\", \"mm\"", unit.get_ref())))?,
        };
        let length = |v: &Spanned<f64>, what: &str| -> Result<f64, ConfigError> {
            positive(*v.get_ref(), what).map(|x| x * scale).map_err(|m| err(v.span(), m))
        };
        let point = |v: &Spanned<[f64; 2]>| Point2::new(v.get_ref()[0] * scale, v.get_ref()[1] * scale);

        let arena = self.arena.size(src)? * scale;
        let h_min = length(&self.h_min, "h_min (flight altitude)")?;
        let drone_radius = length(&self.drone_radius, "drone_radius")?;

        let walls = self.arena.walls(src)?;

        let mut names = BTreeSet::new();
        let mut unique = |given: &Option<String>, default: String, span: std::ops::Range<usize>| {
            let name = given.clone().unwrap_or(default);
            if names.insert(name.clone()) { Ok(name) } else { Err(err(span, format!("the name {name:?} is used twice; names must be unique"))) }
        };

        let mut obstacles = Vec::new();
        for (k, b) in self.boxes.iter().enumerate() {
            let doc = b.get_ref();
            let [sx, sy] = *doc.size.get_ref();
            for (x, what) in [(sx, "box length"), (sy, "box width")] {
                positive(x, what).map_err(|m| err(doc.size.span(), m))?;
            }
            let height = length(&doc.height, "box height")?;
            let footprint = Polygon::rotated_rectangle(point(&doc.centre), Vector2::new(sx, sy) * scale, doc.yaw_deg.to_radians())
                .map_err(|e| err(b.span(), format!("boxes[{k}]: {e}")))?;
            let name = unique(&doc.name, format!("box{}", k + 1), b.span())?;
            obstacles.push((b.span(), Obstacle { name, footprint, height }));
        }
        for (k, p) in self.polygons.iter().enumerate() {
            let doc = p.get_ref();
            let vertices = doc.vertices.get_ref().iter().map(|v| Point2::new(v[0] * scale, v[1] * scale)).collect();
            let footprint = Polygon::new(vertices).map_err(|e| err(doc.vertices.span(), format!("polygons[{k}]: {e}")))?;
            let height = length(&doc.height, "polygon height")?;
            let name = unique(&doc.name, format!("polygon{}", k + 1), p.span())?;
            obstacles.push((p.span(), Obstacle { name, footprint, height }));
        }
        for (span, o) in &obstacles {
            let (lo, hi) = o.footprint.bounds();
            if hi.x <= 0.0 || hi.y <= 0.0 || lo.x >= arena.x || lo.y >= arena.y {
                return Err(err(
                    span.clone(),
                    format!("obstacle {:?} lies entirely outside the {} m × {} m arena; move it inside or delete it", o.name, arena.x, arena.y),
                ));
            }
        }

        let scene_without_fans = Scene {
            name: name.clone(),
            arena,
            walls,
            h_min,
            drone_radius,
            start: point(&self.start),
            goal: point(&self.goal),
            obstacles: obstacles.into_iter().map(|(_, o)| o).collect(),
            fans: Vec::new(),
        };
        for (what, spanned) in [("start", &self.start), ("goal", &self.goal)] {
            check_endpoint(&scene_without_fans, what, point(spanned)).map_err(|m| err(spanned.span(), m))?;
        }
        if scene_without_fans.start == scene_without_fans.goal {
            return Err(err(self.goal.span(), "goal and start are the same point".into()));
        }

        let mut fans = Vec::new();
        for (k, f) in self.fans.iter().enumerate() {
            let doc = f.get_ref();
            let position = point(&doc.position);
            check_fan_position(position, arena).map_err(|m| err(doc.position.span(), m))?;
            let direction = direction_of(*doc.direction_deg.get_ref());
            check_fan_direction(position, *doc.direction_deg.get_ref(), arena).map_err(|m| err(doc.direction_deg.span(), m))?;
            let outlet_width = length(&doc.outlet_width, "fan outlet_width")?;
            let (speed_mps, setting) = doc.speed.get_ref().resolve().map_err(|m| err(doc.speed.span(), m))?;
            let name = unique(&doc.name, format!("fan{}", k + 1), f.span())?;
            fans.push(Fan { name, position, direction, outlet_width, speed_mps, setting });
        }
        Ok(Scene { fans, ..scene_without_fans })
    }
}

impl ArenaDoc {
    /// Width and depth, both positive, in the document's length unit.
    pub fn size(&self, src: &SourceFile) -> Result<Vector2<f64>, ConfigError> {
        let [w, d] = *self.size.get_ref();
        for (x, what) in [(w, "arena width"), (d, "arena depth")] {
            positive(x, what).map_err(|m| src.error(Some(self.size.span()), m))?;
        }
        Ok(Vector2::new(w, d))
    }

    /// The listed walls, each once.
    pub fn walls(&self, src: &SourceFile) -> Result<Vec<Side>, ConfigError> {
        let mut walls = BTreeSet::new();
        for wall in &self.walls {
            let side = Side::parse(wall.get_ref()).ok_or_else(|| {
                src.error(Some(wall.span()), format!("unknown wall {:?}: allowed are \"west\", \"east\", \"south\", \"north\"", wall.get_ref()))
            })?;
            if !walls.insert(side) {
                return Err(src.error(Some(wall.span()), format!("wall {:?} is listed twice", wall.get_ref())));
            }
        }
        Ok(walls.into_iter().collect())
    }
}

impl FanSpeedDoc {
    /// The inlet speed, and the measured setting it came from.
    pub fn resolve(&self) -> Result<(f64, Option<FanSetting>), String> {
        match self {
            FanSpeedDoc::MetresPerSecond(v) => Ok((positive(*v, "fan speed (m/s)")?, None)),
            FanSpeedDoc::Setting(s) => {
                let setting = FanSetting::parse(s).ok_or_else(|| {
                    format!("unknown fan speed {s:?}: give a speed in m/s (a number) or a measured setting, one of {:?}", FanSetting::NAMES)
                })?;
                Ok((setting.calibrated_inlet_speed(), Some(setting)))
            }
        }
    }
}

/// Start and goal must lie strictly inside the arena and outside every blocking obstacle.
pub fn check_endpoint(scene: &Scene, what: &str, p: Point2<f64>) -> Result<(), String> {
    let arena = scene.arena;
    if !(p.x > 0.0 && p.x < arena.x && p.y > 0.0 && p.y < arena.y) {
        return Err(format!(
            "{what} ({}, {}) is not inside the arena: it must lie strictly within (0, {}) × (0, {}) m, off the edges",
            p.x, p.y, arena.x, arena.y
        ));
    }
    if let Some(o) = scene.blocking_obstacles().find(|o| o.footprint.contains(p)) {
        return Err(format!(
            "{what} ({}, {}) lies inside obstacle {:?}, which is taller ({} m) than the flight altitude h_min = {} m; move the {what} into free space",
            p.x, p.y, o.name, o.height, scene.h_min
        ));
    }
    Ok(())
}

/// A fan stands on the arena's perimeter or inside it.
pub fn check_fan_position(position: Point2<f64>, arena: Vector2<f64>) -> Result<(), String> {
    let on_or_inside = position.x >= -EDGE_TOLERANCE
        && position.x <= arena.x + EDGE_TOLERANCE
        && position.y >= -EDGE_TOLERANCE
        && position.y <= arena.y + EDGE_TOLERANCE;
    if on_or_inside {
        Ok(())
    } else {
        Err(format!(
            "fan at ({}, {}) is outside the arena [0, {}] × [0, {}] m; put it on the perimeter or inside",
            position.x, position.y, arena.x, arena.y
        ))
    }
}

/// A perimeter fan blows into the arena.
pub fn check_fan_direction(position: Point2<f64>, direction_deg: f64, arena: Vector2<f64>) -> Result<(), String> {
    match outward_edge(position, direction_of(direction_deg), arena) {
        Some(side) => Err(format!(
            "fan at ({}, {}) on the {} edge points out of the arena (direction_deg = {direction_deg}); turn it to blow inward",
            position.x,
            position.y,
            side.name()
        )),
        None => Ok(()),
    }
}

/// The unit vector `degrees` counter-clockwise from +x.
pub fn direction_of(degrees: f64) -> Vector2<f64> {
    Vector2::new(degrees.to_radians().cos(), degrees.to_radians().sin())
}

pub fn positive(x: f64, what: &str) -> Result<f64, String> {
    if x.is_finite() && x > 0.0 { Ok(x) } else { Err(format!("{what} must be a positive number, got {x}")) }
}

/// The arena edge a perimeter fan would blow straight out through, if any.
fn outward_edge(p: Point2<f64>, dir: Vector2<f64>, arena: Vector2<f64>) -> Option<Side> {
    const ALONG: f64 = 1e-9;
    let checks = [
        (Side::West, p.x <= EDGE_TOLERANCE, -dir.x),
        (Side::East, p.x >= arena.x - EDGE_TOLERANCE, dir.x),
        (Side::South, p.y <= EDGE_TOLERANCE, -dir.y),
        (Side::North, p.y >= arena.y - EDGE_TOLERANCE, dir.y),
    ];
    checks.into_iter().find(|&(_, on_edge, outward)| on_edge && outward > -ALONG).map(|(side, _, _)| side)
}
