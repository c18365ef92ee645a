//! rosbag2 (MCAP storage) import: bags written here with the `mcap` crate the way rosbag2's
//! MCAP plugin writes them (profile "ros2", "ros2msg" schemas holding the message definition,
//! "cdr" channels with QoS metadata), CDR payloads encoded by hand, values compared exactly.

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::Path;

use mcap::records::MessageHeader;
use wespr::flight::Source;
use wespr::logs::rosbag2;
use wespr::logs::rosbag2::CdrWriter;

const POSE_STAMPED_DEF: &str = "# A Pose with reference coordinate frame and timestamp

std_msgs/Header header
Pose pose

================================================================================
MSG: geometry_msgs/Pose
Point position
Quaternion orientation

================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z

================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1

================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id

================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
";

const ODOMETRY_DEF: &str = "# This represents an estimate of a position and velocity in free space.

std_msgs/Header header
string child_frame_id
geometry_msgs/PoseWithCovariance pose
geometry_msgs/TwistWithCovariance twist

================================================================================
MSG: geometry_msgs/PoseWithCovariance
Pose pose
float64[36] covariance

================================================================================
MSG: geometry_msgs/TwistWithCovariance
Twist twist
float64[36] covariance

================================================================================
MSG: geometry_msgs/Twist
Vector3  linear
Vector3  angular

================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
";

const QOS: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false\n";

/// Every struct is bracketed by `open`/`close`: DHEADERs in D_CDR2, nothing in XCDR1 and CDR2.
fn header(c: &mut CdrWriter, sec: i32, nanosec: u32, frame: &str) {
    let h = c.open();
    let stamp = c.open();
    c.i32(sec);
    c.u32(nanosec);
    c.close(stamp);
    c.string(frame);
    c.close(h);
}

fn pose(c: &mut CdrWriter, p: [f64; 3], q: [f64; 4]) {
    let whole = c.open();
    for part in [&p[..], &q[..]] {
        let m = c.open();
        for &v in part {
            c.f64(v);
        }
        c.close(m);
    }
    c.close(whole);
}

fn pose_stamped(le: bool, sec: i32, nanosec: u32, p: [f64; 3], q: [f64; 4]) -> Vec<u8> {
    let mut c = CdrWriter::new(le);
    header(&mut c, sec, nanosec, "world");
    pose(&mut c, p, q);
    c.buf
}

fn odometry(le: bool, sec: i32, nanosec: u32, p: [f64; 3], q: [f64; 4], v: [f64; 3]) -> Vec<u8> {
    let mut c = CdrWriter::new(le);
    header(&mut c, sec, nanosec, "world");
    c.string("cf1");
    pose(&mut c, p, q);
    for k in 0..36 {
        c.f64(if k % 7 == 0 { 0.001 } else { 0.0 });
    }
    for x in v.into_iter().chain([0.1, -0.2, 0.3]) {
        c.f64(x);
    }
    for k in 0..36 {
        c.f64(if k % 7 == 0 { 0.01 } else { 0.0 });
    }
    c.buf
}

struct Topic {
    name: &'static str,
    schema: &'static str,
    schema_encoding: &'static str,
    definition: &'static str,
    /// (log time ns, CDR payload)
    messages: Vec<(u64, Vec<u8>)>,
}

fn topic(name: &'static str, schema: &'static str, definition: &'static str, messages: Vec<(u64, Vec<u8>)>) -> Topic {
    Topic { name, schema, schema_encoding: "ros2msg", definition, messages }
}

/// A bag as rosbag2's MCAP plugin writes it; messages interleaved in log-time order.
fn bag(topics: &[Topic], chunked: bool) -> Vec<u8> {
    let options = mcap::WriteOptions::new().compression(None).profile("ros2").library("rosbag2 test").use_chunks(chunked);
    let mut writer = options.create(Cursor::new(Vec::new())).unwrap();
    let mut all = Vec::new();
    for t in topics {
        let schema = writer.add_schema(t.schema, t.schema_encoding, t.definition.as_bytes()).unwrap();
        let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), QOS.to_string())]);
        let channel = writer.add_channel(schema, t.name, "cdr", &metadata).unwrap();
        for (log_time, data) in &t.messages {
            all.push((*log_time, channel, data.clone()));
        }
    }
    all.sort_by_key(|(log_time, channel, _)| (*log_time, *channel));
    for (sequence, (log_time, channel_id, data)) in (1..).zip(all) {
        writer.write_to_known_channel(&MessageHeader { channel_id, sequence, log_time, publish_time: log_time }, &data).unwrap();
    }
    writer.finish().unwrap();
    writer.into_inner().into_inner()
}

const SEC: i32 = 1_700_000_000;
/// Receive times unrelated to the stamps, to show the stamps are used.
const LOG0: u64 = 1_800_000_000_000_000_000;

const QUATS: [[f64; 4]; 5] = [[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.6, 0.8], [0.5, 0.5, 0.5, 0.5], [0.0, 0.0, -0.6, 0.8], [0.6, 0.0, 0.0, 0.8]];

fn position(k: usize) -> [f64; 3] {
    [k as f64 * 0.25, -1.0 + k as f64 * 0.5, 0.3 + k as f64 * 0.125]
}

fn velocity(k: usize) -> [f64; 3] {
    [0.1 * k as f64, -0.7, 1e-3 * k as f64]
}

/// Pose at stamps 5, 15, …, 45 ms past SEC; odometry at 0, 10, …, 40 ms.
fn pose_topic(name: &'static str, le: bool) -> Topic {
    let messages = (0..5).map(|k| (LOG0 + 7 * k as u64, pose_stamped(le, SEC, 5_000_000 + 10_000_000 * k as u32, position(k), QUATS[k]))).collect();
    topic(name, "geometry_msgs/msg/PoseStamped", POSE_STAMPED_DEF, messages)
}

fn odom_topic(name: &'static str, le: bool) -> Topic {
    let messages = (0..5)
        .map(|k| (LOG0 + 3 * k as u64, odometry(le, SEC, 10_000_000 * k as u32, position(k).map(|x| x + 10.0), QUATS[4 - k], velocity(k))))
        .collect();
    topic(name, "nav_msgs/msg/Odometry", ODOMETRY_DEF, messages)
}

fn check_standard_flight(imported: &wespr::logs::Imported) {
    let f = &imported.flight;
    assert_eq!(f.pose.len(), 5);
    assert_eq!(f.velocity.len(), 5);
    let pose_t = [0.005, 0.015, 0.025, 0.035, 0.045];
    let vel_t = [0.0, 0.01, 0.02, 0.03, 0.04];
    for k in 0..5 {
        let p = &f.pose[k];
        assert_eq!(p.t, pose_t[k]);
        assert_eq!(p.position.as_slice(), position(k).as_slice());
        // nalgebra stores (i, j, k, w): ROS order (x, y, z, w), kept bit for bit.
        assert_eq!(p.orientation.coords.as_slice(), QUATS[k].as_slice());
        let v = &f.velocity[k];
        assert_eq!(v.t, vel_t[k]);
        assert_eq!(v.velocity.as_slice(), velocity(k).as_slice());
    }
    assert!(f.setpoint.is_empty() && f.motors.is_empty() && f.events.is_empty() && f.extra.is_empty());
    assert_eq!((f.meta.planner, f.meta.condition, f.meta.trial), (None, None, None));
}

#[test]
fn little_endian_pose_and_odometry() {
    let bytes = bag(&[pose_topic("/cf1/pose", true), odom_topic("/cf1/odom", true)], true);
    let imported = rosbag2::import(&bytes, "flight_01.mcap", &rosbag2::BagOptions::default()).unwrap();
    check_standard_flight(&imported);
    assert_eq!(
        imported.flight.meta.source,
        Source::Imported { file: "flight_01.mcap".into(), format: "rosbag2".into(), blake3: blake3::hash(&bytes).to_hex().to_string(), damage: None }
    );
    let notes = imported.notes.join("\n");
    assert!(notes.contains("pose from /cf1/pose"), "{notes}");
    assert!(notes.contains("velocity from /cf1/odom") && notes.contains("world frame"), "{notes}");
    assert!(!notes.contains("ignoring"), "{notes}");
}

#[test]
fn big_endian_payloads_and_unchunked_bag() {
    let bytes = bag(&[pose_topic("/cf1/pose", false), odom_topic("/cf1/odom", false)], false);
    check_standard_flight(&rosbag2::import(&bytes, "be.mcap", &rosbag2::BagOptions::default()).unwrap());
    // Mixed: one topic of each endianness in one bag.
    let bytes = bag(&[pose_topic("/cf1/pose", true), odom_topic("/cf1/odom", false)], true);
    check_standard_flight(&rosbag2::import(&bytes, "mixed.mcap", &rosbag2::BagOptions::default()).unwrap());
}

#[test]
fn odometry_only_gives_pose_and_velocity() {
    let bytes = bag(&[odom_topic("/cf1/odom", true)], true);
    let imported = rosbag2::import(&bytes, "odom.mcap", &rosbag2::BagOptions::default()).unwrap();
    let f = &imported.flight;
    assert_eq!(f.pose.len(), 5);
    for k in 0..5 {
        assert_eq!(f.pose[k].t, f.velocity[k].t);
        assert_eq!(f.pose[k].position.as_slice(), position(k).map(|x| x + 10.0).as_slice());
        assert_eq!(f.pose[k].orientation.coords.as_slice(), QUATS[4 - k].as_slice());
        assert_eq!(f.velocity[k].velocity.as_slice(), velocity(k).as_slice());
    }
    assert_eq!(f.pose[4].t, 0.04);
    assert!(imported.notes.iter().any(|n| n.contains("pose from /cf1/odom pose.pose")), "{:?}", imported.notes);
}

#[test]
fn pose_only_bag_has_no_velocity() {
    let bytes = bag(&[pose_topic("/cf1/pose", true)], true);
    let imported = rosbag2::import(&bytes, "pose.mcap", &rosbag2::BagOptions::default()).unwrap();
    assert_eq!(imported.flight.pose.len(), 5);
    // Relative to the first pose stamp now.
    assert_eq!(imported.flight.pose[0].t, 0.0);
    assert_eq!(imported.flight.pose[4].t, 0.04);
    assert!(imported.flight.velocity.is_empty());
    assert!(imported.notes.iter().any(|n| n.contains("no velocity")), "{:?}", imported.notes);
}

#[test]
fn several_topics_first_by_name_others_noted() {
    let mut other = pose_topic("/cf2/pose", true);
    other.messages.truncate(2);
    let mut other_odom = odom_topic("/cf3/odom", true);
    other_odom.messages.truncate(1);
    let bytes = bag(&[other, pose_topic("/cf1/pose", true), other_odom, odom_topic("/cf1/odom", true)], true);
    let imported = rosbag2::import(&bytes, "swarm.mcap", &rosbag2::BagOptions::default()).unwrap();
    check_standard_flight(&imported);
    let notes = imported.notes.join("\n");
    assert!(notes.contains("using /cf1/pose, ignoring /cf2/pose (2 messages)"), "{notes}");
    assert!(notes.contains("using /cf1/odom, ignoring /cf3/odom (1 messages)"), "{notes}");
}

#[test]
fn zero_stamp_falls_back_to_log_time() {
    let messages = (0..3).map(|k| (1_000_000_000 + 20_000_000 * k as u64, pose_stamped(true, 0, 0, position(k), QUATS[k]))).collect();
    let bytes = bag(&[topic("/cf1/pose", "geometry_msgs/msg/PoseStamped", POSE_STAMPED_DEF, messages)], true);
    let imported = rosbag2::import(&bytes, "zero.mcap", &rosbag2::BagOptions::default()).unwrap();
    let t: Vec<f64> = imported.flight.pose.iter().map(|p| p.t).collect();
    assert_eq!(t, [0.0, 0.02, 0.04]);
    assert!(imported.notes.iter().any(|n| n.contains("3 messages had a zero header stamp")), "{:?}", imported.notes);
}

#[test]
fn non_unit_quaternion_is_normalized() {
    let messages = vec![(1, pose_stamped(true, 1, 0, [0.0; 3], [0.0, 0.0, 0.0, 2.0]))];
    let bytes = bag(&[topic("/cf1/pose", "geometry_msgs/msg/PoseStamped", POSE_STAMPED_DEF, messages)], true);
    let imported = rosbag2::import(&bytes, "q.mcap", &rosbag2::BagOptions::default()).unwrap();
    assert_eq!(imported.flight.pose[0].orientation.coords.as_slice(), [0.0, 0.0, 0.0, 1.0].as_slice());
    assert!(imported.notes.iter().any(|n| n.contains("normalized 1")), "{:?}", imported.notes);
}

#[test]
fn truncated_cdr_message_is_an_error_with_topic_index_and_offset() {
    let mut t = pose_topic("/cf1/pose", true);
    let full_len = t.messages[3].1.len();
    t.messages[3].1.truncate(full_len - 4);
    let bytes = bag(&[t, odom_topic("/cf1/odom", true)], true);
    let err = format!("{:#}", rosbag2::import(&bytes, "cut.mcap", &rosbag2::BagOptions::default()).unwrap_err());
    // The last float64 (orientation.w) starts 8 bytes before the end of the full message.
    let offset = full_len - 8;
    assert!(err.contains("topic /cf1/pose, message 3"), "{err}");
    assert!(err.contains(&format!("byte offset {offset}")), "{err}");
    assert!(err.contains("pose.orientation"), "{err}");

    let mut t = odom_topic("/cf1/odom", false);
    t.messages[0].1.truncate(3);
    let err = format!("{:#}", rosbag2::import(&bag(&[t], true), "cut.mcap", &rosbag2::BagOptions::default()).unwrap_err());
    assert!(err.contains("topic /cf1/odom, message 0") && err.contains("byte offset 0"), "{err}");
}

#[test]
fn bag_without_pose_topics_lists_what_it_has() {
    let rosout = topic("/rosout", "rcl_interfaces/msg/Log", "byte DEBUG=10\n", vec![(5, vec![0, 1, 0, 0, 1, 2, 3, 4])]);
    let tf = topic("/tf", "tf2_msgs/msg/TFMessage", "geometry_msgs/TransformStamped[] transforms\n", vec![]);
    // Right name, wrong schema encoding: not decodable as ros2msg/CDR.
    let mut ros1 = pose_topic("/cf1/pose", true);
    ros1.schema_encoding = "ros1msg";
    let bytes = bag(&[rosout, tf, ros1], true);
    let err = format!("{:#}", rosbag2::import(&bytes, "none.mcap", &rosbag2::BagOptions::default()).unwrap_err());
    for needle in [
        "/rosout (rcl_interfaces/msg/Log [ros2msg]",
        "/tf (tf2_msgs/msg/TFMessage",
        "/cf1/pose (geometry_msgs/msg/PoseStamped [ros1msg]",
        "1 messages",
        "5 messages",
    ] {
        assert!(err.contains(needle), "missing {needle:?} in: {err}");
    }

    let err = format!("{:#}", rosbag2::import(&bag(&[], true), "empty.mcap", &rosbag2::BagOptions::default()).unwrap_err());
    assert!(err.contains("no channels"), "{err}");
}

#[test]
fn topics_without_messages_are_an_error() {
    let mut p = pose_topic("/cf1/pose", true);
    p.messages.clear();
    let err = format!("{:#}", rosbag2::import(&bag(&[p], true), "quiet.mcap", &rosbag2::BagOptions::default()).unwrap_err());
    assert!(err.contains("no messages") && err.contains("/cf1/pose"), "{err}");
}

#[test]
fn corrupt_mcap_is_an_error_not_a_panic() {
    for chunked in [true, false] {
        let bytes = bag(&[pose_topic("/cf1/pose", true), odom_topic("/cf1/odom", true)], chunked);
        // Every truncation of the file.
        for len in 0..bytes.len() {
            assert!(rosbag2::import(&bytes[..len], "cut.mcap", &rosbag2::BagOptions::default()).is_err(), "truncated to {len} bytes was accepted");
        }
        // Every byte flipped: may or may not be detected (not everything is CRC-checked), must not panic.
        for i in 0..bytes.len() {
            for flip in [0x01, 0x80, 0xff] {
                let mut b = bytes.clone();
                b[i] ^= flip;
                let _ = rosbag2::import(&b, "flip.mcap", &rosbag2::BagOptions::default());
            }
        }
    }
    let err = format!("{:#}", rosbag2::import(b"definitely not an mcap file", "junk.mcap", &rosbag2::BagOptions::default()).unwrap_err());
    assert!(err.contains("not an MCAP file"), "{err}");
}

// Crazyswarm2 in full: /tf, motion capture, custom log topics, XCDR2.

use wespr::logs::rosbag2::Encoding;

fn tf_message(encoding: Encoding, sec: i32, nanosec: u32, transforms: &[(&str, [f64; 3], [f64; 4])]) -> Vec<u8> {
    let mut c = CdrWriter::with(encoding, true);
    let m = c.open();
    let seq = c.open_sequence();
    c.u32(transforms.len() as u32);
    for (child, p, q) in transforms {
        let t = c.open();
        header(&mut c, sec, nanosec, "world");
        c.string(child);
        pose(&mut c, *p, *q);
        c.close(t);
    }
    c.close(seq);
    c.close(m);
    c.buf
}

fn named_poses(encoding: Encoding, sec: i32, nanosec: u32, poses: &[(&str, [f64; 3], [f64; 4])]) -> Vec<u8> {
    let mut c = CdrWriter::with(encoding, false);
    let m = c.open();
    header(&mut c, sec, nanosec, "world");
    let seq = c.open_sequence();
    c.u32(poses.len() as u32);
    for (name, p, q) in poses {
        let e = c.open();
        c.string(name);
        pose(&mut c, *p, *q);
        c.close(e);
    }
    c.close(seq);
    c.close(m);
    c.buf
}

fn log_data(encoding: Encoding, sec: i32, nanosec: u32, timestamp: u32, values: &[f32]) -> Vec<u8> {
    let mut c = CdrWriter::with(encoding, true);
    let m = c.open();
    header(&mut c, sec, nanosec, "world");
    c.u32(timestamp);
    c.u32(values.len() as u32);
    for &v in values {
        c.f32(v);
    }
    c.close(m);
    c.buf
}

const N: usize = 50;

/// A Crazyswarm2 flight of cf231: its /tf (beside another Crazyflie's), the motion-capture
/// poses (beside a wand; one frame position-only), and two custom log topics whose receive
/// stamps jitter by up to 2 ms while their on-board timestamps step exactly 10 ms. Each topic
/// in another encapsulation: XCDR1, CDR2 (final) and D_CDR2 (appendable).
fn crazyswarm2_bag() -> Vec<u8> {
    let ms = |k: usize, extra: u32| 10_000_000 * k as u32 + 1_000_000 * extra;
    let tf = (0..N)
        .map(|k| {
            (
                LOG0 + k as u64,
                tf_message(Encoding::Xcdr2Delimited, SEC, ms(k, 0), &[("cf5", [9.0; 3], QUATS[0]), ("cf231", position(k), QUATS[k % 5])]),
            )
        })
        .collect();
    let mocap = (0..N)
        .map(|k| {
            let q = if k == 7 { [f64::NAN; 4] } else { QUATS[k % 5] };
            (
                LOG0 + k as u64,
                named_poses(Encoding::Xcdr2, SEC, ms(k, 2), &[("wand", [0.0; 3], QUATS[0]), ("cf231", position(k).map(|x| x + 0.01), q)]),
            )
        })
        .collect();
    let setpoints = (0..N)
        .map(|k| (LOG0 + k as u64, log_data(Encoding::Xcdr1, SEC, ms(k, (k % 3) as u32), 1000 + 10 * k as u32, &[k as f32 * 0.1, 0.5, 0.4])))
        .collect();
    let motors = (0..N)
        .map(|k| (LOG0 + k as u64, log_data(Encoding::Xcdr2Delimited, SEC, ms(k, (k % 2) as u32), 1000 + 10 * k as u32, &[30000.0 + k as f32; 4])))
        .collect();
    bag(
        &[
            topic("/tf", "tf2_msgs/msg/TFMessage", "geometry_msgs/TransformStamped[] transforms\n", tf),
            topic("/poses", "motion_capture_tracking_interfaces/msg/NamedPoseArray", "std_msgs/Header header\nNamedPose[] poses\n", mocap),
            topic(
                "/cf231/setpoints",
                "crazyflie_interfaces/msg/LogDataGeneric",
                "std_msgs/Header header\nuint32 timestamp\nfloat32[] values\n",
                setpoints,
            ),
            topic("/cf231/motors", "crazyflie_interfaces/msg/LogDataGeneric", "std_msgs/Header header\nuint32 timestamp\nfloat32[] values\n", motors),
        ],
        true,
    )
}

const CRAZYFLIES_YAML: &str = "fileversion: 3
robots:
  cf231:
    enabled: true
    uri: radio://0/80/2M/E7E7E7E7E7
    initial_position: [0.3, 0.3, 0.0]
    type: cf21
    firmware_logging:
      custom_topics:
        motors:
          frequency: 100
          vars: [\"motor.m1\", \"motor.m2\", \"motor.m3\", \"motor.m4\"]
robot_types:
  cf21:
    motion_capture:
      tracking: \"librigidbodytracker\"
all:
  firmware_logging:
    enabled: true
    default_topics:
      pose:
        frequency: 10
    custom_topics:
      setpoints:
        frequency: 100
        vars: [\"ctrltarget.x\", \"ctrltarget.y\", \"ctrltarget.z\"]
      motors:
        frequency: 10
        vars: [\"pm.vbat\"]
  reference_frame: \"world\"
";

#[test]
fn crazyflies_yaml_names_the_custom_log_topics_robots_over_all() {
    let topics = rosbag2::custom_log_topics(CRAZYFLIES_YAML).unwrap();
    assert_eq!(topics["setpoints"], ["ctrltarget.x", "ctrltarget.y", "ctrltarget.z"]);
    assert_eq!(topics["motors"], ["motor.m1", "motor.m2", "motor.m3", "motor.m4"]);
    let err = format!("{:#}", rosbag2::custom_log_topics("all:\n  firmware_logging:\n    custom_topics:\n      x:\n        vars: 3\n").unwrap_err());
    assert!(err.contains("all.firmware_logging.custom_topics.x.vars"), "{err}");
}

#[test]
fn a_crazyswarm2_bag_in_full_tf_motion_capture_log_topics_and_xcdr2() {
    let bytes = crazyswarm2_bag();
    let options = rosbag2::BagOptions { robot: None, log_vars: rosbag2::custom_log_topics(CRAZYFLIES_YAML).unwrap() };
    let imported = rosbag2::import(&bytes, "cs2.mcap", &options).unwrap();
    let (f, notes) = (&imported.flight, imported.notes.join("\n"));
    // The pose: cf231's transforms (D_CDR2), values exact, the other Crazyflie's left out.
    assert_eq!(f.pose.len(), N, "{notes}");
    for k in 0..N {
        assert_eq!(f.pose[k].position.as_slice(), position(k).as_slice());
        assert_eq!(f.pose[k].orientation.coords.as_slice(), QUATS[k % 5].as_slice());
        assert!((f.pose[k].t - 0.01 * k as f64).abs() < 1e-12);
    }
    assert!(notes.contains("pose from /tf") && notes.contains("\"cf231\""), "{notes}");
    // Motion capture (CDR2, big-endian) as ground truth, the position-only frame kept.
    let truth = |axis: &str| &f.extra.iter().find(|(n, _)| n == axis).unwrap_or_else(|| panic!("no {axis}: {notes}")).1;
    assert_eq!(truth("true.x").len(), N);
    for k in 0..N {
        let (t, y) = truth("true.y")[k];
        assert!((t - (0.002 + 0.01 * k as f64)).abs() < 1e-12 && y == position(k)[1] + 0.01, "{t} {y}");
    }
    assert!(notes.contains("ground truth"), "{notes}");
    // Log topics: named by crazyflies.yaml, timed by their on-board timestamps (exact 10 ms
    // steps despite the stamps' jitter), on the bag's clock.
    assert_eq!((f.setpoint.len(), f.motors.len()), (N, N), "{notes}");
    for k in 0..N {
        assert!((f.setpoint[k].position.x - f64::from(k as f32 * 0.1)).abs() < 1e-12);
        assert!((f.setpoint[k].position.z - f64::from(0.4f32)).abs() < 1e-12);
        if k > 0 {
            assert!((f.setpoint[k].t - f.setpoint[k - 1].t - 0.01).abs() < 1e-9);
        }
        assert_eq!(f.motors[k].motors, [30000.0 + k as f64; 4]);
    }
    assert!(f.setpoint[0].t.abs() < 2e-3, "on the bag's clock: {}", f.setpoint[0].t);
    assert_eq!(f.motor_unit, "pwm");
    // Unnamed values are kept, with the fix in the notes; a wrong count is an error.
    let unnamed = rosbag2::import(&bytes, "cs2.mcap", &rosbag2::BagOptions::default()).unwrap();
    assert!(unnamed.flight.extra.iter().any(|(n, _)| n == "setpoints[2]"));
    assert!(unnamed.notes.join("\n").contains("--log-vars setpoints="), "{:?}", unnamed.notes);
    let wrong = rosbag2::BagOptions { robot: None, log_vars: BTreeMap::from([("/cf231/motors".into(), vec!["motor.m1".into()])]) };
    let err = format!("{:#}", rosbag2::import(&bytes, "cs2.mcap", &wrong).unwrap_err());
    assert!(err.contains("/cf231/motors") && err.contains("4 values"), "{err}");
    // Another robot: its transforms, no motion capture of it.
    let cf5 = rosbag2::BagOptions { robot: Some("cf5".into()), ..options.clone() };
    let other = rosbag2::import(&bytes, "cs2.mcap", &cf5).unwrap();
    assert_eq!(other.flight.pose[0].position.as_slice(), [9.0; 3].as_slice());
    assert!(other.notes.join("\n").contains("no pose named \"cf5\""), "{:?}", other.notes);
}

#[test]
fn crazyswarm2_bags_survive_byte_flips() {
    let bytes = crazyswarm2_bag();
    let options = rosbag2::BagOptions { robot: None, log_vars: rosbag2::custom_log_topics(CRAZYFLIES_YAML).unwrap() };
    let mut state = 0x5eed_u64;
    for _ in 0..3000 {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let i = (state >> 33) as usize % bytes.len();
        let mut b = bytes.clone();
        b[i] ^= 1 << ((state >> 20) % 8);
        let _ = rosbag2::import(&b, "flip.mcap", &options);
    }
}

use crate::common::python;

/// XCDR2 as another implementation writes it: pycdr2 (Cyclone DDS's Python CDR serializer)
/// encodes the messages, final and appendable, both endians (tests/interop/xcdr2_messages.py);
/// the importer reads them back to the values the script wrote.
#[test]
fn xcdr2_payloads_from_pycdr2_decode_to_the_values_written() {
    let Some(python) = python::python_or_skip("pycdr2") else { return };
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/xcdr2_messages.py");
    let out = std::process::Command::new(python).arg(&script).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let messages: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap();
    let hex = |s: &str| (0..s.len()).step_by(2).map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap()).collect::<Vec<u8>>();
    let bag_of = |name: &str| {
        let mut topics: Vec<Topic> = Vec::new();
        for (k, m) in messages.iter().filter(|m| m["bag"] == name).enumerate() {
            let (topic_name, schema) = (m["topic"].as_str().unwrap().to_owned(), m["schema"].as_str().unwrap().to_owned());
            let payload = (LOG0 + k as u64, hex(m["hex"].as_str().unwrap()));
            match topics.iter_mut().find(|t| t.name == topic_name) {
                Some(t) => t.messages.push(payload),
                None => topics.push(topic(topic_name.leak(), schema.leak(), "", vec![payload])),
            }
        }
        bag(&topics, true)
    };
    // Bag A: CDR2 and D_CDR2, little- and big-endian.
    let a = rosbag2::import(&bag_of("a"), "a.mcap", &rosbag2::BagOptions::default()).unwrap();
    assert_eq!(a.flight.pose.len(), 4, "{:?}", a.notes);
    for (k, p) in a.flight.pose.iter().enumerate() {
        assert_eq!(p.position.as_slice(), [k as f64, -0.5 * k as f64, 0.25].as_slice(), "variant {k}");
        assert_eq!(p.orientation.coords.as_slice(), [0.0, 0.0, 0.6, 0.8].as_slice());
        assert!((p.t - 0.01 * k as f64).abs() < 1e-12);
    }
    // Bag B: TFMessage, NamedPoseArray, LogDataGeneric, appendable.
    let options = rosbag2::BagOptions {
        robot: None,
        log_vars: BTreeMap::from([("targets".into(), vec!["ctrltarget.x".into(), "ctrltarget.y".into(), "ctrltarget.z".into()])]),
    };
    let b = rosbag2::import(&bag_of("b"), "b.mcap", &options).unwrap();
    let f = &b.flight;
    assert_eq!((f.pose.len(), f.setpoint.len()), (5, 5), "{:?}", b.notes);
    let truth_x = &f.extra.iter().find(|(n, _)| n == "true.x").expect("motion capture as truth").1;
    for (k, truth) in truth_x.iter().enumerate().take(5) {
        assert_eq!(f.pose[k].position.as_slice(), [0.1 * k as f64, 1.0, 0.5].as_slice());
        assert_eq!(truth.1, 0.1 * k as f64 + 0.01);
        assert_eq!(f.setpoint[k].position.x, f64::from((0.1 * k as f64) as f32));
        assert!((f.setpoint[k].t - 0.01 * k as f64).abs() < 1e-9);
    }
}
