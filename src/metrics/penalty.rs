//! Wind-induced penalty P(M) = (M_wind − M_nowind)/M_nowind × 100 % (SPEC §7), for any per-trial metric M
//! (deviation, jerk, energy, duration …): the formula the original's text prints. Its figures are a
//! different quantity, [`displacement_penalty`].
//!
//! Two aggregations over the trials are provided because they answer different questions and can disagree:
//! the ratio of means weights trials by their size (one long, costly trial dominates); the mean of paired
//! ratios weights every trial equally and uses the Wind/No-Wind pairing of trial k.

/// (m_wind − m_nowind)/m_nowind × 100; `None` when m_nowind = 0.
pub fn penalty_percent(m_wind: f64, m_nowind: f64) -> Option<f64> {
    if m_nowind == 0.0 { None } else { Some((m_wind - m_nowind) / m_nowind * 100.0) }
}

/// Ratio of means: (mean(wind) / mean(nowind) − 1) × 100. The two samples need not be paired or equally
/// long. `None` if either is empty or mean(nowind) = 0.
pub fn penalty_ratio_of_means(wind: &[f64], nowind: &[f64]) -> Option<f64> {
    if wind.is_empty() || nowind.is_empty() {
        return None;
    }
    let mw = wind.iter().sum::<f64>() / wind.len() as f64;
    let mn = nowind.iter().sum::<f64>() / nowind.len() as f64;
    penalty_percent(mw, mn)
}

/// Mean of paired ratios: mean over trials k of [`penalty_percent`](wind_k, nowind_k), from
/// `(wind, nowind)` pairs (pairing by construction). `None` if empty or any trial's no-wind value is 0 —
/// an undefined trial is reported, not silently dropped.
pub fn penalty_mean_of_paired_ratios(pairs: &[(f64, f64)]) -> Option<f64> {
    if pairs.is_empty() {
        return None;
    }
    let mut sum = 0.0;
    for &(w, n) in pairs {
        sum += penalty_percent(w, n)?;
    }
    Some(sum / pairs.len() as f64)
}

/// The original's penalty figures: the mean Wind-vs-No-Wind displacement Δ_p of a tracking
/// metric over the mean No-Wind tracking error of the same metric, × 100 (SPEC §7: each of its 18
/// figures is Δ_p / M_nowind from its mean table, within 0.3 pp). `None` if either sample is
/// empty or the mean No-Wind error is 0.
pub fn displacement_penalty(displacements: &[f64], nowind: &[f64]) -> Option<f64> {
    if displacements.is_empty() || nowind.is_empty() {
        return None;
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let calm = mean(nowind);
    if calm == 0.0 { None } else { Some(mean(displacements) / calm * 100.0) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_originals_penalty_is_displacement_over_calm_error() {
        // SPEC §7's check: E1 Base Max Dev, Δ 0.199 m over No Wind 0.386 m = 51.6 % (the paper
        // prints 51.5 %), where the printed formula would give 25.1 % from its Wind 0.483 m.
        let p = displacement_penalty(&[0.199], &[0.386]).unwrap();
        assert!((p - 51.55).abs() < 0.01, "{p}");
        assert!((penalty_percent(0.483, 0.386).unwrap() - 25.1).abs() < 0.05);
        // Means first: Δ (0.1 + 0.3)/2 over calm (0.2 + 0.6)/2.
        assert!((displacement_penalty(&[0.1, 0.3], &[0.2, 0.6]).unwrap() - 50.0).abs() < 1e-9);
        assert_eq!(displacement_penalty(&[0.1], &[0.0]), None);
        assert_eq!(displacement_penalty(&[], &[0.2]), None);
    }

    #[test]
    fn single_penalty_by_hand() {
        assert_eq!(penalty_percent(1.5, 1.0), Some(50.0));
        assert_eq!(penalty_percent(0.75, 1.0), Some(-25.0));
        assert_eq!(penalty_percent(1.0, 0.0), None);
    }

    #[test]
    fn aggregations_differ_by_hand() {
        // Trials (wind, nowind) = (2, 1), (4, 4).
        // Ratio of means: mean 3 vs 2.5 → 3/2.5 − 1 = 20 %. Paired: 100 % and 0 % → 50 %.
        let (w, n) = ([2.0, 4.0], [1.0, 4.0]);
        assert!((penalty_ratio_of_means(&w, &n).unwrap() - 20.0).abs() < 1e-12);
        assert_eq!(penalty_mean_of_paired_ratios(&[(2.0, 1.0), (4.0, 4.0)]), Some(50.0));
    }

    #[test]
    fn zero_denominators_are_none() {
        assert_eq!(penalty_ratio_of_means(&[1.0, 2.0], &[0.0, 0.0]), None);
        assert_eq!(penalty_ratio_of_means(&[], &[1.0]), None);
        assert_eq!(penalty_mean_of_paired_ratios(&[(1.0, 1.0), (2.0, 0.0)]), None);
        assert_eq!(penalty_mean_of_paired_ratios(&[]), None);
        // Means of ±1 cancel to 0 → None, even though each trial is defined.
        assert_eq!(penalty_ratio_of_means(&[1.0, 1.0], &[1.0, -1.0]), None);
    }
}
