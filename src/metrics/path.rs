//! Path length and duration of a track: the "how far / how long" costs a wind-aware plan trades against wind.

use nalgebra::Vector3;

use super::track::Track;

/// Sum of straight segment lengths between consecutive positions (m); 0 for fewer than two points.
/// Measured on noisy pose logs this grows with the sampling rate (noise adds length), so compare tracks
/// logged at the same rate, or compute it on the reference.
pub fn path_length(points: &[Vector3<f64>]) -> f64 {
    points.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// [`path_length`] of a track's positions.
pub fn track_length(track: &Track) -> f64 {
    path_length(track.positions())
}

/// Last minus first time stamp (s); 0 for a single sample.
pub fn duration(track: &Track) -> f64 {
    track.end_time() - track.start_time()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths_and_duration_by_hand() {
        let p = [Vector3::zeros(), Vector3::new(3.0, 0.0, 0.0), Vector3::new(3.0, 4.0, 0.0), Vector3::new(3.0, 4.0, 12.0)];
        assert_eq!(path_length(&p), 3.0 + 4.0 + 12.0);
        assert_eq!(path_length(&[Vector3::zeros(), Vector3::new(3.0, 4.0, 12.0)]), 13.0); // 3-4-12-13
        assert_eq!(path_length(&p[..1]), 0.0);
        let tr = Track::new(vec![1.5, 2.0, 4.25, 7.0], p.to_vec()).unwrap();
        assert_eq!(track_length(&tr), 19.0);
        assert_eq!(duration(&tr), 5.5);
        assert_eq!(duration(&Track::new(vec![3.0], vec![Vector3::zeros()]).unwrap()), 0.0);
    }
}
