//! `wespr.flight`: one flight as MCAP (zstd-compressed chunks), protobuf channels that Foxglove
//! and Rerun's MCAP loader both decode: `/pose` as the well-known `foxglove.PoseInFrame`,
//! `/events` as `foxglove.Log`, and wespr's own flat messages (their descriptors in the file)
//! for `/velocity`, `/setpoint`, `/motors` and `/extra/<variable>`. Times are the messages' log
//! times, whole nanoseconds. A simulated flight also draws what it flew through ([`Surroundings`]:
//! `/scene`, `/wind`). The flight's planner, condition, trial, source and motor unit are in the
//! metadata attrs. Version 1 files (one JSON message per sample) are still read.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result, bail};
use foxglove::Encode;
use foxglove::messages::{
    ArrowPrimitive, Color, Grid, LinePrimitive, Log, PackedElementField, Point3, Pose, PoseInFrame, Quaternion as FgQuaternion, SceneEntity,
    SceneUpdate, Timestamp, Vector2, Vector3 as FgVector3, line_primitive, log::Level, packed_element_field,
};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use prost::Message;
use semver::Version;
use serde_json::{Value, json};

use super::mcap::{McapArtifactWriter, read_messages};
use super::{Artifact, ArtifactMeta, Lineage};
use crate::flight::{Event, FlightLog, FlightMeta, MotorSample, PoseSample, SetpointSample, VelocitySample};
use crate::plan::PlannedPath;
use crate::scene::Scene;
use crate::wind::WindField;

fn ns(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

fn seconds(ns: u64) -> f64 {
    ns as f64 / 1e9
}

fn timestamp(t: f64) -> Option<Timestamp> {
    let n = ns(t);
    Some(Timestamp::new((n / 1_000_000_000) as u32, (n % 1_000_000_000) as u32))
}

/// wespr's own messages: flat doubles, so any protobuf reader shows them as fields.
mod proto {
    use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Velocity {
        #[prost(double, tag = "1")]
        pub x: f64,
        #[prost(double, tag = "2")]
        pub y: f64,
        #[prost(double, tag = "3")]
        pub z: f64,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Setpoint {
        #[prost(double, tag = "1")]
        pub x: f64,
        #[prost(double, tag = "2")]
        pub y: f64,
        #[prost(double, tag = "3")]
        pub z: f64,
        #[prost(double, tag = "4")]
        pub vx: f64,
        #[prost(double, tag = "5")]
        pub vy: f64,
        #[prost(double, tag = "6")]
        pub vz: f64,
        #[prost(double, tag = "7")]
        pub ax: f64,
        #[prost(double, tag = "8")]
        pub ay: f64,
        #[prost(double, tag = "9")]
        pub az: f64,
        #[prost(double, tag = "10")]
        pub yaw: f64,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Motors {
        #[prost(double, repeated, tag = "1")]
        pub m: Vec<f64>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Scalar {
        #[prost(double, tag = "1")]
        pub value: f64,
    }

    /// (schema name, its fields in tag order, whether the fields are repeated): the same
    /// layouts as the structs above, for the descriptors written into the file.
    pub const VELOCITY: (&str, &[&str], bool) = ("wespr.Velocity", &["x", "y", "z"], false);
    pub const SETPOINT: (&str, &[&str], bool) = ("wespr.Setpoint", &["x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "yaw"], false);
    pub const MOTORS: (&str, &[&str], bool) = ("wespr.Motors", &["m"], true);
    pub const SCALAR: (&str, &[&str], bool) = ("wespr.Scalar", &["value"], false);

    /// The serialized `FileDescriptorSet` of one message of doubles.
    pub fn descriptor((name, fields, repeated): (&str, &[&str], bool)) -> Vec<u8> {
        let short = name.trim_start_matches("wespr.");
        let field = fields
            .iter()
            .zip(1..)
            .map(|(f, number)| FieldDescriptorProto {
                name: Some((*f).to_owned()),
                json_name: Some((*f).to_owned()),
                number: Some(number),
                label: Some(if repeated { 3 } else { 1 }),
                r#type: Some(1), // TYPE_DOUBLE
                ..Default::default()
            })
            .collect();
        let file = FileDescriptorProto {
            name: Some(format!("wespr/{short}.proto")),
            package: Some("wespr".into()),
            syntax: Some("proto3".into()),
            message_type: vec![DescriptorProto { name: Some(short.to_owned()), field, ..Default::default() }],
            ..Default::default()
        };
        prost::Message::encode_to_vec(&FileDescriptorSet { file: vec![file] })
    }
}

/// The well-known schema of a Foxglove message type: (name, descriptor set).
fn foxglove_schema<T: Encode>() -> (String, Vec<u8>) {
    let schema = T::get_schema().expect("Foxglove's messages carry their schema");
    (schema.name, schema.data.into_owned())
}

fn decode<T: Message + Default>(data: &[u8], path: &Path, topic: &str) -> Result<T> {
    T::decode(data).with_context(|| format!("{}: a {topic} message is not valid protobuf", path.display()))
}

impl Artifact for FlightLog {
    const SCHEMA: &'static str = "wespr.flight";
    /// 2.0: protobuf channels, compressed chunks, nanosecond times (1.x: JSON, still read).
    const VERSION: Version = Version::new(2, 0, 0);
    const FILE_NAME: &'static str = "flight.mcap";

    fn write(&self, path: &Path, lineage: &Lineage) -> Result<()> {
        self.write_with(path, lineage, None)
    }

    fn read(path: &Path) -> Result<(Self, ArtifactMeta)> {
        let meta = super::mcap::read_meta(path)?;
        let version_1 = Version::new(1, 0, 0);
        let readable = if meta.schema_version.major == 1 { &version_1 } else { &Self::VERSION };
        meta.expect_schema(Self::SCHEMA, readable, path)?;
        let mut log = FlightLog::empty(meta.attr::<FlightMeta>("flight", path)?);
        log.motor_unit = meta.attr("motor_unit", path)?;
        let log = if meta.schema_version.major == 1 { json_v1::read(path, log)? } else { read_protobuf(path, log)? };
        Ok((log, meta))
    }
}

/// What a flight flew through, drawn beside it for a viewer (Foxglove's 3-D panel, Rerun):
/// `/scene` (`foxglove.SceneUpdate`: the arena, the obstacles, the planned path, the fans) and
/// `/wind` (`foxglove.Grid`: the mean wind at [`WIND_GRID_M`] spacing, at the flight altitude).
/// Written by the simulator's stage; never read back.
pub struct Surroundings<'a> {
    pub scene: &'a Scene,
    pub path: Option<&'a PlannedPath>,
    pub wind: Option<&'a WindField>,
}

/// The spacing of the wind grid in a flight file: coarse enough to stay small beside the flight.
pub const WIND_GRID_M: f64 = 0.05;

impl FlightLog {
    /// [`Artifact::write`], with the flight's [`Surroundings`] when there are any.
    pub fn write_with(&self, path: &Path, lineage: &Lineage, surroundings: Option<&Surroundings>) -> Result<()> {
        let attrs = json!({"flight": self.meta, "motor_unit": self.motor_unit, "collided": self.collided()});
        let meta = ArtifactMeta { schema: Self::SCHEMA.into(), schema_version: Self::VERSION, lineage: lineage.clone(), attrs };
        let mut w = McapArtifactWriter::create(path, &meta)?;
        let none = BTreeMap::new();
        let (name, descriptor) = foxglove_schema::<PoseInFrame>();
        let pose = w.protobuf_channel("/pose", &name, &descriptor, &none)?;
        for s in &self.pose {
            let q = s.orientation.quaternion();
            let p = s.position;
            let message = PoseInFrame {
                timestamp: timestamp(s.t),
                frame_id: "world".into(),
                pose: Some(Pose {
                    position: Some(FgVector3 { x: p.x, y: p.y, z: p.z }),
                    orientation: Some(FgQuaternion { x: q.i, y: q.j, z: q.k, w: q.w }),
                }),
            };
            w.write(pose, ns(s.t), &message.encode_to_vec())?;
        }
        let channel = |w: &mut McapArtifactWriter, topic: &str, layout: (&str, &[&str], bool), metadata: &BTreeMap<String, String>| {
            w.protobuf_channel(topic, layout.0, &proto::descriptor(layout), metadata)
        };
        let velocity = channel(&mut w, "/velocity", proto::VELOCITY, &none)?;
        for s in &self.velocity {
            let v = s.velocity;
            w.write(velocity, ns(s.t), &proto::Velocity { x: v.x, y: v.y, z: v.z }.encode_to_vec())?;
        }
        let setpoint = channel(&mut w, "/setpoint", proto::SETPOINT, &none)?;
        for s in &self.setpoint {
            let (p, v, a) = (s.position, s.velocity, s.acceleration);
            let message = proto::Setpoint { x: p.x, y: p.y, z: p.z, vx: v.x, vy: v.y, vz: v.z, ax: a.x, ay: a.y, az: a.z, yaw: s.yaw };
            w.write(setpoint, ns(s.t), &message.encode_to_vec())?;
        }
        let unit = BTreeMap::from([("unit".to_owned(), self.motor_unit.clone())]);
        let motors = channel(&mut w, "/motors", proto::MOTORS, &unit)?;
        for s in &self.motors {
            w.write(motors, ns(s.t), &proto::Motors { m: s.motors.to_vec() }.encode_to_vec())?;
        }
        let (name, descriptor) = foxglove_schema::<Log>();
        let events = w.protobuf_channel("/events", &name, &descriptor, &none)?;
        for e in &self.events {
            let kind = serde_json::to_value(&e.kind)?.as_str().unwrap_or_default().to_owned();
            let message =
                Log { timestamp: timestamp(e.t), level: Level::Info as i32, message: e.detail.clone(), name: kind, file: String::new(), line: 0 };
            w.write(events, ns(e.t), &message.encode_to_vec())?;
        }
        for (name, series) in &self.extra {
            let extra = channel(&mut w, &format!("/extra/{name}"), proto::SCALAR, &none)?;
            for &(t, value) in series {
                w.write(extra, ns(t), &proto::Scalar { value }.encode_to_vec())?;
            }
        }
        if let Some(s) = surroundings {
            let start = self.pose.first().map_or(0.0, |p| p.t);
            let (name, descriptor) = foxglove_schema::<SceneUpdate>();
            let scene = w.protobuf_channel("/scene", &name, &descriptor, &none)?;
            w.write(scene, ns(start), &scene_update(s, start).encode_to_vec())?;
            if let Some(field) = s.wind {
                let (name, descriptor) = foxglove_schema::<Grid>();
                let wind = w.protobuf_channel("/wind", &name, &descriptor, &none)?;
                w.write(wind, ns(start), &wind_grid(field, s.scene.h_min, start).encode_to_vec())?;
            }
        }
        w.finish()
    }
}

fn point(x: f64, y: f64, z: f64) -> Point3 {
    Point3 { x, y, z }
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

fn lines(kind: line_primitive::Type, points: Vec<Point3>, thickness: f64, rgba: Option<Color>) -> LinePrimitive {
    LinePrimitive { r#type: kind as i32, thickness, scale_invariant: false, points, color: rgba, ..Default::default() }
}

/// The arena, each obstacle as its footprint's outline at the ground and at its top joined by
/// its vertical edges, the planned path at the flight altitude and each fan as an arrow.
fn scene_update(s: &Surroundings, t: f64) -> SceneUpdate {
    let scene = s.scene;
    let entity = |id: String, lines: Vec<LinePrimitive>, arrows: Vec<ArrowPrimitive>| SceneEntity {
        timestamp: timestamp(t),
        frame_id: "world".into(),
        id,
        frame_locked: true,
        lines,
        arrows,
        ..Default::default()
    };
    let (ax, ay) = (scene.arena.x, scene.arena.y);
    let arena = [point(0.0, 0.0, 0.0), point(ax, 0.0, 0.0), point(ax, ay, 0.0), point(0.0, ay, 0.0)].to_vec();
    let mut entities = vec![entity("arena".into(), vec![lines(line_primitive::Type::LineLoop, arena, 0.01, color(0.6, 0.6, 0.6, 1.0))], vec![])];
    for o in &scene.obstacles {
        let v = o.footprint.vertices();
        let mut edges = Vec::with_capacity(v.len() * 6);
        for (a, b) in v.iter().zip(v.iter().cycle().skip(1)) {
            for z in [0.0, o.height] {
                edges.extend([point(a.x, a.y, z), point(b.x, b.y, z)]);
            }
            edges.extend([point(a.x, a.y, 0.0), point(a.x, a.y, o.height)]);
        }
        entities.push(entity(
            format!("obstacle/{}", o.name),
            vec![lines(line_primitive::Type::LineList, edges, 0.01, color(0.85, 0.3, 0.2, 1.0))],
            vec![],
        ));
    }
    if let Some(path) = s.path {
        let points = path.samples.iter().step_by(5).map(|p| point(p.position.x, p.position.y, scene.h_min)).collect();
        entities.push(entity(
            format!("path/{}", path.planner.name()),
            vec![lines(line_primitive::Type::LineStrip, points, 0.01, color(0.2, 0.5, 0.9, 1.0))],
            vec![],
        ));
    }
    for fan in &scene.fans {
        let yaw = fan.direction.y.atan2(fan.direction.x);
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
        let pose = Pose {
            position: Some(FgVector3 { x: fan.position.x, y: fan.position.y, z: scene.h_min }),
            orientation: Some(FgQuaternion { x: q.i, y: q.j, z: q.k, w: q.w }),
        };
        let arrow = ArrowPrimitive {
            pose: Some(pose),
            shaft_length: 0.3,
            shaft_diameter: 0.03,
            head_length: 0.1,
            head_diameter: 0.08,
            color: color(0.1, 0.7, 0.3, 1.0),
        };
        entities.push(entity(format!("fan/{}", fan.name), vec![], vec![arrow]));
    }
    SceneUpdate { deletions: vec![], entities }
}

/// The mean wind (u, v in m/s, float32) every [`WIND_GRID_M`], its corner at the field's
/// origin, at `altitude`.
fn wind_grid(field: &WindField, altitude: f64, t: f64) -> Grid {
    let step = ((WIND_GRID_M / field.resolution).round() as usize).max(1);
    let (nx, ny) = (field.nx.div_ceil(step), field.ny.div_ceil(step));
    let mut data = Vec::with_capacity(nx * ny * 8);
    for j in (0..field.ny).step_by(step) {
        for i in (0..field.nx).step_by(step) {
            let k = j * field.nx + i;
            data.extend(field.ux[k].to_le_bytes());
            data.extend(field.uy[k].to_le_bytes());
        }
    }
    let element = |name: &str, offset| PackedElementField { name: name.into(), offset, r#type: packed_element_field::NumericType::Float32 as i32 };
    let cell = field.resolution * step as f64;
    Grid {
        timestamp: timestamp(t),
        frame_id: "world".into(),
        pose: Some(Pose {
            position: Some(FgVector3 { x: field.origin.x, y: field.origin.y, z: altitude }),
            orientation: Some(FgQuaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }),
        }),
        column_count: nx as u32,
        cell_size: Some(Vector2 { x: cell, y: cell }),
        row_stride: (nx * 8) as u32,
        cell_stride: 8,
        fields: vec![element("u", 0), element("v", 4)],
        data: data.into(),
    }
}

/// Version 2: protobuf messages, times from their log times.
fn read_protobuf(path: &Path, mut log: FlightLog) -> Result<FlightLog> {
    let mut extra: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for m in read_messages(path)? {
        let t = seconds(m.log_time);
        let topic = m.topic.as_str();
        match topic {
            "/pose" => {
                let message: PoseInFrame = decode(&m.data, path, topic)?;
                let pose = message.pose.unwrap_or_default();
                let (p, q) = (pose.position.unwrap_or_default(), pose.orientation.unwrap_or_default());
                let orientation = UnitQuaternion::new_unchecked(Quaternion::new(q.w, q.x, q.y, q.z));
                log.pose.push(PoseSample { t, position: Vector3::new(p.x, p.y, p.z), orientation });
            }
            "/velocity" => {
                let v: proto::Velocity = decode(&m.data, path, topic)?;
                log.velocity.push(VelocitySample { t, velocity: Vector3::new(v.x, v.y, v.z) });
            }
            "/setpoint" => {
                let s: proto::Setpoint = decode(&m.data, path, topic)?;
                log.setpoint.push(SetpointSample {
                    t,
                    position: Vector3::new(s.x, s.y, s.z),
                    velocity: Vector3::new(s.vx, s.vy, s.vz),
                    acceleration: Vector3::new(s.ax, s.ay, s.az),
                    yaw: s.yaw,
                });
            }
            "/motors" => {
                let message: proto::Motors = decode(&m.data, path, topic)?;
                let motors: [f64; 4] =
                    message.m.try_into().map_err(|_| anyhow::anyhow!("{}: a /motors message does not hold 4 numbers", path.display()))?;
                log.motors.push(MotorSample { t, motors });
            }
            "/events" => {
                let message: Log = decode(&m.data, path, topic)?;
                let kind = serde_json::from_value(Value::String(message.name.clone()))
                    .with_context(|| format!("{}: an /events message has an unknown kind {:?}", path.display(), message.name))?;
                log.events.push(Event { t, kind, detail: message.message });
            }
            // Drawn for viewers, not part of the flight.
            "/scene" | "/wind" => {}
            other => match other.strip_prefix("/extra/") {
                Some(name) => {
                    let value = decode::<proto::Scalar>(&m.data, path, topic)?.value;
                    match extra.iter_mut().find(|(n, _)| n == name) {
                        Some((_, series)) => series.push((t, value)),
                        None => extra.push((name.to_owned(), vec![(t, value)])),
                    }
                }
                None => bail!("{}: unexpected topic {other:?} in a wespr.flight file", path.display()),
            },
        }
    }
    log.extra = extra;
    Ok(log)
}

/// Version 1 (JSON messages), read so that flight files written before 2.0 still open.
mod json_v1 {
    use super::*;
    use crate::artifact::mcap::read_json_messages;

    fn number(v: &Value, path: &[&str], file: &Path, topic: &str) -> Result<f64> {
        let mut cur = v;
        for key in path {
            cur = cur.get(key).with_context(|| format!("{}: a {topic} message lacks {}", file.display(), path.join(".")))?;
        }
        cur.as_f64().with_context(|| format!("{}: {topic} field {} is not a number", file.display(), path.join(".")))
    }

    fn vector(v: &Value, key: &str, file: &Path, topic: &str) -> Result<Vector3<f64>> {
        Ok(Vector3::new(number(v, &[key, "x"], file, topic)?, number(v, &[key, "y"], file, topic)?, number(v, &[key, "z"], file, topic)?))
    }

    /// Version 1: one JSON message per sample, each with its exact time `t`.
    pub(super) fn read(path: &Path, mut log: FlightLog) -> Result<FlightLog> {
        let mut extra: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
        let mut extra_order = Vec::new();
        for (topic, _, m) in read_json_messages(path)? {
            let t = number(&m, &["t"], path, &topic)?;
            match topic.as_str() {
                "/pose" => {
                    let q = |k: &str| number(&m, &["pose", "orientation", k], path, &topic);
                    let orientation = UnitQuaternion::new_unchecked(Quaternion::new(q("w")?, q("x")?, q("y")?, q("z")?));
                    let position = Vector3::new(
                        number(&m, &["pose", "position", "x"], path, &topic)?,
                        number(&m, &["pose", "position", "y"], path, &topic)?,
                        number(&m, &["pose", "position", "z"], path, &topic)?,
                    );
                    log.pose.push(PoseSample { t, position, orientation });
                }
                "/velocity" => log.velocity.push(VelocitySample { t, velocity: vector(&m, "linear", path, &topic)? }),
                "/setpoint" => log.setpoint.push(SetpointSample {
                    t,
                    position: vector(&m, "position", path, &topic)?,
                    velocity: vector(&m, "velocity", path, &topic)?,
                    acceleration: vector(&m, "acceleration", path, &topic)?,
                    yaw: number(&m, &["yaw"], path, &topic)?,
                }),
                "/motors" => {
                    let values: Vec<f64> =
                        m.get("m").and_then(Value::as_array).map(|a| a.iter().filter_map(Value::as_f64).collect()).unwrap_or_default();
                    let motors: [f64; 4] =
                        values.try_into().map_err(|_| anyhow::anyhow!("{}: a /motors message does not hold 4 numbers", path.display()))?;
                    log.motors.push(MotorSample { t, motors });
                }
                "/events" => {
                    let kind = serde_json::from_value(m.get("kind").cloned().unwrap_or(Value::Null))
                        .with_context(|| format!("{}: an /events message has an unknown kind", path.display()))?;
                    let detail = m.get("detail").and_then(Value::as_str).unwrap_or_default().to_owned();
                    log.events.push(Event { t, kind, detail });
                }
                other => match other.strip_prefix("/extra/") {
                    Some(name) => {
                        if !extra.contains_key(name) {
                            extra_order.push(name.to_owned());
                        }
                        extra.entry(name.to_owned()).or_default().push((t, number(&m, &["value"], path, &topic)?));
                    }
                    None => bail!("{}: unexpected topic {other:?} in a wespr.flight file", path.display()),
                },
            }
        }
        log.extra = extra_order.into_iter().map(|name| (name.clone(), extra.remove(&name).unwrap_or_default())).collect();
        Ok(log)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::artifact::mcap::summary;
    use crate::report::sample_env;

    #[test]
    fn a_flight_round_trips_to_the_nanosecond_and_draws_its_surroundings() {
        let env = sample_env();
        let (_, flight) = env.flights.iter().find(|(n, _)| n == "wespr-wind-00").unwrap();
        let path = env.plans.get(crate::plan::Planner::Wespr).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("f.flight.mcap");
        let surroundings = Surroundings { scene: &env.scene, path: Some(path), wind: Some(&env.field) };
        flight.write_with(&file, &Lineage::standalone("test"), Some(&surroundings)).unwrap();
        let (back, meta) = FlightLog::read(&file).unwrap();
        assert_eq!(meta.schema_version, FlightLog::VERSION);
        // Values exactly, times to the nanosecond.
        assert_eq!(back.pose.len(), flight.pose.len());
        for (a, b) in back.pose.iter().zip(&flight.pose) {
            assert!((a.t - b.t).abs() <= 0.5e-9, "{} vs {}", a.t, b.t);
            assert_eq!((a.position, a.orientation), (b.position, b.orientation));
        }
        let values = |f: &FlightLog| {
            (
                f.setpoint.iter().map(|s| (s.position, s.velocity, s.acceleration, s.yaw)).collect::<Vec<_>>(),
                f.motors.iter().map(|m| m.motors).collect::<Vec<_>>(),
            )
        };
        assert_eq!(values(&back), values(flight));
        assert_eq!(
            back.extra.iter().map(|(n, s)| (n, s.len())).collect::<Vec<_>>(),
            flight.extra.iter().map(|(n, s)| (n, s.len())).collect::<Vec<_>>()
        );
        assert_eq!(
            (back.events.len(), back.meta.clone(), back.motor_unit.clone()),
            (flight.events.len(), flight.meta.clone(), flight.motor_unit.clone())
        );

        let channels = summary(&file).unwrap().channels;
        let schema_of = |topic: &str| channels.iter().find(|c| c.0 == topic).map(|c| c.1.clone());
        assert_eq!(schema_of("/pose").as_deref(), Some("foxglove.PoseInFrame"));
        assert_eq!(schema_of("/scene").as_deref(), Some("foxglove.SceneUpdate"));
        assert_eq!(schema_of("/wind").as_deref(), Some("foxglove.Grid"));
        let messages = read_messages(&file).unwrap();
        let scene = SceneUpdate::decode(messages.iter().find(|m| m.topic == "/scene").unwrap().data.as_slice()).unwrap();
        let ids: Vec<&str> = scene.entities.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(ids.iter().filter(|id| id.starts_with("obstacle/")).count(), env.scene.obstacles.len());
        assert!(ids.contains(&"path/wespr") && ids.contains(&"arena"), "{ids:?}");
        assert_eq!(ids.iter().filter(|id| id.starts_with("fan/")).count(), env.scene.fans.len());
        // Each obstacle edge drawn at the ground, at the top and upright: 6 points per vertex.
        let o = &env.scene.obstacles[0];
        assert_eq!(scene.entities[1].lines[0].points.len(), 6 * o.footprint.vertices().len());
        let grid = Grid::decode(messages.iter().find(|m| m.topic == "/wind").unwrap().data.as_slice()).unwrap();
        let step = (WIND_GRID_M / env.field.resolution).round() as usize;
        let (nx, ny) = (env.field.nx.div_ceil(step), env.field.ny.div_ceil(step));
        assert_eq!((grid.column_count as usize, grid.data.len()), (nx, nx * ny * 8));
        // Cell (i, j) of the grid is field cell (i·step, j·step).
        let (i, j) = (nx / 2, ny / 3);
        let at = (j * nx + i) * 8;
        let k = j * step * env.field.nx + i * step;
        assert_eq!(f32::from_le_bytes(grid.data[at + 4..at + 8].try_into().unwrap()), env.field.uy[k]);
    }

    /// A version-1 flight file (JSON messages) is still read.
    #[test]
    fn version_1_json_flight_files_are_still_read() {
        use crate::flight::{EventKind, Source};
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("old.flight.mcap");
        let flight_meta = FlightMeta { planner: None, condition: None, trial: Some(3), source: Source::Simulated { seed: 1 } };
        let meta = ArtifactMeta {
            schema: FlightLog::SCHEMA.into(),
            schema_version: Version::new(1, 0, 0),
            lineage: Lineage::standalone("wespr 0.1 (before 2.0)"),
            attrs: json!({"flight": flight_meta, "motor_unit": "N", "collided": false}),
        };
        let mut w = McapArtifactWriter::create(&file, &meta).unwrap();
        let pose = w.json_channel("/pose", "foxglove.PoseInFrame", &json!({})).unwrap();
        w.write_json(
            pose,
            10_000_000,
            &json!({"t": 0.01, "pose": {"position": {"x": 1.0, "y": 2.0, "z": 0.3}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}}),
        )
        .unwrap();
        let events = w.json_channel("/events", "wespr.Event", &json!({})).unwrap();
        w.write_json(events, 10_000_000, &json!({"t": 0.01, "kind": "landing", "detail": ""})).unwrap();
        w.finish().unwrap();
        let (f, _) = FlightLog::read(&file).unwrap();
        assert_eq!((f.pose.len(), f.pose[0].t, f.pose[0].position), (1, 0.01, Vector3::new(1.0, 2.0, 0.3)));
        assert_eq!(f.events[0].kind, EventKind::Landing);
        assert_eq!(f.meta.trial, Some(3));
    }
}
