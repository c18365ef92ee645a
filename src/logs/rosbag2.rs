//! ROS 2 bags in MCAP storage (rosbag2 plugin `mcap`, profile "ros2") → [`FlightLog`].
//!
//! Reads the channels Crazyswarm2 records for a Crazyflie: `geometry_msgs/msg/PoseStamped`
//! (e.g. `/cf1/pose`, the motion-capture or state-estimate pose) and `nav_msgs/msg/Odometry`
//! (e.g. `/cf1/odom`), CDR-encoded (`message_encoding == "cdr"`, schema encoding `"ros2msg"`).
//! The CDR decoder is our own: plain CDR / XCDR1, little or big endian, every read bounds
//! checked.
//!
//! * Pose: from the first PoseStamped topic (by name); without one, from the first Odometry
//!   topic's `pose.pose`.
//! * Velocity: from the first Odometry topic's `twist.twist.linear`, used as is: Crazyswarm2
//!   publishes the odometry twist in the world frame (REP 103 would put it in
//!   `child_frame_id`; it is not rotated).
//! * Time: each message's header stamp (the MCAP log time where the stamp is zero), in seconds
//!   from the earliest imported message.
//!
//! Everything else in the bag (other topics, angular rates, covariances) is left out.

use std::collections::BTreeMap;
use std::fmt;

use anyhow::{Context, Result, anyhow, bail};
use mcap::records::Record;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::flight::{FlightLog, FlightMeta, PoseSample, Source, VelocitySample};
use crate::logs::Imported;

/// The importer's name in [`Source::Imported::format`].
pub const FORMAT: &str = "rosbag2";
pub const POSE_STAMPED: &str = "geometry_msgs/msg/PoseStamped";
pub const ODOMETRY: &str = "nav_msgs/msg/Odometry";
pub const TF_MESSAGE: &str = "tf2_msgs/msg/TFMessage";
pub const NAMED_POSE_ARRAY: &str = "motion_capture_tracking_interfaces/msg/NamedPoseArray";
pub const LOG_DATA_GENERIC: &str = "crazyflie_interfaces/msg/LogDataGeneric";

const MESSAGE_ENCODING: &str = "cdr";
const SCHEMA_ENCODING: &str = "ros2msg";
/// Quaternions this close to unit norm (|q|² within this of 1) are kept bit for bit.
const UNIT_NORM2_TOLERANCE: f64 = 1e-12;

/// What a bag alone does not say.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BagOptions {
    /// The Crazyflie's name (`cf231`): the child frame of its `/tf` transform and its name in
    /// the motion-capture poses. Default: the one namespace of the bag's Crazyflie topics.
    pub robot: Option<String>,
    /// The variable names of each `LogDataGeneric` topic's values, by topic (`/cf231/est`) or
    /// by its last segment (`est`, as `crazyflies.yaml` names it).
    pub log_vars: BTreeMap<String, Vec<String>>,
}

/// The custom log topics a Crazyswarm2 `crazyflies.yaml` declares (`firmware_logging:
/// custom_topics: <name>: {vars: [...]}` under `all`, then each of `robot_types`, then each of
/// `robots`, later ones replacing earlier, as the Crazyswarm2 server merges them): topic
/// name → variable names.
pub fn custom_log_topics(yaml: &str) -> Result<BTreeMap<String, Vec<String>>> {
    use yaml_rust2::{Yaml, YamlLoader};
    let docs = YamlLoader::load_from_str(yaml).map_err(|e| anyhow!("not valid YAML: {e}"))?;
    let Some(doc) = docs.first() else { return Ok(BTreeMap::new()) };
    let mut scopes: Vec<(String, &Yaml)> = vec![("all".into(), &doc["all"])];
    for group in ["robot_types", "robots"] {
        if let Some(entries) = doc[group].as_hash() {
            scopes.extend(entries.iter().map(|(k, v)| (format!("{group}.{}", k.as_str().unwrap_or("?")), v)));
        }
    }
    let mut topics = BTreeMap::new();
    for (scope, node) in scopes {
        let Some(custom) = node["firmware_logging"]["custom_topics"].as_hash() else { continue };
        for (name, topic) in custom {
            let name = name.as_str().with_context(|| format!("{scope}.firmware_logging.custom_topics: a topic name is not a string"))?;
            let vars = topic["vars"]
                .as_vec()
                .with_context(|| format!("{scope}.firmware_logging.custom_topics.{name}.vars: expected a list of variable names"))?
                .iter()
                .map(|v| {
                    v.as_str().map(str::to_owned).with_context(|| format!("{scope}.firmware_logging.custom_topics.{name}.vars: {v:?} is not a name"))
                })
                .collect::<Result<Vec<_>>>()?;
            topics.insert(name.to_owned(), vars);
        }
    }
    Ok(topics)
}

/// Import a rosbag2 MCAP file (the `.mcap` inside the bag directory). `file_name` is recorded
/// in the flight's [`Source`]; errors do not repeat it (the caller prefixes the path).
pub fn import(bytes: &[u8], file_name: &str, options: &BagOptions) -> Result<Imported> {
    let bag = read_bag(bytes).context("not a readable rosbag2 MCAP file")?;
    build(bag, bytes, file_name, options)
}

// ---------------------------------------------------------------------------------------------
// MCAP: channels, schemas and the messages of the channels we can use.

struct ChannelInfo {
    topic: String,
    schema_id: u16,
    message_encoding: String,
}

struct SchemaInfo {
    name: String,
    encoding: String,
}

#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Debug)]
enum Kind {
    PoseStamped,
    Odometry,
    Tf,
    NamedPoses,
    LogData,
}

impl Kind {
    const ALL: [Kind; 5] = [Kind::PoseStamped, Kind::Odometry, Kind::Tf, Kind::NamedPoses, Kind::LogData];

    fn schema_name(self) -> &'static str {
        match self {
            Kind::PoseStamped => POSE_STAMPED,
            Kind::Odometry => ODOMETRY,
            Kind::Tf => TF_MESSAGE,
            Kind::NamedPoses => NAMED_POSE_ARRAY,
            Kind::LogData => LOG_DATA_GENERIC,
        }
    }
}

struct RawMessage {
    log_time: u64,
    data: Vec<u8>,
}

/// A channel whose schema and encoding we decode.
struct Candidate {
    topic: String,
    channel_id: u16,
    kind: Kind,
    messages: Vec<RawMessage>,
}

struct Bag {
    profile: Option<String>,
    channels: BTreeMap<u16, ChannelInfo>,
    schemas: BTreeMap<u16, SchemaInfo>,
    /// Messages of candidate channels, by channel id, in file order.
    messages: BTreeMap<u16, Vec<RawMessage>>,
    message_counts: BTreeMap<u16, u64>,
}

impl Bag {
    fn kind_of(&self, channel: &ChannelInfo) -> Option<Kind> {
        if channel.message_encoding != MESSAGE_ENCODING {
            return None;
        }
        let schema = self.schemas.get(&channel.schema_id)?;
        if schema.encoding != SCHEMA_ENCODING {
            return None;
        }
        Kind::ALL.into_iter().find(|k| k.schema_name() == schema.name)
    }

    /// "topic (schema, schema encoding, message encoding, N messages)" for every channel.
    fn describe_channels(&self) -> String {
        if self.channels.is_empty() {
            return "the bag has no channels".into();
        }
        let mut lines: Vec<String> = self
            .channels
            .iter()
            .map(|(id, c)| {
                let schema = match self.schemas.get(&c.schema_id) {
                    Some(s) => format!("{} [{}]", s.name, s.encoding),
                    None => "no schema".into(),
                };
                let count = self.message_counts.get(id).copied().unwrap_or(0);
                format!("{} ({schema}, message encoding {:?}, {count} messages)", c.topic, c.message_encoding)
            })
            .collect();
        lines.sort();
        format!("the bag has: {}", lines.join("; "))
    }
}

fn read_bag(bytes: &[u8]) -> Result<Bag> {
    if bytes.starts_with(b"SQLite format 3\0") {
        bail!("this is a rosbag2 sqlite3 (.db3) bag; only the mcap storage is supported (convert it with `ros2 bag convert`)");
    }
    if bytes.starts_with(&[0x28, 0xb5, 0x2f, 0xfd]) {
        bail!("this file is zstd-compressed as a whole (rosbag2 file compression); decompress it first (`zstd -d`)");
    }
    if !bytes.starts_with(mcap::MAGIC) {
        bail!("not an MCAP file (no MCAP magic at the start)");
    }
    // The mcap crate can panic on some corrupt files (e.g. an arithmetic overflow in its chunk
    // reader); a panic there must not take the caller down.
    match std::panic::catch_unwind(|| read_records(bytes)) {
        Ok(result) => result,
        Err(_) => bail!("corrupt MCAP file (the MCAP reader failed on it)"),
    }
}

fn read_records(bytes: &[u8]) -> Result<Bag> {
    let mut bag =
        Bag { profile: None, channels: BTreeMap::new(), schemas: BTreeMap::new(), messages: BTreeMap::new(), message_counts: BTreeMap::new() };
    for record in mcap::read::LinearReader::new(bytes)? {
        match record.map_err(mcap_error)? {
            Record::Chunk { header, data } if header.compression.is_empty() => {
                // Uncompressed chunks are walked here, bounds checked (mcap 0.25's own chunk
                // reader overflows on a record longer than its chunk).
                let calculated = crc32fast::hash(&data);
                if header.uncompressed_crc != 0 && header.uncompressed_crc != calculated {
                    bail!("corrupt MCAP chunk: CRC {calculated:#010x}, expected {:#010x}", header.uncompressed_crc);
                }
                let mut rest: &[u8] = &data;
                while !rest.is_empty() {
                    let (opcode, body, tail) = split_record(rest).context("corrupt MCAP chunk")?;
                    add_record(&mut bag, mcap::read::parse_record(opcode, body).map_err(mcap_error)?)?;
                    rest = tail;
                }
            }
            Record::Chunk { header, data } => {
                for record in mcap::read::ChunkReader::new(header, &data).map_err(mcap_error)? {
                    add_record(&mut bag, record.map_err(mcap_error)?)?;
                }
            }
            record => add_record(&mut bag, record)?,
        }
    }
    Ok(bag)
}

/// One record (opcode u8, length u64 LE, body) off the front of `bytes`: (opcode, body, rest).
fn split_record(bytes: &[u8]) -> Result<(u8, &[u8], &[u8])> {
    let (&opcode, rest) = bytes.split_first().context("empty record")?;
    let (len, rest) = rest.split_first_chunk::<8>().context("record truncated in its length")?;
    let len = u64::from_le_bytes(*len);
    match usize::try_from(len).ok().filter(|&len| len <= rest.len()) {
        Some(len) => Ok((opcode, &rest[..len], &rest[len..])),
        None => bail!("record (opcode {opcode:#04x}) of {len} bytes, only {} left in the chunk", rest.len()),
    }
}

fn mcap_error(e: mcap::McapError) -> anyhow::Error {
    match e {
        mcap::McapError::UnsupportedCompression(c) => anyhow!(
            "its chunks are {c:?}-compressed and this build of wespr reads only uncompressed MCAP \
             (decompress the bag first, e.g. with the mcap CLI: `mcap decompress`)"
        ),
        e => anyhow::Error::new(e).context("corrupt MCAP file"),
    }
}

fn add_record(bag: &mut Bag, record: Record) -> Result<()> {
    match record {
        Record::Header(h) => bag.profile = Some(h.profile),
        Record::Schema { header, .. } => {
            // The summary section repeats schemas and channels: the first one wins.
            bag.schemas.entry(header.id).or_insert(SchemaInfo { name: header.name, encoding: header.encoding });
        }
        Record::Channel(c) => {
            bag.channels.entry(c.id).or_insert(ChannelInfo { topic: c.topic, schema_id: c.schema_id, message_encoding: c.message_encoding });
        }
        Record::Message { header, data } => {
            let channel = bag
                .channels
                .get(&header.channel_id)
                .with_context(|| format!("message (sequence {}) on channel id {} before its channel record", header.sequence, header.channel_id))?;
            *bag.message_counts.entry(header.channel_id).or_default() += 1;
            if bag.kind_of(channel).is_some() {
                bag.messages.entry(header.channel_id).or_default().push(RawMessage { log_time: header.log_time, data: data.into_owned() });
            }
        }
        _ => {}
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Building the flight.

/// One decoded message's time and values, before times are made relative.
struct Stamped<T> {
    ns: i128,
    value: T,
}

fn build(mut bag: Bag, bytes: &[u8], file_name: &str, options: &BagOptions) -> Result<Imported> {
    let mut notes = Vec::new();
    if let Some(profile) = &bag.profile
        && profile != "ros2"
    {
        notes.push(format!("MCAP profile is {profile:?}, not \"ros2\"; read as a rosbag2 bag anyway"));
    }

    let mut candidates: Vec<Candidate> = Vec::new();
    let mut messages = std::mem::take(&mut bag.messages);
    for (id, channel) in &bag.channels {
        if let Some(kind) = bag.kind_of(channel) {
            candidates.push(Candidate { topic: channel.topic.clone(), channel_id: *id, kind, messages: messages.remove(id).unwrap_or_default() });
        }
    }
    candidates.sort_by(|a, b| (a.kind, &a.topic, a.channel_id).cmp(&(b.kind, &b.topic, b.channel_id)));
    if candidates.is_empty() {
        let kinds: Vec<&str> = Kind::ALL.iter().map(|k| k.schema_name()).collect();
        bail!("no topic of {} (CDR-encoded, ros2msg schema); {}", kinds.join(", "), bag.describe_channels());
    }
    let robot = options.robot.clone().or_else(|| robot_name(&candidates));

    let mut zero_stamps = 0usize;
    let mut estimate: Vec<Stamped<Pose>> = Vec::new();
    let mut velocities: Vec<Stamped<[f64; 3]>> = Vec::new();
    let mut truth: Vec<Stamped<Pose>> = Vec::new();
    let mut pose_source = None;
    // Whether the pose is the motion capture's (which may track a position only).
    let mut from_mocap = false;

    let pose_topic = choose(&candidates, Kind::PoseStamped, &mut notes);
    if let Some(c) = pose_topic {
        for (index, m) in c.messages.iter().enumerate() {
            let msg = decode_pose_stamped(&m.data).map_err(|e| e.at(&c.topic, index))?;
            estimate.push(Stamped { ns: stamp_ns(msg.header.stamp, m.log_time, &mut zero_stamps), value: msg.pose });
            if index == 0 {
                pose_source = Some(format!("pose from {} ({POSE_STAMPED}, frame_id {:?})", c.topic, msg.header.frame_id));
            }
        }
    }
    // The Crazyflie's transform (world → its name): the estimate when no pose topic has it.
    for c in candidates.iter().filter(|c| c.kind == Kind::Tf) {
        let mut found = Vec::new();
        let mut children = std::collections::BTreeSet::new();
        for (index, m) in c.messages.iter().enumerate() {
            for t in decode_tf(&m.data).map_err(|e| e.at(&c.topic, index))? {
                if robot.as_deref() == Some(t.child_frame_id.as_str()) {
                    found.push(Stamped { ns: stamp_ns(t.header.stamp, m.log_time, &mut zero_stamps), value: t.transform });
                } else {
                    children.insert(t.child_frame_id);
                }
            }
        }
        match (&robot, found.is_empty(), pose_topic.is_some()) {
            (None, _, _) => notes.push(format!("{}: which child frame is the Crazyflie? pass --body NAME (frames: {})", c.topic, join(&children))),
            (Some(r), true, _) => notes.push(format!("{}: no transform to {r:?} (frames: {})", c.topic, join(&children))),
            (Some(r), false, true) => notes.push(format!("{}: {} transforms to {r:?} not used: the pose topic gives the pose", c.topic, found.len())),
            (Some(r), false, false) if estimate.is_empty() => {
                pose_source = Some(format!("pose from {} ({TF_MESSAGE}, the transforms to child frame {r:?})", c.topic));
                estimate = found;
            }
            (Some(_), false, false) => notes.push(format!("{}: a second transform topic, not used", c.topic)),
        }
    }
    let odom_topic = choose(&candidates, Kind::Odometry, &mut notes);
    if let Some(c) = odom_topic {
        let use_pose = estimate.is_empty();
        for (index, m) in c.messages.iter().enumerate() {
            let msg = decode_odometry(&m.data).map_err(|e| e.at(&c.topic, index))?;
            let ns = stamp_ns(msg.header.stamp, m.log_time, &mut zero_stamps);
            if use_pose {
                estimate.push(Stamped { ns, value: msg.pose });
            }
            velocities.push(Stamped { ns, value: msg.twist_linear });
            if index == 0 {
                if use_pose {
                    pose_source =
                        Some(format!("no {POSE_STAMPED} topic: pose from {} pose.pose ({ODOMETRY}, frame_id {:?})", c.topic, msg.header.frame_id));
                }
                notes.push(format!(
                    "velocity from {} twist.twist.linear ({ODOMETRY}, frame_id {:?}, child_frame_id {:?}), used as is: \
                     Crazyswarm2 publishes the odometry twist in the world frame",
                    c.topic, msg.header.frame_id, msg.child_frame_id
                ));
            }
        }
    } else {
        notes.push(format!("no {ODOMETRY} topic: no velocity"));
    }
    // Motion capture: ground truth beside the estimate, or the pose when there is none.
    if let Some(c) = choose(&candidates, Kind::NamedPoses, &mut notes) {
        let mut names = std::collections::BTreeSet::new();
        for (index, m) in c.messages.iter().enumerate() {
            let msg = decode_named_poses(&m.data).map_err(|e| e.at(&c.topic, index))?;
            let ns = stamp_ns(msg.header.stamp, m.log_time, &mut zero_stamps);
            for (name, pose) in msg.poses {
                if robot.as_deref() == Some(name.as_str()) {
                    truth.push(Stamped { ns, value: pose });
                } else {
                    names.insert(name);
                }
            }
        }
        match &robot {
            None => notes.push(format!("{}: which rigid body is the Crazyflie? pass --body NAME (bodies: {})", c.topic, join(&names))),
            Some(r) if truth.is_empty() => notes.push(format!("{}: no pose named {r:?} (bodies: {})", c.topic, join(&names))),
            Some(r) if estimate.is_empty() => {
                pose_source = Some(format!("pose from {} ({NAMED_POSE_ARRAY}, body {r:?})", c.topic));
                estimate = std::mem::take(&mut truth);
                from_mocap = true;
            }
            Some(r) => notes.push(format!("motion capture from {} (body {r:?}) as ground truth beside the estimate: true.x/y/z", c.topic)),
        }
    }
    let mut log_vars: Vec<NamedSeries> = Vec::new();
    for c in candidates.iter().filter(|c| c.kind == Kind::LogData) {
        log_vars.extend(log_data(c, options, &mut notes)?);
    }

    if let Some(source) = &pose_source {
        notes.insert(0, source.clone());
    }
    if estimate.is_empty() && velocities.is_empty() && log_vars.is_empty() {
        bail!("the bag's pose, transform, odometry, motion-capture and log topics have no messages for the Crazyflie; {}", bag.describe_channels());
    }
    if zero_stamps > 0 {
        notes.push(format!(
            "{} a zero header stamp: their MCAP log time was used instead",
            crate::text::count(zero_stamps, "message had", "messages had")
        ));
    }

    let t0 = estimate
        .iter()
        .chain(&truth)
        .map(|p| p.ns)
        .chain(velocities.iter().map(|v| v.ns))
        .chain(log_vars.iter().flat_map(|(_, s)| s.iter().map(|p| p.0)))
        .min()
        .unwrap_or(0);
    let seconds = |ns: i128| (ns - t0) as f64 / 1e9;

    let mut skipped = 0usize;
    let mut normalized = 0usize;
    // Motion capture tracking only a position publishes a NaN orientation: its position is kept.
    let mut poses = |stamped: &[Stamped<Pose>], position_only_ok: bool| -> Vec<PoseSample> {
        let mut out = Vec::with_capacity(stamped.len());
        for p in stamped {
            let position = Vector3::from(p.value.position);
            let [x, y, z, w] = p.value.orientation;
            let q = Quaternion::new(w, x, y, z);
            let norm2 = q.norm_squared();
            let position_only = position_only_ok && norm2.is_nan();
            if !position.iter().all(|v| v.is_finite()) || !position_only && (!norm2.is_finite() || norm2 < 1e-12) {
                skipped += 1;
                continue;
            }
            let orientation = if position_only {
                UnitQuaternion::identity()
            } else if (norm2 - 1.0).abs() <= UNIT_NORM2_TOLERANCE {
                UnitQuaternion::new_unchecked(q)
            } else {
                normalized += 1;
                UnitQuaternion::from_quaternion(q)
            };
            out.push(PoseSample { t: seconds(p.ns), position, orientation });
        }
        out
    };
    let mut pose = poses(&estimate, from_mocap);
    let mut true_pose = poses(&truth, true);
    let mut velocity: Vec<VelocitySample> = Vec::with_capacity(velocities.len());
    for v in &velocities {
        let value = Vector3::from(v.value);
        if !value.iter().all(|x| x.is_finite()) {
            skipped += 1;
            continue;
        }
        velocity.push(VelocitySample { t: seconds(v.ns), velocity: value });
    }
    if skipped > 0 {
        notes.push(format!("skipped {} with non-finite values or a zero quaternion", crate::text::count(skipped, "sample", "samples")));
    }
    if normalized > 0 {
        notes.push(format!("normalized {normalized} orientation quaternions that were not unit length"));
    }
    let unsorted = !pose.is_sorted_by(|a, b| a.t <= b.t) || !velocity.is_sorted_by(|a, b| a.t <= b.t) || !true_pose.is_sorted_by(|a, b| a.t <= b.t);
    if unsorted {
        pose.sort_by(|a, b| a.t.total_cmp(&b.t));
        true_pose.sort_by(|a, b| a.t.total_cmp(&b.t));
        velocity.sort_by(|a, b| a.t.total_cmp(&b.t));
        notes.push("messages were not in time order: sorted by stamp".into());
    }

    let source = Source::imported(file_name, FORMAT, bytes);
    let meta = FlightMeta { planner: None, condition: None, trial: None, source };
    // The log topics' variables (setpoints, motors, …) through the shared mapping; the pose
    // and velocity topics, where there are any, take precedence over logged estimates.
    let mut flight = if log_vars.is_empty() {
        FlightLog::empty(meta)
    } else {
        let vars = log_vars.into_iter().map(|(name, s)| (name, s.into_iter().map(|(ns, v)| (seconds(ns), v)).collect())).collect();
        let mut from_logs = crate::logs::variables::to_flight(vars, meta, 0.0);
        notes.append(&mut from_logs.notes);
        from_logs.flight
    };
    if !pose.is_empty() {
        if !flight.pose.is_empty() {
            notes.push(format!("{} logged stateEstimate poses not used: the pose comes from a topic", flight.pose.len()));
        }
        flight.pose = pose;
    }
    if !velocity.is_empty() {
        flight.velocity = velocity;
    }
    if !true_pose.is_empty() {
        for (k, axis) in ["true.x", "true.y", "true.z"].into_iter().enumerate() {
            flight.extra.push((axis.to_owned(), true_pose.iter().map(|p| (p.t, p.position[k])).collect()));
        }
    }
    Ok(Imported { flight, notes })
}

fn join(names: &std::collections::BTreeSet<String>) -> String {
    if names.is_empty() { "none".into() } else { names.iter().cloned().collect::<Vec<_>>().join(", ") }
}

/// The one namespace of the bag's Crazyflie topics (`/cf231/pose` → `cf231`), if there is one.
fn robot_name(candidates: &[Candidate]) -> Option<String> {
    let spaces: std::collections::BTreeSet<&str> = candidates
        .iter()
        .filter(|c| matches!(c.kind, Kind::PoseStamped | Kind::Odometry | Kind::LogData))
        .filter_map(|c| c.topic.strip_prefix('/')?.split_once('/').map(|(ns, _)| ns))
        .collect();
    match spaces.len() {
        1 => spaces.into_iter().next().map(str::to_owned),
        _ => None,
    }
}

/// One logged variable: its name and its (time on the bag's clock, ns; value) samples.
type NamedSeries = (String, Vec<(i128, f64)>);

/// A `LogDataGeneric` topic's values as named series on the bag's clock. Sample times are the
/// on-board `timestamp` (ms: no radio or ROS jitter) moved onto the header stamps' clock by the
/// median of (stamp − timestamp) over the topic.
fn log_data(c: &Candidate, options: &BagOptions, notes: &mut Vec<String>) -> Result<Vec<NamedSeries>> {
    let last = c.topic.rsplit('/').next().unwrap_or(&c.topic);
    let names = options.log_vars.get(&c.topic).or_else(|| options.log_vars.get(last));
    let mut decoded = Vec::with_capacity(c.messages.len());
    let mut zero_stamps = 0;
    for (index, m) in c.messages.iter().enumerate() {
        let msg = decode_log_data(&m.data).map_err(|e| e.at(&c.topic, index))?;
        let ns = stamp_ns(msg.header.stamp, m.log_time, &mut zero_stamps);
        decoded.push((ns, msg));
    }
    let Some((_, first)) = decoded.first() else { return Ok(vec![]) };
    let width = first.values.len();
    let names: Vec<String> = match names {
        Some(names) if names.len() == width => names.clone(),
        Some(names) => bail!("topic {}: {} variable names given ({}), but its messages have {width} values", c.topic, names.len(), names.join(", ")),
        None => {
            notes.push(format!(
                "topic {}: {width} unnamed values kept as {last}[0]…: name them with --log-vars {last}=group.var,… or a crazyflies.yaml beside the bag",
                c.topic
            ));
            (0..width).map(|k| format!("{last}[{k}]")).collect()
        }
    };
    let mut offsets: Vec<i128> = decoded.iter().map(|(ns, m)| ns - i128::from(m.timestamp) * 1_000_000).collect();
    offsets.sort_unstable();
    let offset = offsets[offsets.len() / 2];
    let mut series: Vec<(String, Vec<(i128, f64)>)> = names.into_iter().map(|n| (n, Vec::with_capacity(decoded.len()))).collect();
    for (index, (_, m)) in decoded.iter().enumerate() {
        if m.values.len() != width {
            bail!("topic {}, message {index} (0-based): {} values, the first message has {width}", c.topic, m.values.len());
        }
        let ns = i128::from(m.timestamp) * 1_000_000 + offset;
        for (s, v) in series.iter_mut().zip(&m.values) {
            s.1.push((ns, f64::from(*v)));
        }
    }
    notes.push(format!(
        "log topic {} ({LOG_DATA_GENERIC}): {}, timed by its on-board timestamp",
        c.topic,
        series.iter().map(|s| s.0.as_str()).collect::<Vec<_>>().join(", ")
    ));
    Ok(series)
}

/// The first topic of `kind` by name (preferring one with messages); a note lists the others.
fn choose<'a>(candidates: &'a [Candidate], kind: Kind, notes: &mut Vec<String>) -> Option<&'a Candidate> {
    let of_kind: Vec<&Candidate> = candidates.iter().filter(|c| c.kind == kind).collect();
    let chosen = *of_kind.iter().find(|c| !c.messages.is_empty()).or(of_kind.first())?;
    let ignored: Vec<String> =
        of_kind.iter().filter(|c| c.channel_id != chosen.channel_id).map(|c| format!("{} ({} messages)", c.topic, c.messages.len())).collect();
    if !ignored.is_empty() {
        notes.push(format!("several {} topics: using {}, ignoring {}", kind.schema_name(), chosen.topic, ignored.join(", ")));
    }
    Some(chosen)
}

/// Header stamp in nanoseconds; the MCAP log time where the stamp is zero (unset).
fn stamp_ns(stamp: Time, log_time: u64, zero_stamps: &mut usize) -> i128 {
    if stamp.sec == 0 && stamp.nanosec == 0 {
        *zero_stamps += 1;
        log_time as i128
    } else {
        stamp.sec as i128 * 1_000_000_000 + stamp.nanosec as i128
    }
}

// ---------------------------------------------------------------------------------------------
// CDR: XCDR1 (plain CDR) and XCDR2 (CDR2 for final types, D_CDR2 for appendable ones).

/// A CDR decoding error at a byte offset of the message (counted from its first byte, the
/// encapsulation header included).
#[derive(Debug, Clone, PartialEq)]
struct CdrError {
    offset: usize,
    what: String,
}

impl CdrError {
    fn at(self, topic: &str, index: usize) -> anyhow::Error {
        anyhow!("topic {topic}, message {index} (0-based): {self}")
    }
}

impl fmt::Display for CdrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "CDR error at byte offset {}: {}", self.offset, self.what)
    }
}

/// Length of the encapsulation header; alignment is relative to its end.
const ENCAPSULATION: usize = 4;

/// The representation an encapsulation header names (DDS-XTypes 1.3, §7.6.3.1.2): XCDR1 aligns
/// 8-byte values to 8; XCDR2 to 4, and puts a 4-byte DHEADER (the byte length) before each
/// sequence of non-primitive elements, and, for appendable types (D_CDR2), before each struct.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    Xcdr1,
    /// CDR2: final types.
    Xcdr2,
    /// D_CDR2: appendable types.
    Xcdr2Delimited,
}

impl Encoding {
    fn id(self, little_endian: bool) -> u8 {
        let base = match self {
            Encoding::Xcdr1 => 0x00,
            Encoding::Xcdr2 => 0x06,
            Encoding::Xcdr2Delimited => 0x08,
        };
        base + u8::from(little_endian)
    }

    fn max_align(self) -> usize {
        if self == Encoding::Xcdr1 { 8 } else { 4 }
    }
}

struct Cdr<'a> {
    data: &'a [u8],
    pos: usize,
    little_endian: bool,
    encoding: Encoding,
}

impl<'a> Cdr<'a> {
    fn new(data: &'a [u8]) -> Result<Self, CdrError> {
        let Some(header) = data.get(..ENCAPSULATION) else {
            return Err(CdrError { offset: 0, what: format!("message is {} bytes, shorter than the 4-byte CDR encapsulation header", data.len()) });
        };
        let encoding = match (header[0], header[1]) {
            (0x00, 0x00 | 0x01) => Encoding::Xcdr1,
            (0x00, 0x06 | 0x07) => Encoding::Xcdr2,
            (0x00, 0x08 | 0x09) => Encoding::Xcdr2Delimited,
            (0x00, id @ (0x02 | 0x03 | 0x0a | 0x0b)) => {
                return Err(CdrError {
                    offset: 0,
                    what: format!(
                        "CDR encapsulation 0x00{id:02x} is a parameter list (mutable types), which ROS 2 messages do not use; not supported"
                    ),
                });
            }
            (a, b) => {
                return Err(CdrError {
                    offset: 0,
                    what: format!("unsupported CDR encapsulation 0x{a:02x}{b:02x} (XCDR1 0x0000/0x0001, XCDR2 0x0006–0x0009 are read)"),
                });
            }
        };
        Ok(Cdr { data, pos: ENCAPSULATION, little_endian: header[1] & 1 == 1, encoding })
    }

    /// `n` bytes at the next multiple of `align` (relative to the end of the encapsulation header).
    fn take<const N: usize>(&mut self, align: usize, field: &str) -> Result<[u8; N], CdrError> {
        let align = align.min(self.encoding.max_align());
        let misalign = (self.pos - ENCAPSULATION) % align;
        let start = if misalign == 0 { self.pos } else { self.pos + (align - misalign) };
        match self.data.get(start..).and_then(|rest| rest.get(..N)) {
            Some(bytes) => {
                self.pos = start + N;
                let mut out = [0u8; N];
                out.copy_from_slice(bytes);
                Ok(out)
            }
            None => Err(CdrError {
                offset: start.min(self.data.len()),
                what: format!("message truncated: {field} needs {N} bytes at offset {start}, the message has {} bytes", self.data.len()),
            }),
        }
    }

    fn u32(&mut self, field: &str) -> Result<u32, CdrError> {
        let b = self.take::<4>(4, field)?;
        Ok(if self.little_endian { u32::from_le_bytes(b) } else { u32::from_be_bytes(b) })
    }

    fn i32(&mut self, field: &str) -> Result<i32, CdrError> {
        let b = self.take::<4>(4, field)?;
        Ok(if self.little_endian { i32::from_le_bytes(b) } else { i32::from_be_bytes(b) })
    }

    fn f32(&mut self, field: &str) -> Result<f32, CdrError> {
        let b = self.take::<4>(4, field)?;
        Ok(if self.little_endian { f32::from_le_bytes(b) } else { f32::from_be_bytes(b) })
    }

    fn f64(&mut self, field: &str) -> Result<f64, CdrError> {
        let b = self.take::<8>(8, field)?;
        Ok(if self.little_endian { f64::from_le_bytes(b) } else { f64::from_be_bytes(b) })
    }

    fn f64s<const N: usize>(&mut self, field: &str) -> Result<[f64; N], CdrError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64(field)?;
        }
        Ok(out)
    }

    /// uint32 length (including the terminating NUL) and the bytes.
    fn string(&mut self, field: &str) -> Result<String, CdrError> {
        let len = self.u32(field)? as usize;
        let start = self.pos;
        let Some(bytes) = self.data.get(start..).and_then(|rest| rest.get(..len)) else {
            return Err(CdrError {
                offset: start,
                what: format!("message truncated: string {field} of {len} bytes at offset {start}, the message has {} bytes", self.data.len()),
            });
        };
        self.pos = start + len;
        let text = bytes.strip_suffix(&[0]).unwrap_or(bytes);
        Ok(String::from_utf8_lossy(text).into_owned())
    }

    /// A DHEADER, checked against what is left of the message.
    fn dheader(&mut self, field: &str) -> Result<(), CdrError> {
        let at = self.pos;
        let len = self.u32(&format!("{field} DHEADER"))? as usize;
        if len > self.data.len() - self.pos {
            return Err(CdrError {
                offset: at,
                what: format!("{field} DHEADER says {len} bytes, the message has {} left", self.data.len() - self.pos),
            });
        }
        Ok(())
    }

    /// The start of a struct: its DHEADER for an appendable type in D_CDR2.
    fn open(&mut self, field: &str) -> Result<(), CdrError> {
        if self.encoding == Encoding::Xcdr2Delimited { self.dheader(field) } else { Ok(()) }
    }

    /// The length of a sequence whose elements take at least `min_size` bytes each (preceded,
    /// for non-primitive elements in XCDR2, by a DHEADER); refused if the message cannot hold it.
    fn sequence(&mut self, field: &str, min_size: usize, primitive: bool) -> Result<usize, CdrError> {
        if !primitive && self.encoding != Encoding::Xcdr1 {
            self.dheader(field)?;
        }
        let at = self.pos;
        let n = self.u32(&format!("{field} length"))? as usize;
        if n.saturating_mul(min_size) > self.data.len() - self.pos {
            return Err(CdrError {
                offset: at,
                what: format!("{field} says {n} elements, the message has {} bytes left", self.data.len() - self.pos),
            });
        }
        Ok(n)
    }
}

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Time {
    sec: i32,
    nanosec: u32,
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, PartialEq)]
struct Header {
    stamp: Time,
    frame_id: String,
}

/// `geometry_msgs/msg/Pose`: position (x, y, z), orientation (x, y, z, w) as ROS orders it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pose {
    position: [f64; 3],
    orientation: [f64; 4],
}

#[derive(Debug, Clone, PartialEq)]
struct PoseStampedMsg {
    header: Header,
    pose: Pose,
}

#[derive(Debug, Clone, PartialEq)]
struct OdometryMsg {
    header: Header,
    child_frame_id: String,
    pose: Pose,
    twist_linear: [f64; 3],
}

/// `geometry_msgs/msg/TransformStamped`, its transform as a pose.
#[derive(Debug, Clone, PartialEq)]
struct TransformMsg {
    header: Header,
    child_frame_id: String,
    transform: Pose,
}

/// `motion_capture_tracking_interfaces/msg/NamedPoseArray`.
#[derive(Debug, Clone, PartialEq)]
struct NamedPoseArrayMsg {
    header: Header,
    poses: Vec<(String, Pose)>,
}

/// `crazyflie_interfaces/msg/LogDataGeneric`.
#[derive(Debug, Clone, PartialEq)]
struct LogDataMsg {
    header: Header,
    /// On-board milliseconds.
    timestamp: u32,
    values: Vec<f32>,
}

fn header(cdr: &mut Cdr) -> Result<Header, CdrError> {
    cdr.open("header")?;
    cdr.open("header.stamp")?;
    let sec = cdr.i32("header.stamp.sec")?;
    let nanosec = cdr.u32("header.stamp.nanosec")?;
    let frame_id = cdr.string("header.frame_id")?;
    Ok(Header { stamp: Time { sec, nanosec }, frame_id })
}

fn vector<const N: usize>(cdr: &mut Cdr, field: &str) -> Result<[f64; N], CdrError> {
    cdr.open(field)?;
    cdr.f64s::<N>(field)
}

/// A `Pose` (position, orientation) or a `Transform` (translation, rotation): the same layout.
fn pose(cdr: &mut Cdr, prefix: &str, names: [&str; 2]) -> Result<Pose, CdrError> {
    cdr.open(prefix)?;
    let position = vector::<3>(cdr, &format!("{prefix}.{}", names[0]))?;
    let orientation = vector::<4>(cdr, &format!("{prefix}.{}", names[1]))?;
    Ok(Pose { position, orientation })
}

const POSE_FIELDS: [&str; 2] = ["position", "orientation"];

fn decode_pose_stamped(data: &[u8]) -> Result<PoseStampedMsg, CdrError> {
    let mut cdr = Cdr::new(data)?;
    cdr.open("PoseStamped")?;
    let header = header(&mut cdr)?;
    let pose = pose(&mut cdr, "pose", POSE_FIELDS)?;
    Ok(PoseStampedMsg { header, pose })
}

fn decode_odometry(data: &[u8]) -> Result<OdometryMsg, CdrError> {
    let mut cdr = Cdr::new(data)?;
    cdr.open("Odometry")?;
    let header = header(&mut cdr)?;
    let child_frame_id = cdr.string("child_frame_id")?;
    cdr.open("pose")?;
    let pose = pose(&mut cdr, "pose.pose", POSE_FIELDS)?;
    cdr.f64s::<36>("pose.covariance")?;
    cdr.open("twist")?;
    cdr.open("twist.twist")?;
    let twist_linear = vector::<3>(&mut cdr, "twist.twist.linear")?;
    vector::<3>(&mut cdr, "twist.twist.angular")?;
    cdr.f64s::<36>("twist.covariance")?;
    Ok(OdometryMsg { header, child_frame_id, pose, twist_linear })
}

fn decode_tf(data: &[u8]) -> Result<Vec<TransformMsg>, CdrError> {
    let mut cdr = Cdr::new(data)?;
    cdr.open("TFMessage")?;
    // A TransformStamped takes at least 4 + 8 + 4 + 4 + 56 bytes.
    let n = cdr.sequence("transforms", 76, false)?;
    (0..n)
        .map(|_| {
            cdr.open("transforms[]")?;
            let header = header(&mut cdr)?;
            let child_frame_id = cdr.string("child_frame_id")?;
            let transform = pose(&mut cdr, "transform", ["translation", "rotation"])?;
            Ok(TransformMsg { header, child_frame_id, transform })
        })
        .collect()
}

fn decode_named_poses(data: &[u8]) -> Result<NamedPoseArrayMsg, CdrError> {
    let mut cdr = Cdr::new(data)?;
    cdr.open("NamedPoseArray")?;
    let header = header(&mut cdr)?;
    let n = cdr.sequence("poses", 60, false)?;
    let poses = (0..n)
        .map(|_| {
            cdr.open("poses[]")?;
            let name = cdr.string("poses[].name")?;
            Ok((name, pose(&mut cdr, "poses[].pose", POSE_FIELDS)?))
        })
        .collect::<Result<_, CdrError>>()?;
    Ok(NamedPoseArrayMsg { header, poses })
}

fn decode_log_data(data: &[u8]) -> Result<LogDataMsg, CdrError> {
    let mut cdr = Cdr::new(data)?;
    cdr.open("LogDataGeneric")?;
    let header = header(&mut cdr)?;
    let timestamp = cdr.u32("timestamp")?;
    let n = cdr.sequence("values", 4, true)?;
    let values = (0..n).map(|_| cdr.f32("values[]")).collect::<Result<_, _>>()?;
    Ok(LogDataMsg { header, timestamp, values })
}

/// Writes CDR the way the reader expects it (alignment relative to the end of the 4-byte
/// encapsulation header): builds bags for tests and tools. For D_CDR2, [`CdrWriter::open`]
/// and [`CdrWriter::close`] bracket each struct (and each sequence of structs, in XCDR2).
pub struct CdrWriter {
    pub buf: Vec<u8>,
    le: bool,
    encoding: Encoding,
}

impl CdrWriter {
    pub fn new(little_endian: bool) -> CdrWriter {
        CdrWriter::with(Encoding::Xcdr1, little_endian)
    }

    pub fn with(encoding: Encoding, little_endian: bool) -> CdrWriter {
        CdrWriter { buf: vec![0x00, encoding.id(little_endian), 0x00, 0x00], le: little_endian, encoding }
    }

    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n.min(self.encoding.max_align())) {
            self.buf.push(0);
        }
    }

    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend(if self.le { v.to_le_bytes() } else { v.to_be_bytes() });
    }

    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend(if self.le { v.to_le_bytes() } else { v.to_be_bytes() });
    }

    pub fn f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend(if self.le { v.to_le_bytes() } else { v.to_be_bytes() });
    }

    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend(if self.le { v.to_le_bytes() } else { v.to_be_bytes() });
    }

    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend(s.as_bytes());
        self.buf.push(0);
    }

    /// Opens a struct: a DHEADER placeholder in D_CDR2 (`None` otherwise), for [`close`](Self::close).
    pub fn open(&mut self) -> Option<usize> {
        (self.encoding == Encoding::Xcdr2Delimited).then(|| self.dheader())
    }

    /// Opens a sequence of structs: a DHEADER placeholder in XCDR2.
    pub fn open_sequence(&mut self) -> Option<usize> {
        (self.encoding != Encoding::Xcdr1).then(|| self.dheader())
    }

    fn dheader(&mut self) -> usize {
        self.u32(0);
        self.buf.len()
    }

    /// Writes the byte length since `mark` into its DHEADER.
    pub fn close(&mut self, mark: Option<usize>) {
        if let Some(end) = mark {
            let len = (self.buf.len() - end) as u32;
            self.buf[end - 4..end].copy_from_slice(&if self.le { len.to_le_bytes() } else { len.to_be_bytes() });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose_stamped(le: bool, frame: &str) -> Vec<u8> {
        let mut e = CdrWriter::new(le);
        e.i32(-5);
        e.u32(123);
        e.string(frame);
        for v in [1.5, -2.25, 0.125, 0.0, 0.0, 0.6, 0.8] {
            e.f64(v);
        }
        e.buf
    }

    #[test]
    fn pose_stamped_both_endians_and_alignments() {
        // Frame ids of different lengths exercise every padding before the first float64.
        for le in [true, false] {
            for frame in ["", "w", "wo", "wor", "worl", "world", "world12", "world123"] {
                let m = decode_pose_stamped(&pose_stamped(le, frame)).unwrap();
                assert_eq!(m.header, Header { stamp: Time { sec: -5, nanosec: 123 }, frame_id: frame.into() });
                assert_eq!(m.pose, Pose { position: [1.5, -2.25, 0.125], orientation: [0.0, 0.0, 0.6, 0.8] });
            }
        }
    }

    #[test]
    fn odometry_decodes_twist_after_covariance() {
        for le in [true, false] {
            let mut e = CdrWriter::new(le);
            e.i32(7);
            e.u32(9);
            e.string("world");
            e.string("cf1");
            for v in [1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0] {
                e.f64(v);
            }
            for k in 0..36 {
                e.f64(k as f64);
            }
            for v in [0.5, -0.5, 0.25, 9.0, 9.0, 9.0] {
                e.f64(v);
            }
            for k in 0..36 {
                e.f64(-(k as f64));
            }
            let m = decode_odometry(&e.buf).unwrap();
            assert_eq!(m.child_frame_id, "cf1");
            assert_eq!(m.pose.position, [1.0, 2.0, 3.0]);
            assert_eq!(m.twist_linear, [0.5, -0.5, 0.25]);
            // One byte short: the last covariance entry is cut.
            let err = decode_odometry(&e.buf[..e.buf.len() - 1]).unwrap_err();
            assert!(err.what.contains("twist.covariance"), "{err}");
        }
    }

    #[test]
    fn every_truncation_is_an_error_with_an_offset() {
        let full = pose_stamped(true, "world");
        for len in 0..full.len() {
            let err = decode_pose_stamped(&full[..len]).unwrap_err();
            assert!(err.offset <= len, "{len}: {err}");
            assert!(err.to_string().contains("byte offset"), "{err}");
        }
        let err = decode_pose_stamped(&full[..full.len() - 8]).unwrap_err();
        assert_eq!(err.offset, full.len() - 8);
        assert!(err.what.contains("pose.orientation"), "{err}");
    }

    #[test]
    fn bad_encapsulation_and_huge_string_lengths_are_errors() {
        let mut m = pose_stamped(true, "world");
        m[1] = 0x0c;
        assert!(decode_pose_stamped(&m).unwrap_err().what.contains("0x000c"));
        m[1] = 0x03;
        assert!(decode_pose_stamped(&m).unwrap_err().what.contains("parameter list"));
        let mut m = pose_stamped(true, "world");
        m[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        let err = decode_pose_stamped(&m).unwrap_err();
        assert_eq!(err.offset, 16);
        assert!(err.what.contains("header.frame_id"), "{err}");
    }

    #[test]
    fn zero_stamp_falls_back_to_log_time() {
        let mut zeros = 0;
        assert_eq!(stamp_ns(Time { sec: 0, nanosec: 0 }, 42, &mut zeros), 42);
        assert_eq!(stamp_ns(Time { sec: -1, nanosec: 5 }, 42, &mut zeros), -999_999_995);
        assert_eq!(zeros, 1);
    }

    #[test]
    fn non_mcap_inputs_are_errors() {
        for bytes in [&b""[..], b"SQLite format 3\0rest", &[0x28, 0xb5, 0x2f, 0xfd, 0, 0], b"\x89MCAP0\r\n", b"garbage garbage garbage"] {
            assert!(import(bytes, "x.mcap", &BagOptions::default()).is_err());
        }
    }
}
