//! `wespr.flight`: one flight as MCAP, one JSON channel per stream, so Foxglove and the `mcap`
//! CLI show it as it is: `/pose` (`foxglove.PoseInFrame`), `/velocity`, `/setpoint`, `/motors`,
//! `/events`, and `/extra/<variable>` for everything else a log carried. Each message also holds
//! its time in seconds as `t` (exact; the MCAP log time is that in whole nanoseconds). The
//! flight's planner, condition, trial, source and motor unit are in the metadata attrs.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result, bail};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use semver::Version;
use serde_json::{Value, json};

use super::mcap::{McapArtifactWriter, read_json_messages};
use super::{Artifact, ArtifactMeta, Lineage};
use crate::flight::{Event, FlightLog, FlightMeta, MotorSample, PoseSample, SetpointSample, VelocitySample};

fn vector_schema() -> Value {
    json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}})
}

fn time_schema() -> Value {
    json!({"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}})
}

/// Foxglove's well-known PoseInFrame, as JSON Schema.
fn pose_schema() -> Value {
    json!({
        "title": "foxglove.PoseInFrame",
        "type": "object",
        "properties": {
            "timestamp": time_schema(),
            "frame_id": {"type": "string"},
            "pose": {"type": "object", "properties": {
                "position": vector_schema(),
                "orientation": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}}
            }},
            "t": {"type": "number", "description": "seconds from the start of the log"}
        }
    })
}

fn object_schema(title: &str, properties: Value) -> Value {
    let mut props = properties.as_object().cloned().unwrap_or_default();
    props.insert("timestamp".into(), time_schema());
    props.insert("t".into(), json!({"type": "number"}));
    json!({"title": title, "type": "object", "properties": props})
}

fn ns(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

fn stamp(t: f64) -> Value {
    let n = ns(t);
    json!({"sec": n / 1_000_000_000, "nsec": n % 1_000_000_000})
}

fn xyz(v: &Vector3<f64>) -> Value {
    json!({"x": v.x, "y": v.y, "z": v.z})
}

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

impl Artifact for FlightLog {
    const SCHEMA: &'static str = "wespr.flight";
    const VERSION: Version = Version::new(1, 0, 0);
    const FILE_NAME: &'static str = "flight.mcap";

    fn write(&self, path: &Path, lineage: &Lineage) -> Result<()> {
        let attrs = json!({"flight": self.meta, "motor_unit": self.motor_unit, "collided": self.collided()});
        let meta = ArtifactMeta { schema: Self::SCHEMA.into(), schema_version: Self::VERSION, lineage: lineage.clone(), attrs };
        let mut w = McapArtifactWriter::create(path, &meta)?;
        let pose = w.json_channel("/pose", "foxglove.PoseInFrame", &pose_schema())?;
        for s in &self.pose {
            let q = s.orientation.quaternion();
            let message = json!({"timestamp": stamp(s.t), "frame_id": "world", "t": s.t,
                "pose": {"position": xyz(&s.position), "orientation": {"x": q.i, "y": q.j, "z": q.k, "w": q.w}}});
            w.write_json(pose, ns(s.t), &message)?;
        }
        let velocity = w.json_channel("/velocity", "wespr.Velocity", &object_schema("wespr.Velocity", json!({"linear": vector_schema()})))?;
        for s in &self.velocity {
            w.write_json(velocity, ns(s.t), &json!({"timestamp": stamp(s.t), "t": s.t, "linear": xyz(&s.velocity)}))?;
        }
        let setpoint_schema = object_schema(
            "wespr.Setpoint",
            json!({"position": vector_schema(), "velocity": vector_schema(), "acceleration": vector_schema(), "yaw": {"type": "number"}}),
        );
        let setpoint = w.json_channel("/setpoint", "wespr.Setpoint", &setpoint_schema)?;
        for s in &self.setpoint {
            let message = json!({"timestamp": stamp(s.t), "t": s.t, "position": xyz(&s.position), "velocity": xyz(&s.velocity),
                "acceleration": xyz(&s.acceleration), "yaw": s.yaw});
            w.write_json(setpoint, ns(s.t), &message)?;
        }
        let motor_schema = object_schema("wespr.Motors", json!({"m": {"type": "array", "items": {"type": "number"}}, "unit": {"type": "string"}}));
        let motors = w.json_channel("/motors", "wespr.Motors", &motor_schema)?;
        for s in &self.motors {
            w.write_json(motors, ns(s.t), &json!({"timestamp": stamp(s.t), "t": s.t, "m": s.motors, "unit": self.motor_unit}))?;
        }
        let event_schema = object_schema("wespr.Event", json!({"kind": {"type": "string"}, "detail": {"type": "string"}}));
        let events = w.json_channel("/events", "wespr.Event", &event_schema)?;
        for e in &self.events {
            w.write_json(events, ns(e.t), &json!({"timestamp": stamp(e.t), "t": e.t, "kind": e.kind, "detail": e.detail}))?;
        }
        let scalar_schema = object_schema("wespr.Scalar", json!({"value": {"type": "number"}}));
        for (name, series) in &self.extra {
            let channel = w.json_channel(&format!("/extra/{name}"), "wespr.Scalar", &scalar_schema)?;
            for &(t, value) in series {
                w.write_json(channel, ns(t), &json!({"timestamp": stamp(t), "t": t, "value": value}))?;
            }
        }
        w.finish()
    }

    fn read(path: &Path) -> Result<(Self, ArtifactMeta)> {
        let meta = super::mcap::read_meta(path)?;
        meta.expect_schema(Self::SCHEMA, &Self::VERSION, path)?;
        let flight_meta: FlightMeta = meta.attr("flight", path)?;
        let mut log = FlightLog::empty(flight_meta);
        log.motor_unit = meta.attr("motor_unit", path)?;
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
        Ok((log, meta))
    }
}
