//! Depth images: the 16-bit PNG format captures are stored in, and back-projection of every
//! measured pixel through a calibrated (possibly distorted) pinhole camera into world points.

use std::io::Cursor;

use nalgebra::{Point3, UnitQuaternion, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::PointCloud;
use crate::checks;

/// Pinhole intrinsics (OpenCV convention: camera x right, y down, z forward; pixel centres at
/// integer coordinates), with Brown–Conrady distortion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// k1, k2, p1, p2, k3; zeros for an undistorted (rectified) image.
    #[serde(default)]
    pub distortion: [f64; 5],
}

impl Intrinsics {
    /// Positive finite focal lengths and size, finite principal point and distortion.
    pub fn validate(&self) -> Result<(), String> {
        if self.width == 0 || self.height == 0 {
            return Err(format!("the image size {}×{} must be at least 1×1 pixel", self.width, self.height));
        }
        checks::positive(&[("fx", self.fx), ("fy", self.fy)])?;
        let [k1, k2, p1, p2, k3] = self.distortion;
        let finite = [("cx", self.cx), ("cy", self.cy), ("k1", k1), ("k2", k2), ("p1", p1), ("p2", p2), ("k3", k3)];
        match finite.iter().find(|(_, v)| !v.is_finite()) {
            Some((name, v)) => Err(format!("{name} = {v} must be a finite number")),
            None => Ok(()),
        }
    }

    fn is_rectified(&self) -> bool {
        self.distortion.iter().all(|&k| k == 0.0)
    }

    /// The ideal (undistorted) normalised ray (x/z, y/z) through the centre of pixel
    /// (`col`, `row`). Computed per pixel when needed rather than tabulated: the inversion is
    /// cheap next to the memory traffic of a per-pixel table.
    pub fn pixel_ray(&self, col: usize, row: usize) -> (f64, f64) {
        let (xd, yd) = ((col as f64 - self.cx) / self.fx, (row as f64 - self.cy) / self.fy);
        if self.is_rectified() { (xd, yd) } else { undistort(self, xd, yd) }
    }

    /// No tangential (p1, p2) terms: the distortion only moves points along their radius.
    fn is_radial(&self) -> bool {
        self.distortion[2] == 0.0 && self.distortion[3] == 0.0
    }
}

/// Camera-to-world pose: world = rotation * camera + position.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraPose {
    pub position: Point3<f64>,
    pub rotation: UnitQuaternion<f64>,
}

impl CameraPose {
    /// A camera at `position` looking straight down (camera z = world −z), image x along world
    /// +x, image y along world −y (so the image's top row is the arena's north): a half turn
    /// about world x.
    pub fn looking_down(position: Point3<f64>) -> CameraPose {
        CameraPose { position, rotation: UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI) }
    }
}

/// Depth along the optical axis (z, not ray length), metres; 0 or non-finite = no measurement.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    pub width: u32,
    pub height: u32,
    /// Row-major, row 0 at the top.
    pub depth_m: Vec<f32>,
}

#[derive(Debug, thiserror::Error)]
pub enum DepthError {
    #[error("cannot decode the depth PNG: {0}")]
    Decode(#[from] png::DecodingError),
    #[error(
        "the depth PNG is {bits}-bit {color}; expected a 16-bit grayscale depth PNG in units of {metres_per_unit} m \
         per count (8-bit depth is too coarse to be a depth image)"
    )]
    Format { color: &'static str, bits: u8, metres_per_unit: f64 },
    #[error("the depth scale {0} m per count must be a finite number > 0 (0.001 for millimetres)")]
    Scale(f64),
    #[error("the depth PNG's {0}×{1} pixels do not fit in memory")]
    TooLarge(u32, u32),
    #[error("the depth image holds {actual} values, but {width}×{height} pixels need {expected}")]
    BufferLength { width: u32, height: u32, expected: usize, actual: usize },
    #[error(
        "the depth image is {image_width}×{image_height} pixels but the intrinsics describe a \
         {intrinsics_width}×{intrinsics_height} image; fix the intrinsics' width and height or give the image they were \
         calibrated for"
    )]
    SizeMismatch { image_width: u32, image_height: u32, intrinsics_width: u32, intrinsics_height: u32 },
    #[error("invalid camera intrinsics: {0}")]
    Intrinsics(String),
}

/// Whether a stored depth is a measurement: 0, negative and non-finite values are not.
pub fn is_measured(depth_m: f32) -> bool {
    depth_m.is_finite() && depth_m > 0.0
}

/// 16-bit grayscale PNG, `metres_per_unit` per count (0.001 for millimetres); 0 = no measurement.
pub fn read_depth_png(bytes: &[u8], metres_per_unit: f64) -> Result<DepthImage, DepthError> {
    check_scale(metres_per_unit)?;
    let mut reader = png::Decoder::new(Cursor::new(bytes)).read_info()?;
    match reader.output_color_type() {
        (png::ColorType::Grayscale, png::BitDepth::Sixteen) => {}
        (color, bits) => return Err(DepthError::Format { color: color_name(color), bits: bits as u8, metres_per_unit }),
    }
    let (width, height) = reader.info().size();
    let mut buffer = vec![0; reader.output_buffer_size().ok_or(DepthError::TooLarge(width, height))?];
    let frame = reader.next_frame(&mut buffer)?;
    buffer.truncate(frame.buffer_size());
    // PNG stores 16-bit samples big-endian.
    let depth_m = buffer.chunks_exact(2).map(|b| (f64::from(u16::from_be_bytes([b[0], b[1]])) * metres_per_unit) as f32).collect();
    Ok(DepthImage { width: frame.width, height: frame.height, depth_m })
}

/// Values rounded to counts, clamped to 1..=65535 when measured (so a near depth never reads
/// back as "no measurement"), 0 when not.
///
/// # Panics
/// When `metres_per_unit` is not a finite number > 0, the image has no pixels (PNG cannot hold
/// one) or its buffer does not hold width × height values.
pub fn write_depth_png(image: &DepthImage, metres_per_unit: f64) -> Vec<u8> {
    check_scale(metres_per_unit).unwrap_or_else(|e| panic!("{e}"));
    check_buffer(image).unwrap_or_else(|e| panic!("{e}"));
    let samples: Vec<u8> = image
        .depth_m
        .iter()
        .flat_map(|&d| {
            let counts = if is_measured(d) { (f64::from(d) / metres_per_unit).round().clamp(1.0, 65535.0) as u16 } else { 0 };
            counts.to_be_bytes()
        })
        .collect();
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, image.width, image.height);
    encoder.set_color(png::ColorType::Grayscale);
    encoder.set_depth(png::BitDepth::Sixteen);
    let mut writer = encoder.write_header().expect("a non-empty 16-bit grayscale header encodes");
    writer.write_image_data(&samples).expect("the samples match the header's size");
    writer.finish().expect("writing to memory cannot fail");
    out
}

/// Blanks every measured pixel whose depth differs from a measured 4-neighbour's by more than
/// `max_jump_m`, and returns how many. At an obstacle's edge a stereo or time-of-flight pixel
/// mixes the top with the floor behind it; back-projected, such a flying pixel stands in the
/// air beside the obstacle and would widen it. The true edge pixels on either side go too: a
/// pixel each, far below a grid cell.
pub fn drop_depth_edges(image: &mut DepthImage, max_jump_m: f32) -> usize {
    let (w, h) = (image.width as usize, image.height as usize);
    let d = &image.depth_m;
    let jumps = |a: f32, b: f32| is_measured(a) && is_measured(b) && (a - b).abs() > max_jump_m;
    let edge: Vec<bool> = (0..w * h)
        .map(|k| {
            let (col, row) = (k % w, k / w);
            (col > 0 && jumps(d[k], d[k - 1]))
                || (col + 1 < w && jumps(d[k], d[k + 1]))
                || (row > 0 && jumps(d[k], d[k - w]))
                || (row + 1 < h && jumps(d[k], d[k + w]))
        })
        .collect();
    let mut dropped = 0;
    for (value, _) in image.depth_m.iter_mut().zip(&edge).filter(|(_, e)| **e) {
        *value = 0.0;
        dropped += 1;
    }
    dropped
}

/// World points of every valid pixel (row-major order), and how many pixels had no valid depth
/// (0, NaN, inf, negative).
pub fn back_project(image: &DepthImage, intrinsics: &Intrinsics, pose: &CameraPose) -> Result<(PointCloud, usize), DepthError> {
    check_camera(image.width, image.height, intrinsics)?;
    check_buffer(image)?;
    let rotation = pose.rotation.to_rotation_matrix();
    let width = image.width as usize;
    // Bands of rows in parallel, concatenated in order: the output is row-major whatever the
    // thread count.
    let bands: Vec<(PointCloud, usize)> = image
        .depth_m
        .par_chunks(width * ROWS_PER_TASK)
        .enumerate()
        .map(|(band, depths)| {
            let mut points = PointCloud::with_capacity(depths.len());
            let mut invalid = 0;
            for (k, row_depths) in depths.chunks_exact(width).enumerate() {
                let row = band * ROWS_PER_TASK + k;
                for (col, &depth) in row_depths.iter().enumerate() {
                    if !is_measured(depth) {
                        invalid += 1;
                        continue;
                    }
                    let z = f64::from(depth);
                    let (xn, yn) = intrinsics.pixel_ray(col, row);
                    let p = rotation * Vector3::new(xn * z, yn * z, z) + pose.position.coords;
                    points.push(p.x as f32, p.y as f32, p.z as f32);
                }
            }
            (points, invalid)
        })
        .collect();
    let mut cloud = PointCloud::with_capacity(bands.iter().map(|(points, _)| points.len()).sum());
    let mut invalid = 0;
    for (points, band_invalid) in bands {
        cloud.x.extend(points.x);
        cloud.y.extend(points.y);
        cloud.z.extend(points.z);
        invalid += band_invalid;
    }
    Ok((cloud, invalid))
}

/// Rows per parallel task: enough work per task to amortise scheduling.
const ROWS_PER_TASK: usize = 8;

/// Errors unless `intrinsics` is valid and describes a `width`×`height` image.
fn check_camera(width: u32, height: u32, intrinsics: &Intrinsics) -> Result<(), DepthError> {
    intrinsics.validate().map_err(DepthError::Intrinsics)?;
    if (width, height) != (intrinsics.width, intrinsics.height) {
        return Err(DepthError::SizeMismatch {
            image_width: width,
            image_height: height,
            intrinsics_width: intrinsics.width,
            intrinsics_height: intrinsics.height,
        });
    }
    Ok(())
}

fn check_buffer(image: &DepthImage) -> Result<(), DepthError> {
    let expected = image.width as usize * image.height as usize;
    if image.depth_m.len() != expected || expected == 0 {
        return Err(DepthError::BufferLength { width: image.width, height: image.height, expected, actual: image.depth_m.len() });
    }
    Ok(())
}

fn check_scale(metres_per_unit: f64) -> Result<(), DepthError> {
    if metres_per_unit.is_finite() && metres_per_unit > 0.0 { Ok(()) } else { Err(DepthError::Scale(metres_per_unit)) }
}

fn color_name(color: png::ColorType) -> &'static str {
    match color {
        png::ColorType::Grayscale => "grayscale",
        png::ColorType::Rgb => "RGB",
        png::ColorType::Indexed => "indexed (palette)",
        png::ColorType::GrayscaleAlpha => "grayscale with alpha",
        png::ColorType::Rgba => "RGBA",
    }
}

/// Brown–Conrady forward model: where the lens images the ideal normalised coordinates
/// (x/z, y/z) = (`xn`, `yn`), in distorted normalised coordinates.
pub fn distort(intrinsics: &Intrinsics, xn: f64, yn: f64) -> (f64, f64) {
    let [_, _, p1, p2, _] = intrinsics.distortion;
    let r2 = xn * xn + yn * yn;
    let radial = radial_factor(&intrinsics.distortion, r2);
    (xn * radial + 2.0 * p1 * xn * yn + p2 * (r2 + 2.0 * xn * xn), yn * radial + p1 * (r2 + 2.0 * yn * yn) + 2.0 * p2 * xn * yn)
}

/// Inverse of [`distort`]: the ideal normalised coordinates a distorted point comes from, by
/// Newton's method on the forward model (quadratic convergence: a few iterations reach machine
/// precision where fixed-point iteration would need dozens at the image corners).
pub fn undistort(intrinsics: &Intrinsics, xd: f64, yd: f64) -> (f64, f64) {
    if intrinsics.is_radial() {
        let scale = radial_undistortion_scale(&intrinsics.distortion, xd * xd + yd * yd);
        (scale * xd, scale * yd)
    } else {
        undistort_tangential(intrinsics, xd, yd)
    }
}

/// 1 + k1 r² + k2 r⁴ + k3 r⁶.
fn radial_factor(distortion: &[f64; 5], r2: f64) -> f64 {
    let [k1, k2, _, _, k3] = *distortion;
    1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
}

/// Derivative of [`radial_factor`] with respect to r².
fn radial_factor_slope(distortion: &[f64; 5], r2: f64) -> f64 {
    let [k1, k2, _, _, k3] = *distortion;
    k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3)
}

/// Without tangential terms the ideal point is the distorted one scaled by s, the root of
/// s · L(s² r_d²) = 1: a scalar Newton iteration, several times cheaper than the 2D one.
/// (Starting each pixel from its neighbour's solution saves few iterations and serialises the
/// pixels, which is slower than independent iterations the CPU overlaps.)
fn radial_undistortion_scale(distortion: &[f64; 5], rd2: f64) -> f64 {
    let mut s = 1.0;
    for _ in 0..UNDISTORT_MAX_ITERATIONS {
        let r2 = s * s * rd2;
        let radial = radial_factor(distortion, r2);
        let residual = s * radial - 1.0;
        if residual.abs() <= UNDISTORT_TOLERANCE {
            break;
        }
        let step = residual / (radial + 2.0 * r2 * radial_factor_slope(distortion, r2));
        if !step.is_finite() {
            break;
        }
        s -= step;
    }
    s
}

/// 2D Newton iteration on the forward model, for distortion with tangential terms.
fn undistort_tangential(intrinsics: &Intrinsics, xd: f64, yd: f64) -> (f64, f64) {
    let [_, _, p1, p2, _] = intrinsics.distortion;
    let (mut x, mut y) = (xd, yd);
    for _ in 0..UNDISTORT_MAX_ITERATIONS {
        let (fx, fy) = distort(intrinsics, x, y);
        let (ex, ey) = (fx - xd, fy - yd);
        if ex.abs().max(ey.abs()) <= UNDISTORT_TOLERANCE {
            break;
        }
        let r2 = x * x + y * y;
        let radial = radial_factor(&intrinsics.distortion, r2);
        let slope = radial_factor_slope(&intrinsics.distortion, r2);
        // Jacobian of the forward model (its off-diagonal terms are equal).
        let jxx = radial + 2.0 * x * x * slope + 2.0 * p1 * y + 6.0 * p2 * x;
        let jyy = radial + 2.0 * y * y * slope + 6.0 * p1 * y + 2.0 * p2 * x;
        let jxy = 2.0 * x * y * slope + 2.0 * p1 * x + 2.0 * p2 * y;
        let inverse_det = 1.0 / (jxx * jyy - jxy * jxy);
        if !inverse_det.is_finite() {
            break;
        }
        x -= (jyy * ex - jxy * ey) * inverse_det;
        y -= (jxx * ey - jxy * ex) * inverse_det;
    }
    (x, y)
}

const UNDISTORT_MAX_ITERATIONS: usize = 20;
/// Residual of the forward model, in normalised coordinates, at which the inversion stops: far
/// below a pixel (~1e-3) and a few ulps above the model's rounding error.
const UNDISTORT_TOLERANCE: f64 = 1e-14;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::synth::overhead_camera;
    use nalgebra::Vector2;

    fn rectified(width: u32, height: u32) -> Intrinsics {
        Intrinsics { width, height, fx: 50.0, fy: 55.0, cx: (width as f64 - 1.0) / 2.0, cy: (height as f64 - 1.0) / 2.0, distortion: [0.0; 5] }
    }

    fn png_of(color: png::ColorType, depth: png::BitDepth, data: &[u8], width: u32, height: u32) -> Vec<u8> {
        let mut out = Vec::new();
        let mut encoder = png::Encoder::new(&mut out, width, height);
        encoder.set_color(color);
        encoder.set_depth(depth);
        let mut writer = encoder.write_header().unwrap();
        writer.write_image_data(data).unwrap();
        writer.finish().unwrap();
        out
    }

    #[test]
    fn png_round_trip_keeps_depths_within_quantisation() {
        let depth_m = vec![0.0, 1.2345, f32::NAN, 3.0, 0.0002, -1.0, 65.0, 70.0, f32::INFINITY, 0.5];
        let image = DepthImage { width: 5, height: 2, depth_m: depth_m.clone() };
        let back = read_depth_png(&write_depth_png(&image, 0.001), 0.001).unwrap();
        assert_eq!((back.width, back.height), (5, 2));
        let expected = [0.0, 1.2345, 0.0, 3.0, 0.001, 0.0, 65.0, 65.535, 0.0, 0.5];
        for (k, (&got, want)) in back.depth_m.iter().zip(expected).enumerate() {
            assert!((f64::from(got) - want).abs() <= 0.0005 + 1e-6, "pixel {k}: {got} read back, {want} expected");
            assert_eq!(got == 0.0, want == 0.0, "pixel {k}: measured pixels stay measured, others stay 0");
        }
    }

    #[test]
    fn reading_rejects_what_is_not_a_16_bit_grayscale_png() {
        assert!(matches!(read_depth_png(b"definitely not a PNG", 0.001), Err(DepthError::Decode(_))));
        let eight = png_of(png::ColorType::Grayscale, png::BitDepth::Eight, &[1, 2, 3, 4, 5, 6], 3, 2);
        let message = read_depth_png(&eight, 0.001).unwrap_err().to_string();
        assert!(message.contains("8-bit grayscale") && message.contains("expected a 16-bit grayscale") && message.contains("0.001 m"), "{message}");
        let rgb16 = png_of(png::ColorType::Rgb, png::BitDepth::Sixteen, &[0; 12], 2, 1);
        assert!(read_depth_png(&rgb16, 0.001).unwrap_err().to_string().contains("16-bit RGB"));
        let good = write_depth_png(&DepthImage { width: 40, height: 30, depth_m: (0..1200).map(|k| k as f32 * 0.01).collect() }, 0.001);
        assert!(read_depth_png(&good, 0.001).is_ok());
        assert!(matches!(read_depth_png(&good[..good.len() / 2], 0.001), Err(DepthError::Decode(_))));
        assert!(matches!(read_depth_png(&good, 0.0), Err(DepthError::Scale(_))));
    }

    #[test]
    fn a_flat_floor_seen_from_above_back_projects_onto_z_zero() {
        let intrinsics = rectified(64, 40);
        let pose = CameraPose::looking_down(Point3::new(1.5, 0.9, 3.0));
        let image = DepthImage { width: 64, height: 40, depth_m: vec![3.0; 64 * 40] };
        let (cloud, invalid) = back_project(&image, &intrinsics, &pose).unwrap();
        assert_eq!((cloud.len(), invalid), (64 * 40, 0));
        // Pixel centres 0 and width − 1 lie (col − cx) / fx · depth from the axis.
        let x_range = (1.5 - intrinsics.cx / intrinsics.fx * 3.0, 1.5 + (63.0 - intrinsics.cx) / intrinsics.fx * 3.0);
        let y_range = (0.9 - (39.0 - intrinsics.cy) / intrinsics.fy * 3.0, 0.9 + intrinsics.cy / intrinsics.fy * 3.0);
        for k in 0..cloud.len() {
            let (x, y, z) = (f64::from(cloud.x[k]), f64::from(cloud.y[k]), f64::from(cloud.z[k]));
            assert!(z.abs() < 1e-5, "point {k} at z = {z}");
            assert!(x >= x_range.0 - 1e-5 && x <= x_range.1 + 1e-5 && y >= y_range.0 - 1e-5 && y <= y_range.1 + 1e-5, "point {k} at ({x}, {y})");
        }
        // Row-major from the top-left: the first point is the north-west corner, the last the
        // south-east one.
        let last = cloud.len() - 1;
        assert!((f64::from(cloud.x[0]) - x_range.0).abs() < 1e-5 && (f64::from(cloud.y[0]) - y_range.1).abs() < 1e-5);
        assert!((f64::from(cloud.x[last]) - x_range.1).abs() < 1e-5 && (f64::from(cloud.y[last]) - y_range.0).abs() < 1e-5);
    }

    #[test]
    fn unmeasured_pixels_are_counted_and_skipped() {
        let intrinsics = rectified(4, 2);
        let pose = CameraPose::looking_down(Point3::new(0.0, 0.0, 2.0));
        let depth_m = vec![2.0, 0.0, f32::NAN, 2.0, -1.0, f32::INFINITY, 1.0, 2.0];
        let (cloud, invalid) = back_project(&DepthImage { width: 4, height: 2, depth_m }, &intrinsics, &pose).unwrap();
        assert_eq!((cloud.len(), invalid), (4, 4));
        assert!(cloud.z.iter().all(|z| z.is_finite()));
        assert_eq!(cloud.z.iter().filter(|&&z| (z - 1.0).abs() < 1e-6).count(), 1);
    }

    #[test]
    fn size_mismatch_and_bad_intrinsics_are_errors() {
        let pose = CameraPose::looking_down(Point3::new(0.0, 0.0, 2.0));
        let image = DepthImage { width: 4, height: 2, depth_m: vec![1.0; 8] };
        let message = back_project(&image, &rectified(5, 2), &pose).unwrap_err().to_string();
        assert!(message.contains("4×2") && message.contains("5×2") && message.contains("fix the intrinsics"), "{message}");
        let mut bad = rectified(4, 2);
        bad.fy = f64::NAN;
        assert!(back_project(&image, &bad, &pose).unwrap_err().to_string().contains("fy = NaN"));
        bad = rectified(4, 2);
        bad.distortion[4] = f64::INFINITY;
        assert!(bad.validate().unwrap_err().contains("k3"));
        let short = DepthImage { width: 4, height: 2, depth_m: vec![1.0; 7] };
        assert!(matches!(back_project(&short, &rectified(4, 2), &pose), Err(DepthError::BufferLength { .. })));
    }

    #[test]
    fn undistort_inverts_distort_over_the_overhead_image() {
        for height_m in [1.5, 3.0] {
            let (intrinsics, _) = overhead_camera(Vector2::new(3.0, 1.8), height_m);
            assert_eq!(intrinsics.distortion[..2], [-0.05, 0.01]);
            for row in (0..intrinsics.height).step_by(20).chain([intrinsics.height - 1]) {
                for col in (0..intrinsics.width).step_by(20).chain([intrinsics.width - 1]) {
                    let xd = (f64::from(col) - intrinsics.cx) / intrinsics.fx;
                    let yd = (f64::from(row) - intrinsics.cy) / intrinsics.fy;
                    let (xn, yn) = undistort(&intrinsics, xd, yd);
                    let (x2, y2) = distort(&intrinsics, xn, yn);
                    assert!((x2 - xd).abs() < 1e-9 && (y2 - yd).abs() < 1e-9, "pixel ({col}, {row})");
                    let (x3, y3) = undistort(&intrinsics, x2, y2);
                    assert!((x3 - xn).abs() < 1e-9 && (y3 - yn).abs() < 1e-9, "pixel ({col}, {row})");
                }
            }
        }
        // Tangential terms too.
        let skewed = Intrinsics { distortion: [-0.2, 0.05, 0.01, -0.008, 0.002], ..rectified(10, 10) };
        let (xd, yd) = distort(&skewed, 0.4, -0.3);
        let (xn, yn) = undistort(&skewed, xd, yd);
        assert!((xn - 0.4).abs() < 1e-12 && (yn + 0.3).abs() < 1e-12);
    }

    #[test]
    fn every_pixel_ray_distorts_back_onto_its_pixel() {
        for distortion in [[-0.05, 0.01, 0.0, 0.0, 0.0], [-0.25, 0.08, 0.004, -0.003, -0.01]] {
            let intrinsics = Intrinsics { fx: 20.0, fy: 22.0, distortion, ..rectified(32, 20) };
            for row in 0..20 {
                for col in 0..32 {
                    let (xd, yd) = ((col as f64 - intrinsics.cx) / intrinsics.fx, (row as f64 - intrinsics.cy) / intrinsics.fy);
                    let (xn, yn) = intrinsics.pixel_ray(col, row);
                    let (x2, y2) = distort(&intrinsics, xn, yn);
                    assert!((x2 - xd).abs() < 1e-12 && (y2 - yd).abs() < 1e-12, "pixel ({col}, {row}) with {distortion:?}");
                    let (xu, yu) = undistort(&intrinsics, xd, yd);
                    assert!((xu - xn).abs() < 1e-12 && (yu - yn).abs() < 1e-12, "pixel ({col}, {row}) with {distortion:?}");
                }
            }
            // Barrel distortion: the ideal ray of a corner pixel lies further out than the pixel.
            assert!(intrinsics.pixel_ray(0, 0).0 < -intrinsics.cx / intrinsics.fx);
        }
    }

    #[test]
    fn depth_edges_and_flying_pixels_are_dropped() {
        // A 2.75 m top beside a 3 m floor, with one flying pixel between them and a gentle slope.
        let row = [2.75, 2.75, 2.75, 2.9, 3.0, 3.0, 3.01, 3.02, 0.0, 3.02];
        let mut image = DepthImage { width: 10, height: 1, depth_m: row.to_vec() };
        assert_eq!(drop_depth_edges(&mut image, 0.05), 3);
        assert_eq!(image.depth_m, [2.75, 2.75, 0.0, 0.0, 0.0, 3.0, 3.01, 3.02, 0.0, 3.02]);
    }
}
