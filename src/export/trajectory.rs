//! A planned path as the trajectory a Crazyflie's high-level commander flies (crazyflie-firmware
//! documentation, "Trajectory formats"): pieces of degree-7 polynomials in x, y, z and yaw over
//! local time, stored raw (`poly4d`: 132 bytes a piece) or compressed (Bézier control points in
//! millimetres), or as the Crazyswarm2 / `uav_trajectory` CSV of the same pieces.
//!
//! The path's curve is a clamped quintic B-spline, one Bézier segment per span, so every span
//! is one piece and nothing is approximated: the raw pieces are the curve to f32 precision, and
//! the compressed ones to their millimetre control points (a Bézier curve stays within the
//! largest error of its control points: 2 mm). Quantised control points do not keep the curve's
//! velocity and acceleration continuous where pieces join, so the points around each join are
//! chosen together ([`millimetre_points`]), and [`accuracy`] measures both the error over every
//! piece and the steps at the joins, which the high-level commander meets at whatever phase the
//! trajectory started.
//!
//! A compressed trajectory ends at a piece header whose duration is zero: the firmware's decoder
//! (`pptraj_compressed.c`, `parse_header_of_current_piece`) walks headers until it finds one, so
//! a stream without it runs on into whatever the trajectory memory held before.

use nalgebra::{Point2, Vector3};

use crate::plan::PlannedPath;

/// Coefficients a piece stores per axis (degree 7).
pub const COEFFICIENTS: usize = 8;
/// Bytes of one raw piece: 4 × 8 f32 coefficients and the f32 duration.
pub const POLY4D_BYTES: usize = 4 * COEFFICIENTS * 4 + 4;
/// The trajectory memory's default size (crazyflie-firmware, "Trajectory formats").
pub const MEMORY_BYTES: usize = 4096;
/// Bytes of the compressed format's start point: x, y, z (mm) and yaw (0.1°), i16 each.
const COMPRESSED_START_BYTES: usize = 8;
/// The compressed format's degree-7 Bézier: its header's `11` code and the control points stored.
const FULL_BEZIER: u8 = 0b11;
const STORED_POINTS: usize = 7;
/// The compressed format's end: a header with zero duration. Its type byte is 0 (every
/// coordinate constant) so the firmware reads no control points after it and holds the last
/// point (cflib writes the same bytes for `CompressedSegment(0, [], [], [], [])`).
pub const COMPRESSED_END: [u8; 3] = [0, 0, 0];
/// Samples per piece in [`accuracy`], both ends included: the error inside a piece is a
/// polynomial of degree 7 at most, with at most 6 extremes between its ends, and the ends
/// (the joins) are sampled exactly. On env2's compressed paths 64 intervals give the largest
/// errors within 0.16 % of 4096 intervals'.
const SAMPLES_PER_PIECE: usize = 64;
/// The acceleration step at a join above which an export warns: 0.1 g. The Lee and Mellinger
/// controllers command the thrust along m·(a_ref + g ẑ) (Lee et al. 2010; Mellinger & Kumar
/// 2011), so a step of Δa in the reference steps the commanded tilt by atan(Δa/g): 5.7° at this
/// limit, within a control period, where the format's design intends a continuous
/// acceleration (crazyflie-firmware, "Trajectory formats": its Bézier pieces are meant to be C2).
pub const ACCELERATION_STEP_LIMIT: f64 = 0.1 * crate::crazyflie::GRAVITY;

/// One piece: polynomials in local time τ ∈ [0, duration] (seconds), coefficient k of τ^k; x, y,
/// z in metres, yaw in radians.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    pub duration: f64,
    pub x: [f64; COEFFICIENTS],
    pub y: [f64; COEFFICIENTS],
    pub z: [f64; COEFFICIENTS],
    pub yaw: [f64; COEFFICIENTS],
}

impl Piece {
    /// The piece as the firmware holds it: every value rounded to f32.
    pub fn as_f32(&self) -> Piece {
        let round = |c: &[f64; COEFFICIENTS]| c.map(|v| f64::from(v as f32));
        Piece { duration: f64::from(self.duration as f32), x: round(&self.x), y: round(&self.y), z: round(&self.z), yaw: round(&self.yaw) }
    }

    /// The `order`-th time derivative of (x, y, z) at local time τ.
    pub fn derivative(&self, order: usize, tau: f64) -> Vector3<f64> {
        let eval = |c: &[f64; COEFFICIENTS]| {
            (order..COEFFICIENTS).rev().fold(0.0, |acc, k| acc * tau + c[k] * ((k - order + 1)..=k).map(|j| j as f64).product::<f64>())
        };
        Vector3::new(eval(&self.x), eval(&self.y), eval(&self.z))
    }
}

#[derive(Debug, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    #[error(
        "the path has {pieces} pieces, {bytes} bytes as poly4d; the trajectory memory holds {MEMORY_BYTES} bytes ({} pieces). \
         Use --format compressed ({compressed} bytes for this path), or fewer control points ([plan] control_spacing_m larger)",
        MEMORY_BYTES / POLY4D_BYTES
    )]
    TooManyPieces { pieces: usize, bytes: usize, compressed: usize },
    #[error(
        "the compressed path needs {bytes} bytes; the trajectory memory holds {MEMORY_BYTES}: use fewer control points ([plan] control_spacing_m larger)"
    )]
    CompressedTooLarge { bytes: usize },
    #[error("{what} = {value} does not fit the compressed format's 16-bit field ({limit})")]
    OutOfRange { what: String, value: f64, limit: &'static str },
    #[error("compressed trajectory: {0}")]
    Malformed(String),
}

/// Power-basis coefficients of a Bézier curve on s ∈ [0, 1] with `control` points, re-scaled to
/// local time τ = s·duration: a_j = C(n, j) Σ_i (−1)^{j−i} C(j, i) b_i, then a_j / duration^j.
fn power_basis(control: &[f64], duration: f64) -> [f64; COEFFICIENTS] {
    let n = control.len() - 1;
    let mut out = [0.0; COEFFICIENTS];
    for (j, c) in out.iter_mut().enumerate().take(n + 1) {
        let sum: f64 = (0..=j).map(|i| if (j - i) % 2 == 0 { 1.0 } else { -1.0 } * binomial(j, i) * control[i]).sum();
        *c = binomial(n, j) * sum / duration.powi(j as i32);
    }
    out
}

fn binomial(n: usize, k: usize) -> f64 {
    (1..=k).map(|i| (n + 1 - i) as f64 / i as f64).product()
}

/// The same Bézier curve one degree higher.
fn elevate(control: &[Point2<f64>]) -> Vec<Point2<f64>> {
    let n = control.len();
    (0..=n)
        .map(|i| {
            let a = i as f64 / n as f64;
            match i {
                0 => control[0],
                i if i == n => control[n - 1],
                i => Point2::from(control[i - 1].coords * a + control[i].coords * (1.0 - a)),
            }
        })
        .collect()
}

/// The path's spans as degree-7 Bézier control points (elevated from its quintic), with their
/// durations.
fn bezier7(path: &PlannedPath) -> Vec<(f64, Vec<Point2<f64>>)> {
    path.spline
        .bezier_segments()
        .iter()
        .zip(path.spline.durations())
        .map(|(b, dt)| {
            let mut control = b.to_vec();
            debug_assert!(control.len() <= COEFFICIENTS, "the firmware's pieces are degree 7 at most");
            while control.len() < COEFFICIENTS {
                control = elevate(&control);
            }
            (dt, control)
        })
        .collect()
}

/// The path as pieces at altitude `z` (the scene's h_min), yaw 0.
pub fn pieces(path: &PlannedPath, z: f64) -> Vec<Piece> {
    path.spline
        .bezier_segments()
        .iter()
        .zip(path.spline.durations())
        .map(|(b, dt)| {
            let axis = |f: fn(&Point2<f64>) -> f64| power_basis(&b.iter().map(f).collect::<Vec<_>>(), dt);
            let mut constant = [0.0; COEFFICIENTS];
            constant[0] = z;
            Piece { duration: dt, x: axis(|p| p.x), y: axis(|p| p.y), z: constant, yaw: [0.0; COEFFICIENTS] }
        })
        .collect()
}

/// The raw trajectory memory image: per piece x⁰…x⁷, y⁰…y⁷, z⁰…z⁷, yaw⁰…yaw⁷ and the duration,
/// little-endian f32. Refused when it would not fit the memory.
pub fn poly4d(pieces: &[Piece], compressed_bytes: usize) -> Result<Vec<u8>, TrajectoryError> {
    let bytes = pieces.len() * POLY4D_BYTES;
    if bytes > MEMORY_BYTES {
        return Err(TrajectoryError::TooManyPieces { pieces: pieces.len(), bytes, compressed: compressed_bytes });
    }
    let mut out = Vec::with_capacity(bytes);
    for p in pieces {
        for v in p.x.iter().chain(&p.y).chain(&p.z).chain(&p.yaw).chain(std::iter::once(&p.duration)) {
            out.extend_from_slice(&(*v as f32).to_le_bytes());
        }
    }
    Ok(out)
}

/// The Crazyswarm2 / `uav_trajectory` CSV: a header, then one row per piece (f32 values, as the
/// firmware holds them, each printed so that it parses back to the same f32).
pub fn csv(pieces: &[Piece]) -> String {
    let axes = ["x", "y", "z", "yaw"];
    let header: Vec<String> =
        std::iter::once("Duration".to_owned()).chain(axes.iter().flat_map(|a| (0..COEFFICIENTS).map(move |k| format!("{a}^{k}")))).collect();
    let mut out = header.join(",") + "\n";
    for p in pieces {
        let values: Vec<String> =
            std::iter::once(&p.duration).chain(&p.x).chain(&p.y).chain(&p.z).chain(&p.yaw).map(|v| format!("{}", *v as f32)).collect();
        out += &values.join(",");
        out += "\n";
    }
    out
}

fn millimetres(what: impl Fn() -> String, metres: f64) -> Result<i16, TrajectoryError> {
    quantise(what, metres * 1000.0, "±32.767 m in mm")
}

fn quantise(what: impl Fn() -> String, value: f64, limit: &'static str) -> Result<i16, TrajectoryError> {
    let q = value.round();
    if q.is_finite() && (f64::from(i16::MIN)..=f64::from(i16::MAX)).contains(&q) {
        Ok(q as i16)
    } else {
        Err(TrajectoryError::OutOfRange { what: what(), value, limit })
    }
}

/// The compressed trajectory at altitude `z`, yaw 0: the start point, then per span a 3-byte
/// header (x and y as degree-7 Bézier curves, z and yaw constant; duration in ms) and the x and y
/// control points after the first, in mm ([`millimetre_points`]), then [`COMPRESSED_END`].
/// Durations are such that each piece ends at its span's end time rounded to the millisecond, so
/// the timing never drifts by more than half a millisecond.
pub fn compressed(path: &PlannedPath, z: f64) -> Result<Vec<u8>, TrajectoryError> {
    compressed_with(path, z, millimetre_points)
}

/// One coordinate's degree-7 Bézier control points on one piece.
type Control = [f64; COEFFICIENTS];

/// [`compressed`] with `points` choosing each coordinate's millimetre control points (exact
/// points in mm per piece, durations in s).
fn compressed_with(path: &PlannedPath, z: f64, points: fn(&[Control], &[f64]) -> Vec<Control>) -> Result<Vec<u8>, TrajectoryError> {
    let spans = bezier7(path);
    let start = spans.first().map_or(Point2::origin(), |(_, c)| c[0]);
    let mut out = Vec::with_capacity(COMPRESSED_START_BYTES + spans.len() * (3 + 2 * 2 * STORED_POINTS) + COMPRESSED_END.len());
    for (what, v) in [("start x", start.x), ("start y", start.y), ("altitude", z)] {
        out.extend_from_slice(&millimetres(|| what.into(), v)?.to_le_bytes());
    }
    out.extend_from_slice(&0i16.to_le_bytes());
    let (mut end, mut end_ms, mut durations_ms) = (0.0, 0.0, Vec::with_capacity(spans.len()));
    for (k, (dt, _)) in spans.iter().enumerate() {
        end += dt;
        let ms = (end * 1000.0).round() - end_ms;
        end_ms += ms;
        if !(1.0..=f64::from(i16::MAX)).contains(&ms) {
            return Err(TrajectoryError::OutOfRange { what: format!("span {k}'s duration (ms)"), value: ms, limit: "1 to 32767 ms" });
        }
        durations_ms.push(ms as u16);
    }
    let durations: Vec<f64> = durations_ms.iter().map(|&ms| f64::from(ms) / 1000.0).collect();
    let axis = |pick: fn(&Point2<f64>) -> f64| {
        let exact: Vec<Control> = spans.iter().map(|(_, c)| std::array::from_fn(|i| pick(&c[i]) * 1000.0)).collect();
        points(&exact, &durations)
    };
    let points = [axis(|p| p.x), axis(|p| p.y)];
    for (k, ms) in durations_ms.into_iter().enumerate() {
        out.push(FULL_BEZIER | (FULL_BEZIER << 2));
        out.extend_from_slice(&ms.to_le_bytes());
        for (name, axis) in ["x", "y"].iter().zip(&points) {
            for (i, &mm) in axis[k].iter().enumerate().skip(1) {
                out.extend_from_slice(&quantise(|| format!("span {k}'s {name} control point {i}"), mm, "±32.767 m in mm")?.to_le_bytes());
            }
        }
    }
    out.extend_from_slice(&COMPRESSED_END);
    if out.len() > MEMORY_BYTES {
        return Err(TrajectoryError::CompressedTooLarge { bytes: out.len() });
    }
    Ok(out)
}

/// One coordinate's degree-7 control points in whole millimetres, per piece (`exact` in mm,
/// `durations` in s as stored). Rounding each point to the nearest millimetre leaves steps in
/// velocity and acceleration where pieces join (v = 7(b1 − b0)/T, a = 42(b2 − 2b1 + b0)/T² at
/// a piece's start, likewise at its end), up to 3.7 m/s² on env2's pieces of 0.1–0.3 s. So at
/// every join the join point (within 1 mm of the curve's) and the two points either side of it
/// (within 2 mm) are chosen together to minimise Δa² + (k_d Δv)²: the step that the Lee and
/// Mellinger controllers command, their thrust being m·(a_ref + k_p e_p + k_d e_v + g), with
/// the firmware's k_d = 4 s⁻¹ (`controller_lee.c`). The other points are rounded. Joins are
/// independent: a piece's first three points meet the join before it, its last three the one
/// after. Ties go to the first candidate in a fixed order, so the choice is deterministic.
fn millimetre_points(exact: &[Control], durations: &[f64]) -> Vec<Control> {
    let kd = crate::flight::controller::LeeGains::default().kd.x;
    let mut out: Vec<Control> = exact.iter().map(|b| b.map(f64::round)).collect();
    for k in 1..out.len() {
        out[k][0] = out[k - 1][7];
    }
    let near = |v: f64, reach: f64| ((v.floor() - (reach - 1.0)) as i64..=(v.ceil() + (reach - 1.0)) as i64).map(|q| q as f64);
    for k in 0..exact.len().saturating_sub(1) {
        let (left, right, t, u) = (&exact[k], &exact[k + 1], durations[k], durations[k + 1]);
        let mut best = (f64::INFINITY, [0.0; 5]);
        for join in near(left[7], 1.0) {
            for b5 in near(left[5], 2.0) {
                for b6 in near(left[6], 2.0) {
                    for b1 in near(right[1], 2.0) {
                        for b2 in near(right[2], 2.0) {
                            let dv = 7.0 * ((b1 - join) / u - (join - b6) / t);
                            let da = 42.0 * ((b2 - 2.0 * b1 + join) / (u * u) - (join - 2.0 * b6 + b5) / (t * t));
                            let cost = da * da + (kd * dv).powi(2);
                            if cost < best.0 {
                                best = (cost, [b5, b6, join, b1, b2]);
                            }
                        }
                    }
                }
            }
        }
        let [b5, b6, join, b1, b2] = best.1;
        (out[k][5], out[k][6], out[k][7]) = (b5, b6, join);
        (out[k + 1][0], out[k + 1][1], out[k + 1][2]) = (join, b1, b2);
    }
    out
}

/// Reads a compressed trajectory back into pieces, as the firmware expands it: each coordinate's
/// Bézier curve (0: constant, 1: linear, 2: cubic, 3: degree 7) starting where the last ended,
/// up to the first header with zero duration. What follows that header is not read (in the
/// trajectory memory it is whatever an earlier upload left); a stream that ends without one is
/// refused, since the firmware would fly on into those leftovers.
pub fn decode_compressed(bytes: &[u8]) -> Result<Vec<Piece>, TrajectoryError> {
    let mut at = 0;
    let mut next = |n: usize| -> Result<&[u8], TrajectoryError> {
        let chunk =
            bytes.get(at..at + n).ok_or_else(|| TrajectoryError::Malformed(format!("ends inside a record at byte {at} of {}", bytes.len())))?;
        at += n;
        Ok(chunk)
    };
    let i16_at = |b: &[u8]| f64::from(i16::from_le_bytes([b[0], b[1]]));
    let start = next(COMPRESSED_START_BYTES)?;
    let mut last =
        [i16_at(&start[0..]) / 1000.0, i16_at(&start[2..]) / 1000.0, i16_at(&start[4..]) / 1000.0, (i16_at(&start[6..]) / 10.0).to_radians()];
    let mut pieces = Vec::new();
    loop {
        let header = next(3).map_err(|_| {
            TrajectoryError::Malformed(format!(
                "no end marker (a piece header with zero duration) after piece {}: the firmware would run on into whatever the memory holds; export it again",
                pieces.len()
            ))
        })?;
        let (types, duration) = (header[0], f64::from(u16::from_le_bytes([header[1], header[2]])) / 1000.0);
        if duration == 0.0 {
            return Ok(pieces);
        }
        let mut axes = [[0.0; COEFFICIENTS]; 4];
        for (axis, coefficients) in axes.iter_mut().enumerate() {
            let stored = [0, 1, 3, STORED_POINTS][usize::from((types >> (2 * axis)) & 0b11)];
            let scale = if axis == 3 { |v: f64| (v / 10.0).to_radians() } else { |v: f64| v / 1000.0 };
            let mut control = vec![last[axis]];
            for _ in 0..stored {
                control.push(scale(i16_at(next(2)?)));
            }
            *coefficients = power_basis(&control, duration);
            last[axis] = *control.last().expect("at least the start");
        }
        let [x, y, z, yaw] = axes;
        pieces.push(Piece { duration, x, y, z, yaw });
    }
}

/// How the pieces are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    Poly4d,
    Compressed,
    Csv,
}

impl Format {
    pub const ALL: [Format; 3] = [Format::Poly4d, Format::Compressed, Format::Csv];

    /// Its name, and its files' extension.
    pub fn name(self) -> &'static str {
        match self {
            Format::Poly4d => "poly4d",
            Format::Compressed => "compressed",
            Format::Csv => "csv",
        }
    }

    pub fn parse(name: &str) -> Option<Format> {
        Format::ALL.into_iter().find(|f| f.name() == name)
    }
}

/// The cflib script and the uSD-deck config written beside every exported trajectory.
pub const FLY_SCRIPT: (&str, &str) = ("fly_trajectory.py", include_str!("assets/fly_trajectory.py"));
pub const USD_CONFIG: (&str, &str) = ("config.txt", include_str!("assets/usd_config.txt"));

/// One planner's exported trajectory: its files and how far what the Crazyflie flies is from
/// the planned path.
#[derive(Debug, Clone)]
pub struct Exported {
    /// `<planner>.<format>` and `<planner>.json` (what was written, for the script and a reader).
    pub files: Vec<(String, Vec<u8>)>,
    pub pieces: usize,
    pub bytes: usize,
    /// The pieces as stored against the planned curve.
    pub accuracy: Accuracy,
    /// What the user should know before flying it (also in the JSON).
    pub warnings: Vec<String>,
}

/// `path` at altitude `z` in `format`, with its manifest; `plan` names the plan it came from.
pub fn export(path: &PlannedPath, z: f64, format: Format, plan: &str) -> Result<Exported, TrajectoryError> {
    let raw = pieces(path, z);
    let packed = compressed(path, z)?;
    // What the Crazyflie will fly: the f32 pieces, or the compressed ones as it expands them.
    let stored = || raw.iter().map(Piece::as_f32).collect::<Vec<_>>();
    let (bytes, flown) = match format {
        Format::Poly4d => (poly4d(&raw, packed.len())?, stored()),
        Format::Compressed => (packed.clone(), decode_compressed(&packed)?),
        Format::Csv => (csv(&raw).into_bytes(), stored()),
    };
    let accuracy = accuracy(&flown, &raw);
    let warnings: Vec<String> = join_warning(&accuracy, &flown).into_iter().collect();
    let [p, v, a] = accuracy.max_error;
    let planner = path.planner.name();
    let file = format!("{planner}.{}", format.name());
    let start = path.samples.first().map_or([0.0; 2], |s| [s.position.x, s.position.y]);
    let manifest = serde_json::json!({
        "format": format.name(),
        "file": file,
        "pieces": raw.len(),
        "bytes": bytes.len(),
        "duration_s": path.summary.duration_s,
        "start": [start[0], start[1], z],
        "altitude_m": z,
        "planner": planner,
        "plan": plan,
        "max_error": {
            "sampling": format!("{SAMPLES_PER_PIECE} intervals per piece, both ends of every piece, against the planned curve"),
            "position_m": p, "velocity_mps": v, "acceleration_mps2": a,
        },
        "join_step": {"velocity_mps": accuracy.join_step[0], "acceleration_mps2": accuracy.join_step[1]},
        "warnings": warnings,
    });
    let manifest = serde_json::to_string_pretty(&manifest).expect("a JSON value serialises") + "\n";
    let size = bytes.len();
    Ok(Exported {
        files: vec![(file, bytes), (format!("{planner}.json"), manifest.into_bytes())],
        pieces: raw.len(),
        bytes: size,
        accuracy,
        warnings,
    })
}

/// The warning for `flown`'s pieces when their acceleration steps exceed
/// [`ACCELERATION_STEP_LIMIT`], with the fixes that apply to them.
fn join_warning(accuracy: &Accuracy, flown: &[Piece]) -> Option<String> {
    let step = accuracy.join_step[1];
    if step <= ACCELERATION_STEP_LIMIT {
        return None;
    }
    let raw_bytes = flown.len() * POLY4D_BYTES;
    let fix = if raw_bytes <= MEMORY_BYTES {
        format!("use --format poly4d (it fits: {raw_bytes} bytes), or a longer [plan] control_spacing_m")
    } else {
        format!("use a longer [plan] control_spacing_m (fewer, longer pieces; {} pieces are too many for poly4d)", flown.len())
    };
    // An acceleration is 42 second differences of control points over T², so a millimetre
    // costs most on the shortest piece.
    let shortest = flown.iter().map(|p| p.duration).fold(f64::INFINITY, f64::min);
    Some(format!(
        "the acceleration steps by up to {step:.2} m/s² where pieces join (limit {ACCELERATION_STEP_LIMIT:.2} m/s², 0.1 g: a {:.1}° step of the \
         commanded tilt), from the millimetre control points of short pieces (the shortest lasts {:.0} ms): {fix}",
        (step / crate::crazyflie::GRAVITY).atan().to_degrees(),
        shortest * 1000.0,
    ))
}

/// Where piece and local time a trajectory time falls (the last piece holds past its end).
fn locate(pieces: &[Piece], t: f64) -> Option<(&Piece, f64)> {
    let mut start = 0.0;
    for (k, p) in pieces.iter().enumerate() {
        if t < start + p.duration || k + 1 == pieces.len() {
            return Some((p, (t - start).clamp(0.0, p.duration)));
        }
        start += p.duration;
    }
    None
}

/// How far a trajectory's pieces are from the curve they stand for (horizontal; z and yaw are
/// constant).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accuracy {
    /// Largest position (m), velocity (m/s) and acceleration (m/s²) error over
    /// [`SAMPLES_PER_PIECE`] intervals of every piece, both of its ends included, each compared
    /// with the curve at the same trajectory time.
    pub max_error: [f64; 3],
    /// Largest jump in velocity (m/s) and acceleration (m/s²) from one piece's end to the
    /// next one's start.
    pub join_step: [f64; 2],
}

/// `flown` against `truth` (the exact pieces of the planned curve), over the whole of `flown`.
pub fn accuracy(flown: &[Piece], truth: &[Piece]) -> Accuracy {
    let mut out = Accuracy { max_error: [0.0; 3], join_step: [0.0; 2] };
    let mut start = 0.0;
    for (k, piece) in flown.iter().enumerate() {
        for i in 0..=SAMPLES_PER_PIECE {
            let tau = piece.duration * i as f64 / SAMPLES_PER_PIECE as f64;
            let Some((exact, tau_exact)) = locate(truth, start + tau) else { continue };
            for (order, worst) in out.max_error.iter_mut().enumerate() {
                *worst = worst.max((piece.derivative(order, tau) - exact.derivative(order, tau_exact)).xy().norm());
            }
        }
        if let Some(next) = flown.get(k + 1) {
            for (order, worst) in [1, 2].into_iter().zip(&mut out.join_step) {
                *worst = worst.max((next.derivative(order, 0.0) - piece.derivative(order, piece.duration)).xy().norm());
            }
        }
        start += piece.duration;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// x(τ) = 1 + 2τ + 3τ²: the Bézier points of that quadratic on [0, 2] give its coefficients,
    /// and elevation leaves the curve unchanged.
    #[test]
    fn bezier_to_power_basis_by_hand() {
        // On s ∈ [0, 1], τ = 2s: x = 1 + 4s + 12s²; Bernstein points b0 = 1, b1 = 3, b2 = 17.
        let c = power_basis(&[1.0, 3.0, 17.0], 2.0);
        assert!((c[0] - 1.0).abs() < 1e-12 && (c[1] - 2.0).abs() < 1e-12 && (c[2] - 3.0).abs() < 1e-12, "{c:?}");
        let control: Vec<Point2<f64>> = [1.0, 3.0, 17.0].iter().map(|&v| Point2::new(v, -v)).collect();
        let up = elevate(&elevate(&control));
        let c4 = power_basis(&up.iter().map(|p| p.x).collect::<Vec<_>>(), 2.0);
        assert!(c4.iter().zip(&c).all(|(a, b)| (a - b).abs() < 1e-12), "{c4:?}");
        let p = Piece { duration: 2.0, x: c, y: [0.0; 8], z: [0.0; 8], yaw: [0.0; 8] };
        // x(1) = 6, x'(1) = 8, x''(1) = 6.
        assert_eq!([p.derivative(0, 1.0).x, p.derivative(1, 1.0).x, p.derivative(2, 1.0).x], [6.0, 8.0, 6.0]);
    }

    /// Largest distance between pieces and the path's own 100 Hz samples in position, velocity
    /// and acceleration: the planner's record of its curve, independent of the pieces.
    fn against_samples(pieces: &[Piece], path: &PlannedPath) -> [f64; 3] {
        let mut worst = [0.0f64; 3];
        for s in &path.samples {
            let Some((piece, tau)) = locate(pieces, s.t) else { continue };
            let truth = [s.position.coords, s.velocity, s.acceleration];
            for (order, w) in worst.iter_mut().enumerate() {
                *w = w.max((piece.derivative(order, tau).xy() - truth[order]).norm());
            }
        }
        worst
    }

    /// The trajectory's duration (ms) and the control points' final x, y (mm), walked as the
    /// format's documentation lays it out (crazyflie-firmware, "Trajectory formats"): an 8-byte
    /// start, then 3-byte headers (2 type bits per coordinate, x lowest: 0, 1, 3 or 7 stored
    /// points; a little-endian duration) each followed by its points, up to the header whose
    /// duration is zero (`pptraj_compressed.c` ends there). Written apart from the decoder.
    fn walk_as_documented(bytes: &[u8]) -> Option<(u32, [i16; 2])> {
        let word = |at: usize| Some(i16::from_le_bytes([*bytes.get(at)?, *bytes.get(at + 1)?]));
        let (mut at, mut total) = (8, 0u32);
        let mut last = [word(0)?, word(2)?];
        loop {
            let (types, ms) = (*bytes.get(at)?, u16::from_le_bytes([*bytes.get(at + 1)?, *bytes.get(at + 2)?]));
            at += 3;
            if ms == 0 {
                return Some((total, last));
            }
            total += u32::from(ms);
            for axis in 0..4 {
                let stored = [0, 1, 3, 7][usize::from(types >> (2 * axis) & 3)];
                if axis < 2 && stored > 0 {
                    last[axis] = word(at + 2 * (stored - 1))?;
                }
                at += 2 * stored;
            }
        }
    }

    /// env2's planned paths: the raw pieces reproduce the path's 100 Hz samples (position,
    /// velocity, acceleration) to rounding, the compressed ones to their millimetre quantisation
    /// and half-millisecond timing over the whole curve, and both fit the memory.
    #[test]
    fn exported_pieces_reproduce_the_planned_path() {
        let env = crate::report::sample_env();
        for path in &env.plans.paths {
            let raw = pieces(path, env.scene.h_min);
            assert_eq!(raw.len(), path.spline.knots.spans());
            let [p, v, a] = against_samples(&raw, path);
            assert!(p < 1e-9 && v < 1e-8 && a < 1e-6, "{:?}: {p:e} m, {v:e} m/s, {a:e} m/s²", path.planner);
            // As stored (f32): single-precision rounding of metre-scale values and their timing.
            let stored: Vec<Piece> = raw.iter().map(Piece::as_f32).collect();
            let [p, v, a] = accuracy(&stored, &raw).max_error;
            assert!(p < 1e-5 && v < 1e-4 && a < 1e-2, "{:?} as f32: {p:e} m, {v:e} m/s, {a:e} m/s²", path.planner);
            let packed = compressed(path, env.scene.h_min).unwrap();
            assert_eq!(packed.len(), 8 + raw.len() * (3 + 28) + 3);
            let bytes = poly4d(&raw, packed.len()).unwrap();
            assert_eq!(bytes.len(), raw.len() * POLY4D_BYTES);
            assert_eq!(&bytes[..4], &(raw[0].x[0] as f32).to_le_bytes());
            assert_eq!(&bytes[128..132], &(raw[0].duration as f32).to_le_bytes());
            let decoded = decode_compressed(&packed).unwrap();
            assert_eq!(decoded.len(), raw.len());
            // A control point within 2 mm of the curve's per axis bounds the curve (convex hull)
            // to 2√2 mm in the plane; every piece ends within half a millisecond of its span's
            // end, so the timing is off by at most that anywhere.
            let fit = accuracy(&decoded, &raw);
            let [p, _, a] = fit.max_error;
            let bound = 2e-3 * std::f64::consts::SQRT_2 + 5e-4 * path.summary.max_speed;
            assert!(p <= bound + 1e-9, "{:?}: {p:e} m, bound {bound:e} m", path.planner);
            // Both sides of a join are compared with the one curve at one time: a step is the
            // difference of two errors.
            assert!(fit.join_step[1] <= 2.0 * a + 1e-9 && fit.join_step[1] > 0.0, "{:?}: {fit:?}", path.planner);
            assert!(decoded.iter().all(|d| d.z[0] == 0.2 && d.z[1..].iter().all(|&c| c == 0.0)));
            let total_ms: f64 = decoded.iter().map(|d| d.duration * 1000.0).sum();
            assert!((total_ms - (path.spline.durations().iter().sum::<f64>() * 1000.0).round()).abs() < 1e-6, "{total_ms}");
        }
    }

    /// The end marker stops the firmware's walk wherever the upload lands: in memory just
    /// erased (0xFF), or over an earlier poly4d upload, the trajectory keeps its own duration
    /// and final point; without the marker, a stream is refused.
    #[test]
    fn a_compressed_trajectory_ends_at_its_marker_whatever_follows_it() {
        let env = crate::report::sample_env();
        let path = &env.plans.paths[0];
        let packed = compressed(path, env.scene.h_min).unwrap();
        assert_eq!(packed[packed.len() - 3..], COMPRESSED_END);
        let expected_ms = (path.spline.durations().iter().sum::<f64>() * 1000.0).round() as u32;
        let goal = path.spline.bezier_segments().last().unwrap().last().unwrap().map(|v| (v * 1000.0).round() as i16);
        let leftover_poly4d = poly4d(&pieces(path, env.scene.h_min), 0).unwrap();
        for tail in [vec![0xFF; MEMORY_BYTES - packed.len()], leftover_poly4d[packed.len()..].to_vec(), vec![]] {
            let memory = [packed.as_slice(), &tail].concat();
            assert_eq!(walk_as_documented(&memory), Some((expected_ms, [goal.x, goal.y])));
            let decoded = decode_compressed(&memory).unwrap();
            let ms: f64 = decoded.iter().map(|p| p.duration * 1000.0).sum();
            assert!((ms - f64::from(expected_ms)).abs() < 1e-6, "{ms} ms");
            let last = decoded.last().unwrap();
            let end = last.derivative(0, last.duration);
            assert!((end.x - f64::from(goal.x) / 1000.0).abs() < 1e-12 && (end.y - f64::from(goal.y) / 1000.0).abs() < 1e-12, "{end:?}");
        }
        let unterminated = &packed[..packed.len() - 3];
        let err = decode_compressed(unterminated).unwrap_err().to_string();
        assert!(err.contains("no end marker") && err.contains(&format!("after piece {}", path.spline.knots.spans())), "{err}");
    }

    /// Join steps by hand from the documented Bézier form: on a piece of duration T with
    /// control points b0…b7, v(0) = 7(b1 − b0)/T, v(T) = 7(b7 − b6)/T, a(0) = 42(b2 − 2b1 + b0)/T²,
    /// a(T) = 42(b7 − 2b6 + b5)/T².
    #[test]
    fn join_steps_match_the_bezier_derivatives_by_hand() {
        // x: piece 1 (1 s) evenly spaced 1 mm a point, piece 2 (0.5 s) 1 mm, then 2 mm steps.
        let mut bytes: Vec<u8> = [0i16, 0, 200, 0].iter().flat_map(|v| v.to_le_bytes()).collect();
        for (ms, xs) in [(1000u16, [1i16, 2, 3, 4, 5, 6, 7]), (500, [8, 10, 12, 14, 16, 18, 20])] {
            bytes.push(0b1111);
            bytes.extend(ms.to_le_bytes());
            bytes.extend(xs.iter().flat_map(|v| v.to_le_bytes()));
            bytes.extend([0u8; 14]); // y: seven points at 0
        }
        bytes.extend(COMPRESSED_END);
        let decoded = decode_compressed(&bytes).unwrap();
        // At the join: v from 7·(7 − 6) mm/1 s = 7 mm/s to 7·(8 − 7) mm/0.5 s = 14 mm/s; a from
        // 42·(7 − 12 + 5) = 0 to 42·(10 − 16 + 7) mm/0.25 s² = 168 mm/s².
        let fit = accuracy(&decoded, &decoded);
        assert!((fit.join_step[0] - 0.007).abs() < 1e-12 && (fit.join_step[1] - 0.168).abs() < 1e-12, "{fit:?}");
    }

    /// The joins' control points chosen together keep env2's compressed steps under the limit,
    /// where rounding each point alone makes them 3.6 m/s² and more: the export does not warn,
    /// and the JSON carries the figures. A step over the limit is warned of with the fixes that
    /// apply (poly4d only where it fits).
    #[test]
    fn compressed_joins_stay_under_the_step_limit_and_a_step_over_it_is_warned_of() {
        let env = crate::report::sample_env();
        for path in &env.plans.paths {
            let compressed = export(path, env.scene.h_min, Format::Compressed, "env2:plan").unwrap();
            assert!(compressed.accuracy.join_step[1] < ACCELERATION_STEP_LIMIT && compressed.warnings.is_empty(), "{:?}", compressed.accuracy);
            let json: serde_json::Value = serde_json::from_slice(&compressed.files[1].1).unwrap();
            assert_eq!(json["join_step"]["acceleration_mps2"].as_f64(), Some(compressed.accuracy.join_step[1]));
            assert_eq!(json["warnings"].as_array().map(Vec::len), Some(0));
            // Each point rounded alone, as the firmware's documentation describes the format.
            let rounded = compressed_with(path, env.scene.h_min, |exact, _| exact.iter().map(|b| b.map(f64::round)).collect()).unwrap();
            let rounded = decode_compressed(&rounded).unwrap();
            let alone = accuracy(&rounded, &pieces(path, env.scene.h_min));
            assert!(alone.join_step[1] > 10.0 * compressed.accuracy.join_step[1], "{alone:?} against {:?}", compressed.accuracy);
        }
        let piece = Piece { duration: 0.02, x: [0.0; 8], y: [0.0; 8], z: [0.0; 8], yaw: [0.0; 8] };
        let over = Accuracy { max_error: [0.0; 3], join_step: [0.0, 1.5] };
        let warning = join_warning(&over, &vec![piece.clone(); 3]).unwrap();
        assert!(
            warning.contains("1.50 m/s²") && warning.contains("lasts 20 ms") && warning.contains("--format poly4d (it fits: 396 bytes)"),
            "{warning}"
        );
        let warning = join_warning(&over, &vec![piece.clone(); 40]).unwrap();
        assert!(!warning.contains("poly4d (it fits") && warning.contains("40 pieces are too many"), "{warning}");
        assert_eq!(join_warning(&Accuracy { join_step: [0.0, 0.9], ..over }, &[piece]), None);
    }

    /// The chosen points stay within their reach of the exact ones (a join within 1 mm, its
    /// neighbours within 2 mm, the rest rounded), pieces share their joins, and no join's
    /// commanded step is larger than plain rounding's.
    #[test]
    fn millimetre_points_keep_their_reach_and_never_step_more_than_rounding() {
        let exact: Vec<[f64; COEFFICIENTS]> =
            (0..6).map(|k| std::array::from_fn(|i| 1000.0 * (0.37 * (k * 7 + i) as f64).sin() + 13.0 * (k * 7 + i) as f64)).collect();
        let durations = [0.25, 0.11, 0.4, 0.09, 0.2, 0.3];
        let chosen = millimetre_points(&exact, &durations);
        let rounded: Vec<Control> = exact.iter().map(|b| b.map(f64::round)).collect();
        let kd = crate::flight::controller::LeeGains::default().kd.x;
        let step = |q: &[Control], k: usize| {
            let (l, r, t, u) = (&q[k], &q[k + 1], durations[k], durations[k + 1]);
            let dv = 7.0 * ((r[1] - r[0]) / u - (l[7] - l[6]) / t);
            let da = 42.0 * ((r[2] - 2.0 * r[1] + r[0]) / (u * u) - (l[7] - 2.0 * l[6] + l[5]) / (t * t));
            da * da + (kd * dv).powi(2)
        };
        for (k, (q, b)) in chosen.iter().zip(&exact).enumerate() {
            for (i, (q, b)) in q.iter().zip(b).enumerate() {
                let reach = match i {
                    0 if k == 0 => 0.5,
                    7 if k == exact.len() - 1 => 0.5,
                    0 | 7 => 1.0,
                    1 | 2 | 5 | 6 => 2.0,
                    _ => 0.5,
                };
                assert!(q.fract() == 0.0 && (q - b).abs() <= reach, "piece {k} point {i}: {q} for {b}");
            }
            if k + 1 < exact.len() {
                assert_eq!(chosen[k][7], chosen[k + 1][0]);
                assert!(step(&chosen, k) <= step(&rounded, k), "join {k}");
            }
        }
    }

    /// More pieces than the memory holds: refused with the count and both ways out.
    #[test]
    fn a_path_too_long_for_the_memory_is_refused_with_the_fix() {
        let piece = Piece { duration: 0.5, x: [0.0; 8], y: [0.0; 8], z: [0.0; 8], yaw: [0.0; 8] };
        assert!(poly4d(&vec![piece.clone(); 31], 0).is_ok());
        let err = poly4d(&vec![piece; 32], 1000).unwrap_err().to_string();
        assert!(
            err.contains("32 pieces, 4224 bytes")
                && err.contains("31 pieces")
                && err.contains("--format compressed (1000 bytes")
                && err.contains("control_spacing_m"),
            "{err}"
        );
    }

    #[test]
    fn a_malformed_compressed_trajectory_is_refused_not_misread() {
        assert!(matches!(decode_compressed(&[0; 5]), Err(TrajectoryError::Malformed(_))));
        // A start and a header saying "x is degree 7" with no points after it.
        let mut bytes = vec![0u8; 8];
        bytes.extend([0b11, 100, 0]);
        assert!(matches!(decode_compressed(&bytes), Err(TrajectoryError::Malformed(m)) if m.contains("ends inside")));
        // A constant piece of 100 ms decodes to its start point.
        let mut bytes: Vec<u8> = [1000i16, 2000, 200, 0].iter().flat_map(|v| v.to_le_bytes()).collect();
        bytes.extend([0, 100, 0]);
        bytes.extend(COMPRESSED_END);
        let pieces = decode_compressed(&bytes).unwrap();
        assert_eq!(pieces.len(), 1);
        assert_eq!((pieces[0].duration, pieces[0].x[0], pieces[0].y[0], pieces[0].z[0]), (0.1, 1.0, 2.0, 0.2));
    }
}
