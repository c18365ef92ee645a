//! Wind-induced trajectory displacement (SPEC §7): how far the Wind flight of a planner and trial lands from
//! the No-Wind flight of the same planner and trial, and how much WESPR reduces that relative to Base.
//!
//! Comparing two *flown* tracks, rather than each against the plan, isolates what the wind did: tracking
//! errors common to both conditions cancel.

use serde::{Deserialize, Serialize};

use super::deviation::tracking_deviations;
use super::frechet::{FrechetEstimate, frechet_with_limit};
use super::stats::percentile;
use super::track::Track;

/// ‖p_wind(tᵢ) − p_nowind(tᵢ)‖ at every wind sample time, the no-wind track linearly interpolated there and
/// held at its ends. Both tracks must share a time origin (e.g. seconds since trajectory start).
pub fn pointwise_displacements(wind: &Track, nowind: &Track) -> Vec<f64> {
    tracking_deviations(wind, nowind)
}

/// Δ_p as max over time of the pointwise displacement (m).
pub fn max_displacement(wind: &Track, nowind: &Track) -> f64 {
    pointwise_displacements(wind, nowind).into_iter().fold(0.0, f64::max)
}

/// Δ_p as the 95th percentile (linear interpolation, numpy default) of the pointwise displacement (m).
pub fn p95_displacement(wind: &Track, nowind: &Track) -> f64 {
    percentile(&pointwise_displacements(wind, nowind), 95.0).unwrap_or(0.0)
}

/// Δ_p as the discrete Fréchet distance between the two flown polylines (time-free, order-preserving), each
/// downsampled to at most `max_points` (see [`frechet_with_limit`] for the bound this carries).
pub fn frechet_displacement(wind: &Track, nowind: &Track, max_points: usize) -> FrechetEstimate {
    // Tracks are non-empty, so the distance exists.
    frechet_with_limit(wind.positions(), nowind.positions(), max_points).unwrap_or(FrechetEstimate { distance: 0.0, bound: 0.0 })
}

/// All three Δ_p variants for one (planner, trial) pair.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Displacement {
    pub max: f64,
    pub p95: f64,
    pub frechet: FrechetEstimate,
}

pub fn displacement(wind: &Track, nowind: &Track, max_points: usize) -> Displacement {
    let d = pointwise_displacements(wind, nowind);
    Displacement {
        max: d.iter().copied().fold(0.0, f64::max),
        p95: percentile(&d, 95.0).unwrap_or(0.0),
        frechet: frechet_displacement(wind, nowind, max_points),
    }
}

/// (Δ_Base − Δ_WESPR)/Δ_Base × 100: percent of Base's wind displacement that WESPR removes (negative when
/// WESPR is displaced more). `None` when Δ_Base = 0 (no displacement to reduce).
pub fn relative_reduction(delta_base: f64, delta_wespr: f64) -> Option<f64> {
    if delta_base == 0.0 { None } else { Some((delta_base - delta_wespr) / delta_base * 100.0) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn v(x: f64, y: f64) -> Vector3<f64> {
        Vector3::new(x, y, 0.0)
    }

    #[test]
    fn displacement_by_hand() {
        let wind = Track::new(vec![0.0, 1.0, 2.0], vec![v(0.0, 0.0), v(1.0, 0.2), v(2.0, 0.1)]).unwrap();
        let nowind = Track::new(vec![0.0, 2.0], vec![v(0.0, 0.0), v(2.0, 0.0)]).unwrap();
        // No-wind at t = 1 interpolates to (1,0): distances [0, 0.2, 0.1].
        let d = pointwise_displacements(&wind, &nowind);
        for (got, want) in d.iter().zip([0.0, 0.2, 0.1]) {
            assert!((got - want).abs() < 1e-12, "{d:?}");
        }
        assert!((max_displacement(&wind, &nowind) - 0.2).abs() < 1e-12);
        // Sorted [0, 0.1, 0.2], h = 2·0.95 = 1.9 → 0.1 + 0.9·0.1 = 0.19.
        assert!((p95_displacement(&wind, &nowind) - 0.19).abs() < 1e-12);
        // Fréchet is vertex-based: (1, 0.2) must couple with (0,0) or (2,0), both √(1 + 0.04) = 1.0198 away.
        let all = displacement(&wind, &nowind, 2000);
        assert!((all.frechet.distance - 1.04f64.sqrt()).abs() < 1e-12);
        assert_eq!(all.frechet.bound, 0.0);
        assert!((all.max - 0.2).abs() < 1e-12 && (all.p95 - 0.19).abs() < 1e-12);
    }

    #[test]
    fn relative_reduction_by_hand() {
        assert!((relative_reduction(0.2, 0.05).unwrap() - 75.0).abs() < 1e-12);
        assert!((relative_reduction(0.2, 0.3).unwrap() + 50.0).abs() < 1e-12);
        assert_eq!(relative_reduction(0.4, 0.4), Some(0.0));
        assert_eq!(relative_reduction(0.0, 0.1), None);
    }
}
