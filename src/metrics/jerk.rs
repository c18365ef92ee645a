//! Mean jerk magnitude from logged *positions*.
//!
//! Jerk is the third derivative, and differentiating sampled positions three times amplifies measurement
//! noise by ~1/dt³: raw triple differences of 1 mm motion-capture noise at 100 Hz give thousands of m/s³.
//! So the differentiating filter is part of the metric's definition and is fixed here: the track is first
//! resampled to a uniform grid by linear interpolation, then a Savitzky–Golay filter (least-squares cubic
//! over a centred window of 2k+1 samples, third derivative at the centre) is applied. Samples within k of
//! either end, where no centred window exists, are dropped rather than fitted one-sidedly.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::track::{MetricsError, Track};

/// Differentiating-filter settings. Defaults: dt = 0.01 s (100 Hz, the setpoint rate) and k = 10, a
/// 21-sample = 0.21 s window — long enough to cut 1 mm noise to a few m/s³, short compared with the
/// ~1 s manoeuvres whose smoothness the metric compares.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JerkParams {
    /// Resampling interval (s).
    pub dt: f64,
    /// Half window k; the window has 2k+1 samples. At least 2 (a cubic needs ≥ 4 points; the centred odd part
    /// needs two distinct offsets).
    pub half_window: usize,
}

impl Default for JerkParams {
    fn default() -> Self {
        Self { dt: 0.01, half_window: 10 }
    }
}

/// Savitzky–Golay third-derivative weights for unit spacing, offsets j = −k..=k: jerk ≈ Σⱼ hⱼ p(i+j) / dt³.
///
/// On a symmetric window the cubic fit's odd part {x, x³} decouples from its even part, so with
/// S_q = Σⱼ j^q the cubic coefficient is a₃ = Σⱼ (S₂ j³ − S₄ j) yⱼ / D, D = S₂S₆ − S₄², and hⱼ = 6(S₂ j³ − S₄ j)/D.
/// Consequences used in the tests: the estimate is exact for polynomials of degree ≤ 4 (a quartic's odd part
/// is still in span{x, x³}), and for white noise of SD σ per sample its SD is σ‖h‖/dt³ with ‖h‖² = 36 S₂ / D.
/// For k = 2 this is the central difference (p₊₂ − 2p₊₁ + 2p₋₁ − p₋₂)/2.
pub fn savgol_jerk_kernel(half_window: usize) -> Vec<f64> {
    let k = half_window as i64;
    let s = |q: u32| -> f64 { (-k..=k).map(|j| (j as f64).powi(q as i32)).sum() };
    let (s2, s4, s6) = (s(2), s(4), s(6));
    let d = s2 * s6 - s4 * s4;
    (-k..=k).map(|j| 6.0 * (s2 * (j as f64).powi(3) - s4 * j as f64) / d).collect()
}

/// Positions linearly interpolated at t₀ + i·dt for every i with t₀ + i·dt ≤ t_end (within 1e-9 samples).
pub fn resample_uniform(track: &Track, dt: f64) -> Vec<Vector3<f64>> {
    let t0 = track.start_time();
    let n = ((track.end_time() - t0) / dt + 1e-9).floor() as usize + 1;
    (0..n).map(|i| track.position_at(t0 + i as f64 * dt)).collect()
}

/// Jerk vectors (m/s³) at the interior samples k..n−k of uniformly spaced positions; empty if n < 2k+1.
pub fn jerk_series_uniform(positions: &[Vector3<f64>], dt: f64, half_window: usize) -> Vec<Vector3<f64>> {
    let w = 2 * half_window + 1;
    if positions.len() < w {
        return Vec::new();
    }
    let h = savgol_jerk_kernel(half_window);
    let scale = 1.0 / (dt * dt * dt);
    positions.windows(w).map(|win| win.iter().zip(&h).fold(Vector3::zeros(), |acc, (p, &hj)| acc + p * hj) * scale).collect()
}

/// Mean over interior samples of ‖jerk‖ (m/s³), per the module's filter definition.
pub fn mean_jerk(track: &Track, params: &JerkParams) -> Result<f64, MetricsError> {
    if !(params.dt.is_finite() && params.dt > 0.0) {
        return Err(MetricsError::InvalidParameter("jerk dt must be positive and finite"));
    }
    if params.half_window < 2 {
        return Err(MetricsError::InvalidParameter("jerk half_window must be at least 2"));
    }
    let p = resample_uniform(track, params.dt);
    let needed = 2 * params.half_window + 1;
    if p.len() < needed {
        return Err(MetricsError::TooShort { needed, got: p.len() });
    }
    let j = jerk_series_uniform(&p, params.dt, params.half_window);
    Ok(j.iter().map(|v| v.norm()).sum::<f64>() / j.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn grid(n: usize, dt: f64) -> Vec<f64> {
        (0..n).map(|i| i as f64 * dt).collect()
    }

    #[test]
    fn five_point_kernel_by_hand() {
        // k=2: S2 = 10, S4 = 34, S6 = 130, D = 1300 − 1156 = 144, h_j = (10j³ − 34j)/24.
        assert_eq!(savgol_jerk_kernel(2), vec![-0.5, 1.0, 0.0, -1.0, 0.5]);
    }

    #[test]
    fn kernel_norm_closed_form_k10() {
        // k=10: S2 = 770, S4 = 50 666, S6 = 3 956 810, D = 479 700 144 → ‖h‖² = 36·770/D = 5.77861e-5.
        let h = savgol_jerk_kernel(10);
        let n2: f64 = h.iter().map(|x| x * x).sum();
        assert!((n2 / (27_720.0 / 479_700_144.0) - 1.0).abs() < 1e-12);
        // Moments: Σh = 0, Σ j h_j = 0, Σ j³ h_j = 6 (third derivative of x³ is 6).
        let m = |q: i32| -> f64 { h.iter().enumerate().map(|(i, w)| w * (i as f64 - 10.0).powi(q)).sum() };
        assert!(m(0).abs() < 1e-15 && m(1).abs() < 1e-13 && (m(3) - 6.0).abs() < 1e-12);
    }

    #[test]
    fn cubic_has_constant_jerk_6c() {
        // p(t) = c t³ with c = (1, −2, 0.5): jerk 6c = (6, −12, 3), ‖·‖ = 6·√5.25 = 13.7477.
        let c = Vector3::new(1.0, -2.0, 0.5);
        let t = grid(101, 0.01);
        let tr = Track::new(t.clone(), t.iter().map(|&t| c * t.powi(3)).collect()).unwrap();
        let j = jerk_series_uniform(&resample_uniform(&tr, 0.01), 0.01, 10);
        assert_eq!(j.len(), 101 - 20);
        for v in &j {
            assert!((v - c * 6.0).norm() < 1e-6, "{v}");
        }
        assert!((mean_jerk(&tr, &JerkParams::default()).unwrap() - 6.0 * 5.25f64.sqrt()).abs() < 1e-6);
    }

    #[test]
    fn quartic_is_still_exact_at_the_centre() {
        // p(t) = t⁴ along x on [0, 1]: centred odd part 4t₀³x + 4t₀x³ is fitted exactly, so jerk = 24 t₀.
        // Interior centres t = 0.10 … 0.90 are symmetric about 0.5 → mean ‖jerk‖ = 24·0.5 = 12.
        let t = grid(101, 0.01);
        let tr = Track::new(t.clone(), t.iter().map(|&t| Vector3::new(t.powi(4), 0.0, 0.0)).collect()).unwrap();
        let j = jerk_series_uniform(tr.positions(), 0.01, 10);
        for (i, v) in j.iter().enumerate() {
            assert!((v.x - 24.0 * t[i + 10]).abs() < 1e-6, "{i}: {v}");
        }
        assert!((mean_jerk(&tr, &JerkParams::default()).unwrap() - 12.0).abs() < 1e-6);
    }

    #[test]
    fn resampling_non_uniform_track() {
        // A straight line at 1 m/s sampled at irregular times resamples exactly onto the 0.1 s grid.
        let tr = Track::new(vec![0.0, 0.13, 0.5, 0.51], [0.0, 0.13, 0.5, 0.51].iter().map(|&t| Vector3::new(t, 0.0, 0.0)).collect()).unwrap();
        let p = resample_uniform(&tr, 0.1);
        assert_eq!(p.len(), 6); // 0.0 … 0.5
        for (i, q) in p.iter().enumerate() {
            assert!((q.x - i as f64 * 0.1).abs() < 1e-12);
        }
        // Linear motion has zero jerk.
        let tr = Track::new(grid(50, 0.01), grid(50, 0.01).iter().map(|&t| Vector3::new(2.0 * t, 0.0, 1.0)).collect()).unwrap();
        assert!(mean_jerk(&tr, &JerkParams::default()).unwrap() < 1e-9);
    }

    #[test]
    fn white_noise_gain_matches_kernel_norm() {
        // Stationary drone, σ = 1 mm i.i.d. noise per axis at 100 Hz. Each jerk component is N(0, s²) with
        // s = σ‖h‖/dt³, so E‖jerk‖ = s·√(8/π) (Maxwell mean). SG (k=10): ‖h‖ = 0.0076017 → 12.131 m/s³;
        // raw triple differences (kernel −1, 3, −3, 1): ‖h‖ = √20 → 7136.5 m/s³; ratio 0.0016998.
        // With 60 001 samples the Monte-Carlo error is ≈ 0.5 % (‖jerk‖ has relative SD 0.42 and is correlated
        // over ~a window); tolerance 3 %.
        let (sigma, dt, n) = (1e-3, 0.01, 60_001);
        let mut rng = ChaCha8Rng::seed_from_u64(2024);
        let normal = Normal::new(0.0, sigma).unwrap();
        let p: Vec<Vector3<f64>> = (0..n).map(|_| Vector3::new(normal.sample(&mut rng), normal.sample(&mut rng), normal.sample(&mut rng))).collect();
        let maxwell = (8.0 / std::f64::consts::PI).sqrt();
        let sg_norm = (27_720.0f64 / 479_700_144.0).sqrt();
        let tr = Track::new(grid(n, dt), p.clone()).unwrap();
        let sg = mean_jerk(&tr, &JerkParams::default()).unwrap();
        let raw: f64 = p.windows(4).map(|w| ((w[3] - w[2] * 3.0 + w[1] * 3.0 - w[0]) / dt.powi(3)).norm()).sum::<f64>() / (n - 3) as f64;
        let sg_expected = sigma * sg_norm / dt.powi(3) * maxwell;
        let raw_expected = sigma * 20f64.sqrt() / dt.powi(3) * maxwell;
        assert!((sg / sg_expected - 1.0).abs() < 0.03, "sg {sg} vs {sg_expected}");
        assert!((raw / raw_expected - 1.0).abs() < 0.03, "raw {raw} vs {raw_expected}");
        assert!(((sg / raw) / (sg_norm / 20f64.sqrt()) - 1.0).abs() < 0.04, "ratio {}", sg / raw);
    }

    #[test]
    fn rejects_short_tracks_and_bad_params() {
        let tr = Track::new(grid(20, 0.01), vec![Vector3::zeros(); 20]).unwrap();
        assert_eq!(mean_jerk(&tr, &JerkParams::default()), Err(MetricsError::TooShort { needed: 21, got: 20 }));
        assert!(mean_jerk(&tr, &JerkParams { dt: 0.0, half_window: 10 }).is_err());
        assert!(mean_jerk(&tr, &JerkParams { dt: 0.01, half_window: 1 }).is_err());
    }
}
