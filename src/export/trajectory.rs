//! A planned path as the trajectory a Crazyflie's high-level commander flies (crazyflie-firmware
//! documentation, "Trajectory formats"): pieces of degree-7 polynomials in x, y, z and yaw over
//! local time, stored raw (`poly4d`: 132 bytes a piece) or compressed (Bézier control points in
//! millimetres), or as the Crazyswarm2 / `uav_trajectory` CSV of the same pieces.
//!
//! The path's curve is a clamped quintic B-spline, one Bézier segment per span, so every span
//! is one piece and nothing is approximated: the raw pieces are the curve to f32 precision, and
//! the compressed ones to their half-millimetre quantisation (a Bézier curve stays within the
//! largest error of its control points).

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
/// control points after the first, in mm. Values are rounded to the nearest unit.
pub fn compressed(path: &PlannedPath, z: f64) -> Result<Vec<u8>, TrajectoryError> {
    let spans = bezier7(path);
    let start = spans.first().map_or(Point2::origin(), |(_, c)| c[0]);
    let mut out = Vec::with_capacity(COMPRESSED_START_BYTES + spans.len() * (3 + 2 * 2 * STORED_POINTS));
    for (what, v) in [("start x", start.x), ("start y", start.y), ("altitude", z)] {
        out.extend_from_slice(&millimetres(|| what.into(), v)?.to_le_bytes());
    }
    out.extend_from_slice(&0i16.to_le_bytes());
    for (k, (dt, control)) in spans.iter().enumerate() {
        let header = FULL_BEZIER | (FULL_BEZIER << 2);
        let ms = (dt * 1000.0).round();
        if !(1.0..=f64::from(i16::MAX)).contains(&ms) {
            return Err(TrajectoryError::OutOfRange { what: format!("span {k}'s duration (ms)"), value: dt * 1000.0, limit: "1 to 32767 ms" });
        }
        out.push(header);
        out.extend_from_slice(&(ms as u16).to_le_bytes());
        for (axis, pick) in [("x", (|p: &Point2<f64>| p.x) as fn(&Point2<f64>) -> f64), ("y", |p| p.y)] {
            for (i, p) in control.iter().enumerate().skip(1) {
                out.extend_from_slice(&millimetres(|| format!("span {k}'s {axis} control point {i}"), pick(p))?.to_le_bytes());
            }
        }
    }
    if out.len() > MEMORY_BYTES {
        return Err(TrajectoryError::CompressedTooLarge { bytes: out.len() });
    }
    Ok(out)
}

/// Reads a compressed trajectory back into pieces, as the firmware expands it: each coordinate's
/// Bézier curve (0: constant, 1: linear, 2: cubic, 3: degree 7) starting where the last ended.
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
    while let Ok(header) = next(3) {
        let (types, duration) = (header[0], f64::from(u16::from_le_bytes([header[1], header[2]])) / 1000.0);
        if duration <= 0.0 {
            return Err(TrajectoryError::Malformed(format!("piece {} has zero duration", pieces.len())));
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
    if at != bytes.len() {
        return Err(TrajectoryError::Malformed(format!("{} trailing bytes after the last whole piece", bytes.len() - at)));
    }
    Ok(pieces)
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
    /// Position, velocity, acceleration ([`max_errors`]) of the pieces as stored.
    pub errors: [f64; 3],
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
    let [p, v, a] = max_errors(&flown, path);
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
        "max_error": {"position_m": p, "velocity_mps": v, "acceleration_mps2": a},
    });
    let manifest = serde_json::to_string_pretty(&manifest).expect("a JSON value serialises") + "\n";
    let size = bytes.len();
    Ok(Exported { files: vec![(file, bytes), (format!("{planner}.json"), manifest.into_bytes())], pieces: raw.len(), bytes: size, errors: [p, v, a] })
}

/// Where piece and local time a trajectory time falls (the last piece holds past its end).
fn locate(pieces: &[Piece], t: f64) -> Option<(&Piece, f64)> {
    let mut start = 0.0;
    for (k, p) in pieces.iter().enumerate() {
        if t < start + p.duration || k + 1 == pieces.len() {
            return Some((p, (t - start).min(p.duration)));
        }
        start += p.duration;
    }
    None
}

/// Largest distance between the pieces and the path's own 100 Hz samples in position, velocity
/// and acceleration (horizontal; z and yaw are constant), over the path's duration.
pub fn max_errors(pieces: &[Piece], path: &PlannedPath) -> [f64; 3] {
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

    /// env2's planned paths: the raw pieces reproduce the path's 100 Hz samples (position,
    /// velocity, acceleration) to rounding, the compressed ones to their millimetre quantisation,
    /// and both fit the memory.
    #[test]
    fn exported_pieces_reproduce_the_planned_path() {
        let env = crate::report::sample_env();
        for path in &env.plans.paths {
            let raw = pieces(path, env.scene.h_min);
            assert_eq!(raw.len(), path.spline.knots.spans());
            let [p, v, a] = max_errors(&raw, path);
            assert!(p < 1e-9 && v < 1e-8 && a < 1e-6, "{:?}: {p:e} m, {v:e} m/s, {a:e} m/s²", path.planner);
            // As stored (f32): single-precision rounding of metre-scale values and their timing.
            let stored: Vec<Piece> = raw.iter().map(Piece::as_f32).collect();
            let [p, v, a] = max_errors(&stored, path);
            assert!(p < 1e-5 && v < 1e-4 && a < 1e-2, "{:?} as f32: {p:e} m, {v:e} m/s, {a:e} m/s²", path.planner);
            let packed = compressed(path, env.scene.h_min).unwrap();
            assert_eq!(packed.len(), 8 + raw.len() * (3 + 28));
            let bytes = poly4d(&raw, packed.len()).unwrap();
            assert_eq!(bytes.len(), raw.len() * POLY4D_BYTES);
            assert_eq!(&bytes[..4], &(raw[0].x[0] as f32).to_le_bytes());
            assert_eq!(&bytes[128..132], &(raw[0].duration as f32).to_le_bytes());
            let decoded = decode_compressed(&packed).unwrap();
            assert_eq!(decoded.len(), raw.len());
            // Half a millimetre per control point bounds the curve (convex hull); the durations'
            // rounding to 1 ms shifts the timing by at most 0.5 ms a piece.
            let shift: f64 = decoded.iter().zip(&raw).map(|(d, r)| (d.duration - r.duration).abs()).sum();
            let [p, _, _] = max_errors(&decoded, path);
            assert!(p <= 5e-4 + shift * path.summary.max_speed + 1e-9, "{:?}: {p:e} m (timing shift {shift:e} s)", path.planner);
            assert!(decoded.iter().all(|d| d.z[0] == 0.2 && d.z[1..].iter().all(|&c| c == 0.0)));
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
        let pieces = decode_compressed(&bytes).unwrap();
        assert_eq!(pieces.len(), 1);
        assert_eq!((pieces[0].duration, pieces[0].x[0], pieces[0].y[0], pieces[0].z[0]), (0.1, 1.0, 2.0, 0.2));
    }
}
