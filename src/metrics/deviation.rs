//! Tracking error of a flown track against its planned reference.
//!
//! The primary metric is *time-aligned*: a drone that is on the path but late is off its plan, and a
//! wind-aware planner is judged on flying the trajectory it promised, not just the shape. The time-free
//! [`nearest_path_deviations`] is the documented alternative for when only the geometric path matters.

use nalgebra::Vector3;

use super::stats::percentile;
use super::track::Track;

/// For each flown sample, ‖p_flown(tᵢ) − p_ref(tᵢ)‖ with the reference linearly interpolated at tᵢ and held
/// at its first/last setpoint outside its span (see [`Track::position_at`]). Both tracks must share a time
/// origin (e.g. seconds since the trajectory start).
pub fn tracking_deviations(flown: &Track, reference: &Track) -> Vec<f64> {
    flown.times().iter().zip(flown.positions()).map(|(&t, p)| (p - reference.position_at(t)).norm()).collect()
}

/// Maximum time-aligned tracking deviation (m).
pub fn max_dev(flown: &Track, reference: &Track) -> f64 {
    tracking_deviations(flown, reference).into_iter().fold(0.0, f64::max)
}

/// 95th percentile of the time-aligned deviations (m), by linear interpolation between order statistics
/// (numpy's default `"linear"` method, see [`percentile`]). Less sensitive than the maximum to a single
/// motion-capture glitch.
pub fn p95_dev(flown: &Track, reference: &Track) -> f64 {
    // A track is non-empty, so the percentile exists.
    percentile(&tracking_deviations(flown, reference), 95.0).unwrap_or(0.0)
}

/// Distance from `q` to the closed segment [a, b] (a point when a = b).
pub fn point_segment_distance(q: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let s = if len2 > 0.0 { ((q - a).dot(&ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (q - (a + ab * s)).norm()
}

/// Distance from `q` to the nearest point of the polyline through `path` (a single point if it has one
/// vertex). `path` must be non-empty.
pub fn point_polyline_distance(q: &Vector3<f64>, path: &[Vector3<f64>]) -> f64 {
    if path.len() == 1 {
        return (q - path[0]).norm();
    }
    path.windows(2).map(|w| point_segment_distance(q, &w[0], &w[1])).fold(f64::INFINITY, f64::min)
}

/// Time-free alternative: for each flown sample, the distance to the nearest point of the reference
/// *polyline* (any time). O(n·m). Blind to timing errors and to which part of a self-crossing path is meant.
pub fn nearest_path_deviations(flown: &Track, reference: &Track) -> Vec<f64> {
    flown.positions().iter().map(|q| point_polyline_distance(q, reference.positions())).collect()
}

/// Maximum of [`nearest_path_deviations`]: the directed Hausdorff distance from the flown samples to the
/// reference polyline (m). Always ≤ [`max_dev`] because the time-aligned reference point lies on the polyline.
pub fn nearest_path_deviation(flown: &Track, reference: &Track) -> f64 {
    nearest_path_deviations(flown, reference).into_iter().fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    /// L-shaped reference: (0,0,0) at t=0 → (1,0,0) at t=1 → (1,1,0) at t=2.
    fn reference() -> Track {
        Track::new(vec![0.0, 1.0, 2.0], vec![v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(1.0, 1.0, 0.0)]).unwrap()
    }

    #[test]
    fn time_aligned_deviation_by_hand() {
        let flown = Track::new(vec![-1.0, 0.5, 1.5, 3.0], vec![v(0.0, 0.0, 0.1), v(0.5, 0.3, 0.0), v(1.0, 0.5, 0.4), v(1.0, 1.0, 2.0)]).unwrap();
        // t=-1: ref held at (0,0,0) → 0.1; t=0.5: ref (0.5,0,0) → 0.3; t=1.5: ref (1,0.5,0) → 0.4;
        // t=3: ref held at (1,1,0) → 2.0.
        let d = tracking_deviations(&flown, &reference());
        for (got, want) in d.iter().zip([0.1, 0.3, 0.4, 2.0]) {
            assert!((got - want).abs() < 1e-12, "{d:?}");
        }
        assert!((max_dev(&flown, &reference()) - 2.0).abs() < 1e-12);
        // Sorted [0.1, 0.3, 0.4, 2.0], h = 3·0.95 = 2.85 → 0.4 + 0.85·(2.0 − 0.4) = 1.76.
        assert!((p95_dev(&flown, &reference()) - 1.76).abs() < 1e-12);
    }

    #[test]
    fn nearest_path_ignores_timing() {
        // At t=0 the drone is already at the corner (1,0,0): 1 m behind schedule-wise, 0 m off the path.
        let flown = Track::new(vec![0.0], vec![v(1.0, 0.0, 0.0)]).unwrap();
        assert!((max_dev(&flown, &reference()) - 1.0).abs() < 1e-12);
        assert_eq!(nearest_path_deviation(&flown, &reference()), 0.0);
    }

    #[test]
    fn nearest_path_distances_by_hand() {
        let flown = Track::new(vec![0.0, 1.0, 2.0], vec![v(0.5, -0.5, 0.0), v(1.3, -0.4, 0.0), v(2.0, 1.0, 0.0)]).unwrap();
        // (0.5,-0.5): foot (0.5,0,0) on the first leg → 0.5; (1.3,-0.4): nearest is the corner (1,0,0) →
        // √(0.09+0.16) = 0.5; (2,1): beyond the end, nearest is the vertex (1,1,0) → 1.
        let d = nearest_path_deviations(&flown, &reference());
        for (got, want) in d.iter().zip([0.5, 0.5, 1.0]) {
            assert!((got - want).abs() < 1e-12, "{d:?}");
        }
        assert!((nearest_path_deviation(&flown, &reference()) - 1.0).abs() < 1e-12);
        // Degenerate segment and single-vertex path: plain point distance 3-4-5.
        assert_eq!(point_segment_distance(&v(3.0, 4.0, 0.0), &Vector3::zeros(), &Vector3::zeros()), 5.0);
        assert_eq!(point_polyline_distance(&v(3.0, 4.0, 0.0), &[Vector3::zeros()]), 5.0);
    }
}
