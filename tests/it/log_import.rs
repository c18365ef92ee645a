//! Log import end to end: a flight written as a uSD log and read back through `import_file`,
//! the cfclient and motion-capture CSV fixtures under tests/data/logs/, and a deterministic
//! mutation "fuzz" of the uSD parser (and the cfclient CSV parser).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use nalgebra::{UnitQuaternion, Vector3};
use wespr::flight::{Event, EventKind, FlightLog, FlightMeta, MotorSample, PoseSample, SetpointSample, Source, VelocitySample};
use wespr::logs::usd::{self, EventType, RecordSpec, UsdLogSpec, VarType, Variable};
use wespr::logs::{Format, ImportError, ImportOptions, Imported, UsdError, import_file};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/logs").join(name)
}

/// A simulated-looking flight: 2 s at 100 Hz starting at t = 0, every stream at the pose times.
fn flight(motor_unit: &str) -> FlightLog {
    let mut f = FlightLog::empty(FlightMeta { planner: None, condition: None, trial: None, source: Source::Simulated { seed: 7 } });
    for i in 0..200 {
        let t = i as f64 * 0.01;
        let position = Vector3::new(0.3 + 1.2 * t, 0.9 + 0.2 * (3.0 * t).sin(), 0.5 * (1.0 - (-4.0 * t).exp()));
        let orientation = UnitQuaternion::from_euler_angles(0.05 * (2.0 * t).sin(), -0.04 * t, 0.7 * t - 0.3);
        f.pose.push(PoseSample { t, position, orientation });
        f.velocity.push(VelocitySample { t, velocity: Vector3::new(1.2, 0.6 * (3.0 * t).cos(), 2.0 * (-4.0 * t).exp()) });
        f.setpoint.push(SetpointSample {
            t,
            position: position + Vector3::new(0.01, -0.02, 0.003),
            velocity: Vector3::new(1.2, 0.1 * t, -0.05),
            acceleration: Vector3::new(0.0, -0.3 * t, 9.81 / 7.0),
            yaw: 0.7 * t - 0.3,
        });
        let motors = if motor_unit == "pwm" {
            [0, 1, 2, 3].map(|k| (30000 + 97 * i + 13 * k) as f64)
        } else {
            [0, 1, 2, 3].map(|k| 0.066 + 0.001 * (t * (k + 1) as f64).sin())
        };
        f.motors.push(MotorSample { t, motors });
    }
    f.motor_unit = motor_unit.into();
    f.events = vec![
        Event { t: 0.0, kind: EventKind::Takeoff, detail: String::new() },
        Event { t: 1.234567, kind: EventKind::Collision, detail: "box0".into() },
        Event { t: 1.99, kind: EventKind::Landing, detail: String::new() },
    ];
    f
}

fn f32_of(x: f64) -> f64 {
    x as f32 as f64
}

fn assert_vec_f32(a: &Vector3<f64>, b: &Vector3<f64>, what: &str) {
    for k in 0..3 {
        assert_eq!(a[k], f32_of(b[k]), "{what}[{k}]: {a} vs {b}");
    }
}

/// Everything the uSD format keeps, compared at f32 precision (exactly, as f32-rounded values).
fn assert_round_trip(original: &FlightLog, imported: &FlightLog) {
    assert_eq!(imported.pose.len(), original.pose.len());
    for (a, b) in imported.pose.iter().zip(&original.pose) {
        assert!((a.t - b.t).abs() < 1e-9, "{} vs {}", a.t, b.t);
        assert_vec_f32(&a.position, &b.position, "position");
        assert!(a.orientation.angle_to(&b.orientation) < 1e-6, "orientation at {}", b.t);
    }
    assert_eq!(imported.velocity.len(), original.velocity.len());
    for (a, b) in imported.velocity.iter().zip(&original.velocity) {
        assert!((a.t - b.t).abs() < 1e-9);
        assert_vec_f32(&a.velocity, &b.velocity, "velocity");
    }
    assert_eq!(imported.setpoint.len(), original.setpoint.len());
    for (a, b) in imported.setpoint.iter().zip(&original.setpoint) {
        assert!((a.t - b.t).abs() < 1e-9);
        assert_vec_f32(&a.position, &b.position, "setpoint position");
        assert_vec_f32(&a.velocity, &b.velocity, "setpoint velocity");
        assert_vec_f32(&a.acceleration, &b.acceleration, "setpoint acceleration");
        assert!((a.yaw - b.yaw).abs() <= 1e-6 * b.yaw.abs().max(1.0), "yaw {} vs {}", a.yaw, b.yaw);
    }
    assert_eq!(imported.motors.len(), original.motors.len());
    // motor.m* import as "pwm", the unit the firmware logs; thrusts in newtons went out through
    // the inverse thrust map, so they come back within one PWM step's worth of thrust.
    assert_eq!(imported.motor_unit, "pwm");
    for (a, b) in imported.motors.iter().zip(&original.motors) {
        assert!((a.t - b.t).abs() < 1e-9);
        if original.motor_unit == "pwm" {
            assert_eq!(a.motors, b.motors.map(f64::round));
        } else {
            for (pwm, newtons) in a.motors.iter().zip(b.motors) {
                let back = wespr::crazyflie::thrust_from_pwm(*pwm);
                assert!((back - newtons).abs() < 5e-6 || (newtons <= 5.5e-4 && *pwm == 0.0), "{newtons} N → {pwm} → {back} N");
            }
        }
    }
    let kinds = |f: &FlightLog| f.events.iter().map(|e| (e.kind.clone(), (e.t * 1e6).round() as i64)).collect::<Vec<_>>();
    assert_eq!(kinds(imported), kinds(original));
    assert!(imported.events.iter().all(|e| e.detail.is_empty()), "details are not stored");
    assert!(imported.extra.is_empty(), "{:?}", imported.extra.iter().map(|e| &e.0).collect::<Vec<_>>());
}

#[test]
fn usd_round_trip_through_a_file() {
    let dir = tempfile::tempdir().unwrap();
    for unit in ["pwm", "N"] {
        let original = flight(unit);
        let spec = usd::from_flight(&original);
        assert_eq!(spec.validate(), Ok(()));
        let motor_type = spec.event_types[0].variables.iter().find(|v| v.name == "motor.m1").unwrap().ty;
        assert_eq!(motor_type, VarType::U16, "motors are logged as PWM, whatever the flight's unit");
        let bytes = usd::write(&spec);
        let path = dir.path().join(format!("log_{unit}"));
        std::fs::write(&path, &bytes).unwrap();

        let Imported { flight: imported, notes } = import_file(&path, None, &ImportOptions::default()).unwrap();
        assert_round_trip(&original, &imported);
        assert!(!notes.iter().any(|n| n.contains("truncated") || n.contains("CRC")), "{notes:?}");
        assert_eq!(
            imported.meta.source,
            Source::Imported { file: format!("log_{unit}"), format: "usd".into(), blake3: blake3::hash(&bytes).to_hex().to_string(), damage: None }
        );
        // Named explicitly, the same.
        assert_eq!(import_file(&path, Some(Format::Usd), &ImportOptions::default()).unwrap().flight, imported);
    }
}

#[test]
fn usd_round_trip_keeps_missing_streams_missing() {
    let mut original = flight("pwm");
    original.setpoint.clear();
    original.motors.clear();
    original.events.clear();
    let imported = usd::import(&usd::write(&usd::from_flight(&original)), "x", false).unwrap().flight;
    assert_eq!(imported.pose.len(), 200);
    assert_eq!(imported.velocity.len(), 200);
    assert!(imported.setpoint.is_empty() && imported.motors.is_empty() && imported.events.is_empty());
    assert_eq!(imported.motor_unit, "");
}

#[test]
fn truncated_usd_file_imports_what_it_kept_and_says_what_was_lost() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = usd::write(&usd::from_flight(&flight("pwm")));
    let path = dir.path().join("cut.bin");
    std::fs::write(&path, &bytes[..bytes.len() - 50]).unwrap();
    let imported = import_file(&path, None, &ImportOptions::default()).unwrap();
    assert!(imported.flight.pose.len() < 200 && imported.flight.pose.len() > 190);
    let notes = imported.notes.join("\n");
    assert!(notes.contains("truncated") && notes.contains("bytes lost"), "{notes}");
}

#[test]
fn import_errors_are_prefixed_with_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = usd::write(&usd::from_flight(&flight("pwm")));
    let n = bytes.len();
    bytes[n - 20] ^= 0xFF;
    let path = dir.path().join("bad_crc.bin");
    std::fs::write(&path, &bytes).unwrap();
    let err = import_file(&path, None, &ImportOptions { strict: true, ..ImportOptions::default() }).unwrap_err();
    let msg = err.to_string();
    assert!(msg.starts_with(&format!("{}: ", path.display())) && msg.contains("CRC mismatch"), "{msg}");
    let e = err.downcast_ref::<ImportError>().unwrap();
    assert_eq!(e.format, Some(Format::Usd));
    assert!(matches!(e.error.downcast_ref::<UsdError>(), Some(UsdError::CrcMismatch { .. })));
    // Without --strict the same file is read, and marked.
    let salvaged = import_file(&path, None, &ImportOptions::default()).unwrap();
    assert_eq!(salvaged.flight.meta.source.label(), "usd (damaged)");

    let unknown = dir.path().join("notes.txt");
    std::fs::write(&unknown, "hello").unwrap();
    let msg = import_file(&unknown, None, &ImportOptions::default()).unwrap_err().to_string();
    assert!(msg.starts_with(&unknown.display().to_string()) && msg.contains("cannot tell the log format"), "{msg}");

    let missing = dir.path().join("missing.csv");
    let msg = import_file(&missing, Some(Format::MocapCsv), &ImportOptions::default()).unwrap_err().to_string();
    assert!(msg.starts_with(&missing.display().to_string()) && msg.contains("cannot read"), "{msg}");

    let msg = import_file(&fixture("mocap.csv"), Some(Format::CfclientCsv), &ImportOptions::default()).unwrap_err().to_string();
    assert!(msg.contains("mocap.csv: line 1, column 1"), "{msg}");
}

#[test]
fn cfclient_csv_fixture() {
    let imported = import_file(&fixture("cfclient.csv"), None, &ImportOptions::default()).unwrap();
    let f = &imported.flight;
    assert!(matches!(&f.meta.source, Source::Imported { file, format, .. } if file == "cfclient.csv" && format == "cfclient_csv"));
    // Rows 51230..51270 ms; the 51260 row has only pm.vbat.
    assert_eq!(f.pose.iter().map(|p| (p.t * 1000.0).round()).collect::<Vec<_>>(), vec![0.0, 10.0, 20.0, 40.0]);
    assert_eq!(f.pose[3].position, Vector3::new(0.004, 0.002, 0.170));
    assert_eq!(f.velocity[2].velocity, Vector3::new(0.10, 0.05, 0.40));
    // Attitude blank at 51250 ms: held from 51240 (roll 1°, logged pitch −2° → +2° about y, yaw 5°).
    let expected = UnitQuaternion::from_euler_angles(1f64.to_radians(), 2f64.to_radians(), 5f64.to_radians());
    assert!(f.pose[2].orientation.angle_to(&expected) < 1e-12);
    assert_eq!(f.setpoint.len(), 4);
    assert_eq!(f.setpoint[1].position, Vector3::new(0.0, 0.0, 0.5));
    assert!((f.setpoint[3].yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    assert_eq!(f.motor_unit, "pwm");
    assert_eq!(f.motors[3].motors, [32000.0, 32100.0, 32200.0, 32300.0]);
    assert_eq!(f.extra.len(), 1);
    assert_eq!(f.extra[0].0, "pm.vbat");
    assert_eq!(f.extra[0].1.iter().map(|p| p.1).collect::<Vec<_>>(), vec![4.10, 4.05, 4.00]);
    assert!(imported.notes.iter().any(|n| n.contains("51230 ms")), "{:?}", imported.notes);
}

#[test]
fn mocap_csv_fixture() {
    let imported = import_file(&fixture("mocap.csv"), None, &ImportOptions::default()).unwrap();
    let f = &imported.flight;
    assert!(matches!(&f.meta.source, Source::Imported { format, .. } if format == "mocap_csv"));
    assert_eq!(f.pose.len(), 3);
    assert!((f.pose[2].t - 0.03).abs() < 1e-9);
    assert_eq!(f.pose[2].position, Vector3::new(0.13, 0.21, 0.33));
    assert!((f.pose[2].orientation.angle() - 2f64.to_radians()).abs() < 1e-6);
    assert!(f.velocity.is_empty() && f.setpoint.is_empty() && f.motors.is_empty() && f.events.is_empty());
    assert!(imported.notes.iter().any(|n| n.contains("skipped 1 rows") && n.contains("lines 4")), "{:?}", imported.notes);
}

/// Tiny deterministic generator (Knuth's MMIX LCG), high bits.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        self.0 >> 33
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn mutate(rng: &mut Lcg, base: &[u8]) -> Vec<u8> {
    let mut b = base.to_vec();
    for _ in 0..1 + rng.below(3) {
        match rng.below(6) {
            0 | 1 => {
                let i = rng.below(b.len());
                if let Some(x) = b.get_mut(i) {
                    *x ^= 1 << rng.below(8);
                }
            }
            2 => b.truncate(rng.below(b.len() + 1)),
            3 => {
                let at = rng.below(b.len() + 1);
                let n = 1 + rng.below(8);
                let bytes: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                b.splice(at..at, bytes);
            }
            4 => {
                // Overwrite a u16 with an extreme value (counts, ids).
                let i = rng.below(b.len().saturating_sub(1));
                if i + 1 < b.len() {
                    let v = [0xFFFFu16, 0, 0x8000, 0x00FF][rng.below(4)];
                    b[i..i + 2].copy_from_slice(&v.to_le_bytes());
                }
            }
            _ => {
                let at = rng.below(b.len());
                let n = rng.below(16).min(b.len() - at.min(b.len()));
                b.drain(at..at + n);
            }
        }
    }
    b
}

/// A valid uSD file using every type character and several event types.
fn fuzz_base() -> Vec<u8> {
    let vars = VarType::ALL.iter().enumerate().map(|(k, &ty)| Variable::new(format!("g.v{k}"), ty)).collect();
    let spec = UsdLogSpec {
        event_types: vec![
            EventType { id: usd::FIXED_FREQUENCY_ID, name: usd::FIXED_FREQUENCY.into(), variables: vars },
            EventType { id: 1, name: "takeoff".into(), variables: vec![] },
            EventType { id: 9, name: "estPosition".into(), variables: vec![Variable::new("stateEstimate.x", VarType::F32)] },
        ],
        records: (0..12)
            .map(|i| match i % 3 {
                0 => RecordSpec { event_id: usd::FIXED_FREQUENCY_ID, timestamp_us: i * 1000, values: (0..8).map(|k| (k * i) as f64).collect() },
                1 => RecordSpec { event_id: 1, timestamp_us: i * 1000, values: vec![] },
                _ => RecordSpec { event_id: 9, timestamp_us: i * 1000, values: vec![i as f64 * 0.1] },
            })
            .collect(),
    };
    usd::write(&spec)
}

#[test]
fn usd_parser_survives_2000_mutations() {
    let base = fuzz_base();
    assert!(usd::parse(&base).unwrap().truncation.is_complete());
    let mut rng = Lcg(0x5EED_u64);
    let (mut ok, mut err, mut salvaged) = (0, 0, 0);
    let start = Instant::now();
    for i in 0..2000 {
        let input = mutate(&mut rng, &base);
        let result = catch_unwind(AssertUnwindSafe(|| usd::parse(&input).map(|log| (log.truncation, log.records.len()))));
        match result {
            Err(_) => panic!("mutation {i} panicked: {input:02x?}"),
            Ok(Ok((t, records))) => {
                ok += 1;
                assert_eq!(t.records_kept, records);
                assert!(t.bytes_lost <= input.len());
                // What the strict parser reads, salvage reads the same.
                assert_eq!(usd::salvage(&input).map(|log| log.records.len()), Ok(records), "mutation {i}");
                // The importer on top must not panic either.
                assert!(catch_unwind(AssertUnwindSafe(|| usd::import(&input, "m", false).is_ok())).is_ok(), "import panicked on mutation {i}");
            }
            Ok(Err(e)) => {
                err += 1;
                assert!(!e.to_string().is_empty());
                // Salvage refuses only what has no readable header, and never panics.
                match catch_unwind(AssertUnwindSafe(|| usd::salvage(&input))) {
                    Err(_) => panic!("salvage panicked on mutation {i}: {input:02x?}"),
                    Ok(Ok(log)) => {
                        salvaged += 1;
                        assert_eq!(log.truncation.records_kept, log.records.len());
                        let skipped: usize = log.damage.iter().map(|d| d.bytes_skipped).sum();
                        assert!(log.header_len + skipped <= input.len(), "mutation {i}");
                        assert!(matches!(e, UsdError::UnknownEventId { .. } | UsdError::CrcMismatch { .. }), "salvaged a {e:?}");
                    }
                    Ok(Err(salvage_error)) => assert_eq!(salvage_error, e, "mutation {i}"),
                }
            }
        }
    }
    assert!(salvaged > 50, "mutations should exercise salvage: {salvaged} of {err} errors salvaged");
    let elapsed = start.elapsed();
    assert!(elapsed < Duration::from_secs(1), "2000 parses took {elapsed:?}");
    assert!(ok > 100 && err > 100, "mutations should exercise both outcomes: {ok} ok, {err} errors");
}

#[test]
fn cfclient_parser_survives_2000_mutations() {
    let base = std::fs::read(fixture("cfclient.csv")).unwrap();
    let mut rng = Lcg(42);
    let start = Instant::now();
    for i in 0..2000 {
        let input = mutate(&mut rng, &base);
        assert!(catch_unwind(AssertUnwindSafe(|| wespr::logs::import_cfclient(&input, "m").is_ok())).is_ok(), "mutation {i} panicked");
    }
    assert!(start.elapsed() < Duration::from_secs(1), "{:?}", start.elapsed());
}

// Motion-capture exports in each vendor's layout, written here from a known trajectory.

const MOCAP_FRAMES: usize = 120;
/// The frame whose cells are written as lost tracking.
const LOST_FRAME: usize = 40;

/// The truth at frame `k` (100 Hz): Z-up position in metres, roll/pitch/yaw in radians, applied
/// about X, then Y, then Z in the body's axes.
fn mocap_truth(k: usize) -> (f64, Vector3<f64>, [f64; 3]) {
    let t = k as f64 * 0.01;
    (t, Vector3::new(0.3 + 0.8 * t, 0.5 + 0.1 * (2.0 * t).sin(), 0.4 + 0.05 * t), [0.05 * (3.0 * t).sin(), -0.03 * t, 0.6 * t - 0.2])
}

fn rpy_quaternion([r, p, y]: [f64; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), r)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), p)
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), y)
}

/// Motive, format 1.23, lengths in mm, Y-up, the Crazyflie second of two rigid bodies, then
/// marker columns; one frame lost (blank cells).
fn motive_take() -> String {
    let mut s = String::from(
        "Format Version,1.23,Take Name,cf_wind_00,Take Notes,,Capture Frame Rate,100.000000,Export Frame Rate,100.000000,\
         Capture Start Time,2026-12-17 05.58.30.000 PM,Capture Start Frame,1200,Total Frames in Take,120,Total Exported Frames,120,\
         Rotation Type,Quaternion,Length Units,Millimeters,Coordinate Space,Global\n\n",
    );
    s += ",Type,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Marker,Marker,Marker\n";
    s += ",Name,wand,wand,wand,wand,wand,wand,wand,cf231,cf231,cf231,cf231,cf231,cf231,cf231,cf231:Marker1,cf231:Marker1,cf231:Marker1\n";
    s += ",ID,1,1,1,1,1,1,1,2,2,2,2,2,2,2,3,3,3\n";
    s += ",,Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Position,Position,Position\n";
    s += "Frame,Time (Seconds),X,Y,Z,W,X,Y,Z,X,Y,Z,W,X,Y,Z,X,Y,Z\n";
    for k in 0..MOCAP_FRAMES {
        let (t, p, rpy) = mocap_truth(k);
        let q = rpy_quaternion(rpy);
        // Z-up → Motive's Y-up: (x, y, z) → (x, z, −y).
        let (qv, pm) = (Vector3::new(q.i, q.k, -q.j), Vector3::new(p.x, p.z, -p.y) * 1000.0);
        let cf = if k == LOST_FRAME {
            ",,,,,,".to_owned()
        } else {
            format!("{:.9},{:.9},{:.9},{:.9},{:.6},{:.6},{:.6}", qv.x, qv.y, qv.z, q.w, pm.x, pm.y, pm.z)
        };
        s += &format!("{k},{t:.6},0,0,0,1,1.0,2.0,3.0,{cf},{:.6},{:.6},{:.6}\n", pm.x, pm.y, pm.z);
    }
    s
}

/// Qualisys 6D TSV (no FILE_VERSION, as QTM 2019–2020 writes it), two bodies, mm and degrees,
/// every line ending in a tab; one frame lost (NaN).
fn qualisys_6d() -> String {
    let mut s = format!(
        "NO_OF_FRAMES\t{MOCAP_FRAMES}\nNO_OF_CAMERAS\t4\nNO_OF_BODIES\t2\nFREQUENCY\t100\nNO_OF_ANALOG\t0\nANALOG_FREQUENCY\t0\nDESCRIPTION\t--\n\
         TIME_STAMP\t2026-12-17, 17:58:30\t22107.99179716\nDATA_INCLUDED\t6D\nBODY_NAMES\twand\tcf231\n"
    );
    let block =
        |name: &str| format!("{name} X\tY\tZ\tRoll\tPitch\tYaw\tResidual\tRot[0]\tRot[1]\tRot[2]\tRot[3]\tRot[4]\tRot[5]\tRot[6]\tRot[7]\tRot[8]\t");
    s += &format!("Frame\tTime\t{}{}\n", block("wand"), block("cf231"));
    for k in 0..MOCAP_FRAMES {
        let (t, p, rpy) = mocap_truth(k);
        let r = rpy_quaternion(rpy).to_rotation_matrix();
        let rot: Vec<String> = (0..9).map(|i| format!("{:.5}", r[(i % 3, i / 3)])).collect();
        let deg = rpy.map(f64::to_degrees);
        let cf = if k == LOST_FRAME {
            "NaN\t".repeat(16)
        } else {
            format!("{:.5}\t{:.5}\t{:.5}\t{:.9}\t{:.9}\t{:.9}\t1.2\t{}\t", p.x * 1e3, p.y * 1e3, p.z * 1e3, deg[0], deg[1], deg[2], rot.join("\t"))
        };
        s += &format!("{}\t{t:.5}\t{}{cf}\n", k + 1, "0.0\t".repeat(16));
    }
    s
}

/// Vicon Tracker segments: one object, global angle as a helical vector in degrees, mm; one
/// frame a gap (blank cells).
fn vicon_segments() -> String {
    let mut s = String::from("Segments\n100\n,,Global Angle cf231:cf231,,,,,\nFrame,Sub Frame,RX,RY,RZ,TX,TY,TZ\n,,deg,deg,deg,mm,mm,mm\n");
    for k in 0..MOCAP_FRAMES {
        let (_, p, rpy) = mocap_truth(k);
        let v = rpy_quaternion(rpy).scaled_axis().map(f64::to_degrees);
        let cells = if k == LOST_FRAME {
            ",,,,,".to_owned()
        } else {
            format!("{:.9},{:.9},{:.9},{:.6},{:.6},{:.6}", v.x, v.y, v.z, p.x * 1e3, p.y * 1e3, p.z * 1e3)
        };
        s += &format!("{},0,{cells}\n", k + 1);
    }
    s
}

/// Motive 1.2x as OptiTrack wrote it: the header rows carry no `Type`/`Name`/`ID` labels (their
/// first two cells are empty) and the time column is `Time`.
fn motive_unlabelled() -> String {
    let take = motive_take().replace("Format Version,1.23", "Format Version,1.21").replace("Frame,Time (Seconds),", "Frame,Time,");
    take.replace("\n,Type,", "\n,,").replace("\n,Name,", "\n,,").replace("\n,ID,", "\n,,")
}

/// Motive 2.x/3.x: labels in the first cell, and `Parent` and `ActiveID` rows between `ID` and
/// the `Rotation`/`Position` row.
fn motive_with_parent_rows() -> String {
    let take = motive_take().replace("Format Version,1.23", "Format Version,1.25");
    let take = take.replace("\n,Type,", "\nType,,").replace("\n,Name,", "\nName,,").replace("\n,ID,", "\nID,,");
    let parents = format!("Parent,,{}cf231,cf231,cf231\nActiveID,,{}\n", ",".repeat(14), ",".repeat(16));
    let kinds = take.find("\n,,Rotation").expect("the kinds row") + 1;
    format!("{}{parents}{}", &take[..kinds], &take[kinds..])
}

/// The frame where Vicon Tracker writes the occluded object at the origin (zeros).
const ZERO_FRAME: usize = 70;

/// Vicon Tracker's `Objects` export (section and rate rows padded with commas): the wand, then
/// the Crazyflie, global angle as a helical vector in degrees, mm; cf231 occluded in one frame
/// (blank cells) and lost in another (zeros).
fn vicon_objects() -> String {
    let mut s = String::from(
        "Objects,,,,,,,,,,,,,\n100,,,,,,,,,,,,,\n,,Global Angle wand:wand,,,,,,Global Angle cf231:cf231,,,,,\n\
         Frame,Sub Frame,RX,RY,RZ,TX,TY,TZ,RX,RY,RZ,TX,TY,TZ\n,,deg,deg,deg,mm,mm,mm,deg,deg,deg,mm,mm,mm\n",
    );
    for k in 0..MOCAP_FRAMES {
        let (_, p, rpy) = mocap_truth(k);
        let v = rpy_quaternion(rpy).scaled_axis().map(f64::to_degrees);
        let cells = match k {
            LOST_FRAME => ",,,,,".to_owned(),
            ZERO_FRAME => "0,0,0,0,0,0".to_owned(),
            _ => format!("{:.9},{:.9},{:.9},{:.6},{:.6},{:.6}", v.x, v.y, v.z, p.x * 1e3, p.y * 1e3, p.z * 1e3),
        };
        s += &format!("{},0,0,0,0,100,200,300,{cells}\n", k + 1);
    }
    s
}

/// Vicon Nexus: a `Devices` section (a force plate at 10 × the frame rate) before `Segments`.
fn vicon_nexus_with_devices() -> String {
    let mut s = String::from("Devices\n1000\n,,Force Plate 1,,\nFrame,Sub Frame,Fx,Fy,Fz\n,,N,N,N\n");
    for k in 0..3 * 10 {
        s += &format!("{},{},0.5,0.25,700\n", k / 10 + 1, k % 10);
    }
    s + "\n" + &vicon_segments()
}

/// Every frame but the lost one, times from 0, position to the file's precision, orientation
/// to `angle_tolerance`.
fn check_mocap(imported: &Imported, format: &str, angle_tolerance: f64) {
    check_mocap_lost(imported, format, angle_tolerance, &[LOST_FRAME]);
}

/// [`check_mocap`] with the frames `lost` missing and counted as skipped.
fn check_mocap_lost(imported: &Imported, format: &str, angle_tolerance: f64, lost: &[usize]) {
    let pose = &imported.flight.pose;
    assert_eq!(pose.len(), MOCAP_FRAMES - lost.len(), "{:?}", imported.notes);
    assert!(matches!(&imported.flight.meta.source, Source::Imported { format: f, .. } if f == format));
    for s in pose {
        let k = (s.t / 0.01).round() as usize;
        assert!(!lost.contains(&k), "frame {k} should be lost");
        let (t, p, rpy) = mocap_truth(k);
        assert!((s.t - t).abs() < 1e-9, "{} vs {t}", s.t);
        assert!((s.position - p).norm() < 1e-6, "frame {k}: {:?} vs {p:?}", s.position);
        assert!(s.orientation.angle_to(&rpy_quaternion(rpy)) < angle_tolerance, "frame {k}: {:?}", s.orientation);
    }
    let skipped = format!("skipped {} rows", lost.len());
    assert!(imported.notes.iter().any(|n| n.contains(&skipped)), "{:?}", imported.notes);
}

#[test]
fn motive_csv_in_millimetres_and_y_up_becomes_z_up_poses() {
    let bytes = motive_take().into_bytes();
    assert_eq!(Format::guess(Path::new("take.csv"), &bytes[..64]), Some(Format::MotiveCsv));
    let err = format!("{:#}", wespr::logs::import_bytes(&bytes, "take.csv", Format::MotiveCsv, &ImportOptions::default()).unwrap_err());
    assert!(err.contains("line 4, column 1: the file has 2 rigid bodies (\"wand\", \"cf231\"): pick one with --body NAME"), "{err}");
    let options = ImportOptions { body: Some("cf231".into()), ..ImportOptions::default() };
    let imported = wespr::logs::import_bytes(&bytes, "take.csv", Format::MotiveCsv, &options).unwrap();
    check_mocap(&imported, "motive_csv", 1e-8);
    // Euler exports are refused with the fix.
    let euler = motive_take().replace("Rotation Type,Quaternion", "Rotation Type,XYZ");
    let err = format!("{:#}", wespr::logs::import_bytes(euler.as_bytes(), "e.csv", Format::MotiveCsv, &options).unwrap_err());
    assert!(err.contains("line 1") && err.contains("Rotation Type Quaternion"), "{err}");
}

#[test]
fn qualisys_6d_tsv_in_millimetres_and_degrees() {
    let bytes = qualisys_6d().into_bytes();
    assert_eq!(Format::guess(Path::new("run_6D.tsv"), &bytes[..64]), Some(Format::QualisysTsv));
    let options = ImportOptions { body: Some("cf231".into()), ..ImportOptions::default() };
    let imported = wespr::logs::import_bytes(&bytes, "run_6D.tsv", Format::QualisysTsv, &options).unwrap();
    check_mocap(&imported, "qualisys_tsv", 1e-8);
    let other = ImportOptions { body: Some("cf9".into()), ..ImportOptions::default() };
    let err = format!("{:#}", wespr::logs::import_bytes(&bytes, "run_6D.tsv", Format::QualisysTsv, &other).unwrap_err());
    assert!(err.contains("line 10") && err.contains("no body named \"cf9\"") && err.contains("\"wand\", \"cf231\""), "{err}");
}

#[test]
fn vicon_segments_csv_in_millimetres_with_a_gap() {
    let bytes = vicon_segments().into_bytes();
    assert_eq!(Format::guess(Path::new("trial.csv"), &bytes[..64]), Some(Format::ViconCsv));
    // Frames count from 1 at 100 Hz: times from the first frame, as every importer's.
    let imported = wespr::logs::import_bytes(&bytes, "trial.csv", Format::ViconCsv, &ImportOptions::default()).unwrap();
    check_mocap(&imported, "vicon_csv", 1e-8);
    let mm = vicon_segments().replace(",,deg,deg,deg,mm,mm,mm", ",,deg,deg,deg,in,in,in");
    let err = format!("{:#}", wespr::logs::import_bytes(mm.as_bytes(), "trial.csv", Format::ViconCsv, &ImportOptions::default()).unwrap_err());
    assert!(err.contains("line 5, column 6") && err.contains("unit \"in\""), "{err}");
}

fn import_as(bytes: &[u8], format: Format, body: Option<&str>) -> Result<Imported, String> {
    let options = ImportOptions { body: body.map(str::to_owned), ..ImportOptions::default() };
    wespr::logs::import_bytes(bytes, "take.csv", format, &options).map_err(|e| format!("{e:#}"))
}

#[test]
fn motive_1_2x_without_row_labels_and_a_time_column_imports_exactly() {
    let bytes = motive_unlabelled().into_bytes();
    assert!(bytes.windows(8).any(|w| w == b"\n,,Rigid"), "the generator dropped the labels");
    assert_eq!(Format::guess(Path::new("take.csv"), &bytes[..64]), Some(Format::MotiveCsv));
    let err = import_as(&bytes, Format::MotiveCsv, None).unwrap_err();
    assert!(err.contains("line 4, column 1: the file has 2 rigid bodies"), "{err}");
    check_mocap(&import_as(&bytes, Format::MotiveCsv, Some("cf231")).unwrap(), "motive_csv", 1e-8);
    // The same take with its labels reads the same poses.
    let labelled = import_as(motive_take().as_bytes(), Format::MotiveCsv, Some("cf231")).unwrap();
    assert_eq!(import_as(&bytes, Format::MotiveCsv, Some("cf231")).unwrap().flight.pose, labelled.flight.pose);
}

#[test]
fn motive_2x_3x_with_parent_and_active_id_rows_imports_exactly() {
    let bytes = motive_with_parent_rows().into_bytes();
    assert_eq!(Format::guess(Path::new("take.csv"), &bytes[..64]), Some(Format::MotiveCsv));
    let imported = import_as(&bytes, Format::MotiveCsv, Some("cf231")).unwrap();
    check_mocap(&imported, "motive_csv", 1e-8);
    // Unlabelled, the Parent and ActiveID rows are told apart by position: Name sits below Type.
    let unlabelled = motive_with_parent_rows().replace("\nType,,", "\n,,").replace("\nName,,", "\n,,").replace("\nID,,", "\n,,");
    let unlabelled = unlabelled.replace("\nParent,,", "\n,,").replace("\nActiveID,,", "\n,,");
    assert_eq!(import_as(unlabelled.as_bytes(), Format::MotiveCsv, Some("cf231")).unwrap().flight.pose, imported.flight.pose);
}

/// `text` without its lines starting with `start`.
fn without_lines(text: &str, start: &str) -> String {
    text.lines().filter(|l| !l.starts_with(start)).map(|l| format!("{l}\n")).collect()
}

#[test]
fn motive_malformed_headers_are_refused_naming_the_line_and_the_fix() {
    // No row naming the rigid bodies' type: line 5 is the Rotation/Position row then.
    let no_type = without_lines(&motive_unlabelled(), ",,Rigid Body");
    let err = import_as(no_type.as_bytes(), Format::MotiveCsv, Some("cf231")).unwrap_err();
    assert!(err.contains("line 5, column 1: no `Type` row naming `Rigid Body` columns") && err.contains("export the take"), "{err}");
    let no_time = motive_take().replace("Frame,Time (Seconds),", "Frame,Stamp,");
    let err = import_as(no_time.as_bytes(), Format::MotiveCsv, Some("cf231")).unwrap_err();
    assert!(err.contains("line 7, column 2") && err.contains("`Time` or `Time (Seconds)`"), "{err}");
    let no_kinds = without_lines(&motive_take(), ",,Rotation");
    let err = import_as(no_kinds.as_bytes(), Format::MotiveCsv, Some("cf231")).unwrap_err();
    assert!(err.contains("line 6, column 1: no `Rotation`/`Position` row"), "{err}");
    let no_frame = without_lines(&motive_take(), "Frame,");
    let err = import_as(no_frame.as_bytes(), Format::MotiveCsv, Some("cf231")).unwrap_err();
    assert!(err.contains("line 1, column 1: no `Frame,Time,…` row"), "{err}");
}

#[test]
fn vicon_tracker_objects_with_blank_and_zero_gaps() {
    let bytes = vicon_objects().into_bytes();
    assert_eq!(Format::guess(Path::new("trial.csv"), &bytes[..64]), Some(Format::ViconCsv));
    let err = import_as(&bytes, Format::ViconCsv, None).unwrap_err();
    assert!(err.contains("line 3, column 1: the file has 2 objects (\"wand:wand\", \"cf231:cf231\")"), "{err}");
    let imported = import_as(&bytes, Format::ViconCsv, Some("cf231")).unwrap();
    check_mocap_lost(&imported, "vicon_csv", 1e-8, &[LOST_FRAME, ZERO_FRAME]);
    let lines = format!("lines {}, {}", LOST_FRAME + 6, ZERO_FRAME + 6);
    assert!(imported.notes.iter().any(|n| n.contains(&lines)), "{:?}", imported.notes);
    assert!(imported.notes.iter().any(|n| n.contains("Vicon Objects object \"cf231:cf231\" at 100 Hz")), "{:?}", imported.notes);
    let err = import_as(&bytes, Format::ViconCsv, Some("cf9")).unwrap_err();
    assert!(err.contains("line 3, column 1: no object named \"cf9\""), "{err}");
}

#[test]
fn vicon_nexus_segments_after_a_devices_section() {
    let bytes = vicon_nexus_with_devices().into_bytes();
    assert_eq!(Format::guess(Path::new("trial.csv"), &bytes[..64]), Some(Format::ViconCsv));
    check_mocap(&import_as(&bytes, Format::ViconCsv, None).unwrap(), "vicon_csv", 1e-8);
    let markers_only = "Trajectories\n100\n,,cf231:m1,,\nFrame,Sub Frame,X,Y,Z\n,,mm,mm,mm\n1,0,1,2,3\n";
    assert_eq!(Format::guess(Path::new("t.csv"), markers_only.as_bytes()), Some(Format::ViconCsv));
    let err = import_as(markers_only.as_bytes(), Format::ViconCsv, None).unwrap_err();
    assert!(err.contains("line 1, column 1: no `Objects`, `Segments` or `Model Outputs` section"), "{err}");
}

#[test]
fn motion_capture_importers_survive_2000_mutations_each() {
    let options = ImportOptions { body: Some("cf231".into()), ..ImportOptions::default() };
    let own = std::fs::read_to_string(fixture("mocap.csv")).unwrap();
    for (format, base) in [
        (Format::MotiveCsv, motive_take()),
        (Format::MotiveCsv, motive_unlabelled()),
        (Format::QualisysTsv, qualisys_6d()),
        (Format::ViconCsv, vicon_segments()),
        (Format::ViconCsv, vicon_objects()),
        (Format::MocapCsv, own),
    ] {
        let mut rng = Lcg(0xC0FFEE);
        let (mut ok, mut err) = (0, 0);
        for i in 0..2000 {
            let input = mutate(&mut rng, base.as_bytes());
            match catch_unwind(AssertUnwindSafe(|| wespr::logs::import_bytes(&input, "m", format, &options).map(|i| i.flight.pose.len()))) {
                Err(_) => panic!("{format}: mutation {i} panicked"),
                Ok(Ok(_)) => ok += 1,
                Ok(Err(e)) => {
                    err += 1;
                    assert!(!format!("{e:#}").is_empty());
                }
            }
        }
        assert!(ok > 100 && err > 20, "{format}: {ok} ok, {err} errors");
    }
}

/// cfclient writes one CSV per log block; two blocks of one session, named by the flight, make
/// one flight, merged on Timestamp, across the 24-bit counter's wrap.
#[test]
fn cfclient_blocks_of_one_session_merge_into_one_flight() {
    let wrap = 16_777_216u64;
    let start = wrap - 1000; // the counter wraps 1 s into the flight
    let (mut pose, mut setpoint) =
        ("Timestamp,stateEstimate.x,stateEstimate.y,stateEstimate.z\n".to_owned(), "Timestamp,ctrltarget.x,ctrltarget.y,ctrltarget.z\n".to_owned());
    for k in 0..200u64 {
        let t = k as f64 * 0.01;
        pose += &format!("{},{:.4},0.5,0.4\n", (start + 10 * k) % wrap, 0.3 + 0.5 * t);
        setpoint += &format!("{},{:.4},0.5,0.4\n", (start + 10 * k + 5) % wrap, 0.3 + 0.5 * (t + 0.005));
    }
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("wespr-wind-02.pose.csv"), dir.path().join("wespr-wind-02.setpoint.csv"));
    std::fs::write(&a, &pose).unwrap();
    std::fs::write(&b, &setpoint).unwrap();
    let paths = [a.clone(), b.clone()];
    let groups = wespr::logs::group_by_stem(&paths, |p| p);
    assert_eq!(groups.len(), 1);
    let files = [(a.as_path(), pose.as_bytes()), (b.as_path(), setpoint.as_bytes())];
    let (flight, notes) = wespr::logs::import_labelled(&files, None, &ImportOptions::default(), None, None, None).unwrap();
    assert_eq!((flight.pose.len(), flight.setpoint.len()), (200, 200));
    assert_eq!(flight.meta.trial, Some(2));
    assert!(flight.pose.windows(2).all(|w| (w[1].t - w[0].t - 0.01).abs() < 1e-9), "the wrap must not step time back");
    assert!((flight.setpoint[0].t - 0.005).abs() < 1e-9);
    assert!((flight.pose[199].position.x - (0.3 + 0.5 * 1.99)).abs() < 1e-4);
    assert!(
        notes[0].contains("merged 2 cfclient log blocks") && notes.iter().any(|n| n.contains("wespr-wind-02.setpoint.csv: ctrltarget.x")),
        "{notes:?}"
    );
    assert!(matches!(&flight.meta.source, Source::Imported { file, .. } if file == "wespr-wind-02.pose.csv+wespr-wind-02.setpoint.csv"));
    // Another log under the same name is not a block: refused, with the fix.
    let usd_path = dir.path().join("wespr-wind-02.usd");
    let usd_bytes = usd::write(&usd::from_flight(&flight));
    let err = format!(
        "{:#}",
        wespr::logs::import_labelled(
            &[(a.as_path(), pose.as_bytes()), (usd_path.as_path(), &usd_bytes)],
            None,
            &ImportOptions::default(),
            None,
            None,
            None
        )
        .unwrap_err()
    );
    assert!(err.contains("wespr-wind-02.usd") && err.contains("only cfclient CSV log blocks"), "{err}");
}

/// A cflib script's CSV with its own column names: milliseconds in `time_ms`, metres in
/// `pos_*`, read through a column mapping; the same file without one is refused with the fix.
#[test]
fn a_csv_with_its_own_header_imports_through_a_column_mapping() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("own-header.csv");
    std::fs::write(&path, "time_ms,pos_x,pos_y,pos_z,vbat\n120010,0.5,-1.25,0.75,4.1\n120020,0.625,-1.25,0.8,\n120030,0.75,-1.5,0.8,4.0\n").unwrap();
    let options = ImportOptions { columns: Some("t=time_ms,x=pos_x,y=pos_y,z=pos_z".parse().unwrap()), ..ImportOptions::default() };
    let imported = import_file(&path, None, &options).unwrap();
    let f = &imported.flight;
    assert_eq!(f.pose.iter().map(|p| p.t).collect::<Vec<_>>(), vec![0.0, 0.01, 0.02], "time_ms is milliseconds");
    assert_eq!(
        f.pose.iter().map(|p| p.position).collect::<Vec<_>>(),
        vec![Vector3::new(0.5, -1.25, 0.75), Vector3::new(0.625, -1.25, 0.8), Vector3::new(0.75, -1.5, 0.8)]
    );
    assert!(f.pose.iter().all(|p| p.orientation == UnitQuaternion::identity()));
    assert_eq!(f.extra, vec![("vbat".to_string(), vec![(0.0, 4.1), (0.02, 4.0)])]);
    assert!(matches!(&f.meta.source, Source::Imported { file, format, .. } if file == "own-header.csv" && format == "cfclient_csv"));
    let notes = imported.notes.join("\n");
    assert!(notes.contains("columns read as t = time_ms (ms), x = pos_x (m), y = pos_y (m), z = pos_z (m)"), "{notes}");
    assert!(notes.contains("at time_ms 120010 ms"), "{notes}");

    // Seconds and millimetres, stated or implied; the pure importer reads the same.
    let text = "Time,PX_mm,py,pz,roll,pitch,yaw\n3.5,1000,2000,500,0,0,90\n3.75,1100,2000,500,0,0,90\n";
    let mapping: wespr::logs::Columns = "t=time,x=px_mm,y=py:mm,z=pz:MM,yaw=yaw,roll=roll,pitch=pitch".parse().unwrap();
    let options = ImportOptions { columns: Some(mapping), ..ImportOptions::default() };
    let f = wespr::logs::import_bytes(text.as_bytes(), "s.csv", Format::CfclientCsv, &options).unwrap().flight;
    assert_eq!(
        f.pose.iter().map(|p| (p.t, p.position)).collect::<Vec<_>>(),
        vec![(0.0, Vector3::new(1.0, 2.0, 0.5)), (0.25, Vector3::new(1.1, 2.0, 0.5))]
    );
    let yaw90 = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
    assert!(f.pose[1].orientation.angle_to(&yaw90) < 1e-12);

    // No mapping: time_ms is a time column, but no column is a variable wespr reads.
    let msg = import_file(&path, None, &ImportOptions::default()).unwrap_err().to_string();
    assert!(msg.contains("own-header.csv: line 1, column 1: no column is a variable wespr reads"), "{msg}");
    assert!(msg.contains("--columns x=…,y=…,z=…,t=…") && msg.contains("its header: time_ms, pos_x, pos_y, pos_z, vbat"), "{msg}");
    // Without a time column nothing claims the file, and the error says how to read it.
    let stamped = dir.path().join("stamped.csv");
    std::fs::write(
        &stamped,
        "stamp,pos_x
0,1
",
    )
    .unwrap();
    let msg = import_file(&stamped, None, &ImportOptions::default()).unwrap_err().to_string();
    assert!(
        msg.contains("stamped.csv: cannot tell the log format") && msg.contains("--columns x=…") && msg.ends_with("its header: stamp, pos_x"),
        "{msg}"
    );
    let msg = import_file(&stamped, Some(Format::CfclientCsv), &ImportOptions::default()).unwrap_err().to_string();
    assert!(msg.contains("line 1, column 1: no time column") && msg.ends_with("its header: stamp, pos_x"), "{msg}");
}

/// A cflib script writing its callback's `timestamp` and the variables' names, some in their
/// own case: recognised without a mapping, in milliseconds.
#[test]
fn a_lowercase_cflib_log_needs_no_mapping() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cflib.csv");
    std::fs::write(&path, "timestamp,stateestimate.x,stateEstimate.Y,stateEstimate.z\n5000,0.1,0.2,0.3\n5010,0.2,0.2,0.3\n").unwrap();
    let imported = import_file(&path, None, &ImportOptions::default()).unwrap();
    assert_eq!(imported.flight.pose.iter().map(|p| (p.t, p.position.x)).collect::<Vec<_>>(), vec![(0.0, 0.1), (0.01, 0.2)]);
    assert!(imported.notes.iter().any(|n| n == "columns read as t = timestamp (ms)"), "{:?}", imported.notes);
}

#[test]
fn a_column_mapping_naming_a_missing_column_is_refused_with_the_header() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.csv");
    std::fs::write(&path, "time_ms,pos_x,pos_y,pos_z\n0,1,2,3\n").unwrap();
    let options = ImportOptions { columns: Some("t=time_ms,x=pos_x,y=pos_y,z=position_z".parse().unwrap()), ..ImportOptions::default() };
    let err = import_file(&path, None, &options).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("run.csv: line 1: no column \"position_z\" for z") && msg.ends_with("the header has time_ms, pos_x, pos_y, pos_z"), "{msg}");
    let csv = err.downcast_ref::<ImportError>().unwrap().error.downcast_ref::<wespr::logs::CsvError>();
    assert!(matches!(csv, Some(wespr::logs::CsvError::MissingColumn { column, .. }) if column == "position_z"), "{csv:?}");
}

/// `[replay] columns` has `--columns`' syntax and reaches the import options; a bad one is
/// refused when the pipeline is read.
#[test]
fn replay_columns_reach_the_import_options() {
    use wespr::logs::replay::ReplayDoc;
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("wespr-wind-00.csv"), "time_ms,pos_x,pos_y,pos_z\n0,1,2,3\n").unwrap();
    let doc: ReplayDoc = toml::from_str("logs = \"*.csv\"\ncolumns = \"t=time_ms,x=pos_x,y=pos_y,z=pos_z\"\n").unwrap();
    let source = doc.resolve(dir.path()).unwrap();
    assert_eq!(source.options.columns.as_ref().map(ToString::to_string).as_deref(), Some("t=time_ms:ms,x=pos_x:m,y=pos_y:m,z=pos_z:m"));
    let (path, _) = &source.files[0];
    assert_eq!(import_file(path, source.format, &source.options).unwrap().flight.pose[0].position, Vector3::new(1.0, 2.0, 3.0));
    let err = toml::from_str::<ReplayDoc>("logs = \"*.csv\"\ncolumns = \"t=stamp,x=a,y=b,z=c\"\n").unwrap_err().to_string();
    assert!(err.contains("t=stamp:ms") && err.contains("line 2"), "{err}");
}

/// `wespr import FILE --columns …` end to end, and the syntax it expects when the value is bad.
#[test]
fn wespr_import_takes_columns_and_refuses_a_bad_mapping() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("base-wind-01.csv");
    std::fs::write(&path, "t_us,x_mm,y_mm,z_mm\n1000000,100,200,300\n1020000,150,200,300\n").unwrap();
    let wespr = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_wespr"))
            .arg("--store")
            .arg(dir.path().join("store"))
            .args(args)
            .env_remove("WESPR_LOG")
            .output()
            .unwrap();
        (out.status.success(), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
    };
    let out_dir = dir.path().join("out");
    let file = path.to_str().unwrap();
    let (ok, stdout, stderr) = wespr(&["import", file, "--columns", "t=t_us,x=x_mm,y=y_mm,z=z_mm", "--out", out_dir.to_str().unwrap()]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("(2 poses") && stdout.contains("note: columns read as t = t_us (us), x = x_mm (mm)"), "{stdout}");
    use wespr::artifact::Artifact;
    let (flight, _) = FlightLog::read(&out_dir.join("base-wind-01.flight.mcap")).unwrap();
    assert_eq!(
        flight.pose.iter().map(|p| (p.t, p.position)).collect::<Vec<_>>(),
        vec![(0.0, Vector3::new(0.1, 0.2, 0.3)), (0.02, Vector3::new(0.15, 0.2, 0.3))]
    );
    assert_eq!(flight.meta.trial, Some(1));
    for (bad, expected) in
        [("x_mm", "QUANTITY=COLUMN[:UNIT]"), ("t=t_us,x=x_mm", "x, y, z are mapped together"), ("t=t_us:h", "expected s or ms or us")]
    {
        let (ok, _, stderr) = wespr(&["import", file, "--columns", bad]);
        assert!(!ok && stderr.contains("--columns") && stderr.contains(expected), "{bad}: {stderr}");
    }
    let (ok, help, _) = wespr(&["import", "--help"]);
    assert!(ok && help.contains("--columns <QUANTITY=COLUMN[:UNIT],…>") && help.contains("t=time_ms,x=pos_x"), "{help}");
}
