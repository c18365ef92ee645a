//! A sweep's settings: the axes' values combined by its strategy. Pure and seeded: a sweep
//! file gives the same settings, in the same order, on every machine.

use std::collections::BTreeMap;

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::sweep::{Axis, Domain, Strategy, StrategyKind};

/// One combination of axis values: `table.key` → value, as `Pipeline::with` takes it.
pub type Setting = BTreeMap<String, toml::Value>;

/// Sampled numbers keep this many significant digits, so tables and the tuned fragment read
/// cleanly (a weight known to 1e-4 of itself is past what a sweep can resolve).
const SIGNIFICANT: i32 = 4;

/// The strategy's settings; for ego, its initial design (the rounds add the rest).
pub fn settings(axes: &[Axis], strategy: &Strategy) -> Vec<Setting> {
    let mut rng = ChaCha8Rng::seed_from_u64(strategy.seed);
    match strategy.kind {
        StrategyKind::Grid => grid(axes),
        StrategyKind::Random => {
            (0..strategy.samples).map(|_| axes.iter().map(|a| (a.key.clone(), at(&a.domain, rng.random::<f64>()))).collect()).collect()
        }
        StrategyKind::Lhs => latin_hypercube(axes, strategy.samples, &mut rng),
        StrategyKind::Ego => latin_hypercube(axes, strategy.initial, &mut rng),
    }
}

/// `n` settings: each axis's n strata in a random order, a uniform draw inside each.
fn latin_hypercube(axes: &[Axis], n: usize, rng: &mut ChaCha8Rng) -> Vec<Setting> {
    let columns: Vec<Vec<toml::Value>> = axes
        .iter()
        .map(|a| {
            let mut strata: Vec<usize> = (0..n).collect();
            strata.shuffle(rng);
            strata.into_iter().map(|k| at(&a.domain, (k as f64 + rng.random::<f64>()) / n as f64)).collect()
        })
        .collect();
    (0..n).map(|i| axes.iter().zip(&columns).map(|(a, c)| (a.key.clone(), c[i].clone())).collect()).collect()
}

/// Every combination of the axes' values, the last axis varying fastest.
fn grid(axes: &[Axis]) -> Vec<Setting> {
    axes.iter().fold(vec![Setting::new()], |settings, axis| {
        let Domain::Values(values) = &axis.domain else { unreachable!("the sweep file's check refuses ranges in a grid") };
        settings.iter().flat_map(|s| values.iter().map(move |v| s.clone().into_iter().chain([(axis.key.clone(), v.clone())]).collect())).collect()
    })
}

/// The value at quantile `u` ∈ [0, 1) of a domain.
pub(super) fn at(domain: &Domain, u: f64) -> toml::Value {
    match domain {
        Domain::Values(values) => values[((u * values.len() as f64) as usize).min(values.len() - 1)].clone(),
        Domain::Range { lo, hi, log: false } => toml::Value::Float(round(lo + u * (hi - lo))),
        Domain::Range { lo, hi, log: true } => toml::Value::Float(round((lo.ln() + u * (hi.ln() - lo.ln())).exp())),
    }
}

/// Where a range's value lies in it, in [0, 1] (in the logarithm for a log range): `at`'s inverse.
pub(super) fn quantile(lo: f64, hi: f64, log: bool, v: f64) -> f64 {
    if log { (v.ln() - lo.ln()) / (hi.ln() - lo.ln()) } else { (v - lo) / (hi - lo) }
}

fn round(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let scale = 10f64.powi(SIGNIFICANT - 1 - v.abs().log10().floor() as i32);
    (v * scale).round() / scale
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(key: &str, domain: Domain) -> Axis {
        Axis { key: key.into(), domain }
    }

    fn floats(settings: &[Setting], key: &str) -> Vec<f64> {
        settings.iter().map(|s| s[key].as_float().or_else(|| s[key].as_integer().map(|i| i as f64)).unwrap()).collect()
    }

    #[test]
    fn a_grid_is_every_combination_in_order() {
        let axes = [
            axis("costmap.model", Domain::Values(vec!["original".into(), "drag_offset".into()])),
            axis("costmap.w_offset", Domain::Values(vec![1.into(), 2.into(), 4.into()])),
        ];
        let s = settings(&axes, &Strategy::default());
        assert_eq!(s.len(), 6);
        assert_eq!(s[0]["costmap.model"].as_str(), Some("original"));
        assert_eq!(floats(&s, "costmap.w_offset"), [1.0, 2.0, 4.0, 1.0, 2.0, 4.0]);
    }

    /// Latin hypercube: each of the n equal strata of every axis holds exactly one point (in
    /// the logarithm for a log axis), and a seed gives the same points.
    #[test]
    fn a_latin_hypercube_fills_every_stratum_once() {
        let n = 10;
        let axes = [axis("a", Domain::Range { lo: 0.0, hi: 1.0, log: false }), axis("b", Domain::Range { lo: 1.0, hi: 1000.0, log: true })];
        let strategy = Strategy { kind: StrategyKind::Lhs, samples: n, seed: 3, ..Strategy::default() };
        let s = settings(&axes, &strategy);
        assert_eq!(s, settings(&axes, &strategy));
        assert_ne!(s, settings(&axes, &Strategy { seed: 4, ..strategy.clone() }));
        let strata = |values: Vec<f64>, f: fn(f64) -> f64| {
            let mut k: Vec<usize> = values.into_iter().map(|v| (f(v) * n as f64).floor() as usize).collect();
            k.sort();
            k
        };
        assert_eq!(strata(floats(&s, "a"), |v| v), (0..n).collect::<Vec<_>>());
        assert_eq!(strata(floats(&s, "b"), |v| v.log10() / 3.0), (0..n).collect::<Vec<_>>());
    }

    #[test]
    fn random_points_stay_in_their_domain_with_four_significant_digits() {
        let axes = [axis("a", Domain::Range { lo: 0.5, hi: 32.0, log: true }), axis("b", Domain::Values(vec![0.03.into(), 0.05.into()]))];
        let s = settings(&axes, &Strategy { kind: StrategyKind::Random, samples: 200, ..Strategy::default() });
        let a = floats(&s, "a");
        assert!(a.iter().all(|v| (0.5..=32.0).contains(v) && (round(*v) - v).abs() == 0.0));
        assert!(a.iter().filter(|v| **v < 4.0).count() > 80, "log-uniform: half the draws below the geometric mean 4");
        assert!(floats(&s, "b").iter().all(|v| *v == 0.03 || *v == 0.05));
        assert_eq!(round(1.234_567), 1.235);
        assert_eq!(round(0.000123456), 0.0001235);
    }
}
