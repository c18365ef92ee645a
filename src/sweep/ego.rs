//! The model-based strategy (`kind = "ego"`): efficient global optimisation (Jones, Schonlau &
//! Welch 1998) through egobox-ego. After the initial design, each round fits a Gaussian process
//! to every setting's mean objective so far and proposes the settings of highest expected
//! improvement. A round is recorded in `<out>/rounds/<r>.json` before any of its points runs and
//! is never proposed again, so the sweep's points keep fixed numbers: a resumed sweep, a single
//! `--point K` and a cluster's tasks all see the same settings.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use egobox_ego::{EgorServiceBuilder, InfillStrategy};
use ndarray::Array2;
use serde::{Deserialize, Serialize};

use super::sample::{Setting, at, quantile};
use crate::config::sweep::{Axis, Domain, Sweep};
use crate::store::write_new;

/// A setting the model was fitted on, with its mean objective over the bases.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Observed {
    pub setting: Setting,
    pub objective: f64,
}

/// One round as its file records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Round {
    /// 1 for the first round after the initial design.
    pub round: usize,
    pub fitted_on: Vec<Observed>,
    /// Empty when the model proposes only settings already run: the search has converged.
    pub proposed: Vec<Setting>,
}

pub(super) fn rounds_dir(sweep: &Sweep) -> PathBuf {
    sweep.out_dir.join("rounds")
}

fn round_file(sweep: &Sweep, round: usize) -> PathBuf {
    rounds_dir(sweep).join(format!("{round:03}.json"))
}

/// The rounds recorded so far, in order, each checked against the sweep: its settings lie in
/// the axes' ranges and it was fitted on settings proposed before it (`earlier`: the initial
/// design; the rounds' own settings are added as they are read).
pub fn recorded(sweep: &Sweep, initial: &[Setting]) -> Result<Vec<Round>> {
    let mut rounds = Vec::new();
    let mut earlier = initial.to_vec();
    loop {
        let path = round_file(sweep, rounds.len() + 1);
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(rounds),
            Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
        };
        let round: Round = serde_json::from_slice(&bytes).with_context(|| format!("{}: not a round of sweep proposals", path.display()))?;
        let foreign = round.round != rounds.len() + 1
            || round.fitted_on.iter().any(|o| !earlier.contains(&o.setting))
            || round.proposed.iter().any(|s| !in_domain(&sweep.axes, s));
        if foreign {
            bail!(
                "{} holds a round of another definition of sweep {:?} (its settings are not this sweep's); start over with --restart",
                path.display(),
                sweep.name
            );
        }
        earlier.extend(round.proposed.iter().cloned());
        let converged = round.proposed.is_empty();
        rounds.push(round);
        if converged {
            return Ok(rounds);
        }
    }
}

fn in_domain(axes: &[Axis], setting: &Setting) -> bool {
    setting.len() == axes.len()
        && axes.iter().all(|a| match (&a.domain, setting.get(&a.key).and_then(toml::Value::as_float)) {
            (Domain::Range { lo, hi, .. }, Some(v)) => (*lo..=*hi).contains(&v),
            _ => false,
        })
}

/// Records `round` unless another process recorded that round first; the round that holds.
pub fn record(sweep: &Sweep, round: Round) -> Result<Round> {
    let path = round_file(sweep, round.round);
    if write_new(&path, &serde_json::to_vec_pretty(&round)?)? {
        return Ok(round);
    }
    let bytes = std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_slice(&bytes).with_context(|| format!("{}: not a round of sweep proposals", path.display()))
}

/// Up to `count` new settings of highest expected improvement after `observed`, none equal to
/// a setting in `known` (a proposal that rounds to a setting already run is dropped). The
/// model works on the unit cube (each axis's quantile, in the logarithm for a log range) and
/// runs on one thread: its multistart keeps the first of equal optima, so a seed gives the
/// same proposals whatever the thread count.
pub fn propose(axes: &[Axis], seed: u64, observed: &[Observed], count: usize, known: &[Setting]) -> Result<Vec<Setting>> {
    if observed.len() < 2 {
        bail!("ego needs the objective of at least 2 settings to fit its model; it has {}", observed.len());
    }
    let ranges: Vec<(f64, f64, bool)> = axes
        .iter()
        .map(|a| match a.domain {
            Domain::Range { lo, hi, log } => Ok((lo, hi, log)),
            Domain::Values(_) => bail!("axis {:?} lists values; ego needs ranges", a.key),
        })
        .collect::<Result<_>>()?;
    let mut x = Array2::zeros((observed.len(), axes.len()));
    for (i, o) in observed.iter().enumerate() {
        for (j, (a, &(lo, hi, log))) in axes.iter().zip(&ranges).enumerate() {
            let v = o.setting.get(&a.key).and_then(toml::Value::as_float).with_context(|| format!("setting without a number for {:?}", a.key))?;
            x[[i, j]] = quantile(lo, hi, log, v);
        }
    }
    let y = Array2::from_shape_fn((observed.len(), 1), |(i, _)| observed[i].objective);
    let limits = Array2::from_shape_fn((axes.len(), 2), |(_, k)| k as f64);
    let egor = EgorServiceBuilder::optimize()
        .configure(|c| c.infill_strategy(InfillStrategy::LogEI).configure_qei(|q| q.batch(count)).seed(seed))
        .min_within(&limits)
        .context("cannot configure the ego model")?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let suggested = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| pool.install(|| egor.suggest(&x, &y))))
        .map_err(|_| anyhow::anyhow!("the ego model could not be fitted to the objectives of {} settings", observed.len()))?;
    let mut proposed: Vec<Setting> = Vec::new();
    for row in suggested.rows() {
        let setting: Setting = axes.iter().zip(row).map(|(a, &u)| (a.key.clone(), at(&a.domain, u.clamp(0.0, 1.0)))).collect();
        if !known.contains(&setting) && !proposed.contains(&setting) {
            proposed.push(setting);
        }
    }
    proposed.truncate(count);
    Ok(proposed)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axes() -> Vec<Axis> {
        vec![
            Axis { key: "a.x1".into(), domain: Domain::Range { lo: -5.0, hi: 10.0, log: false } },
            Axis { key: "a.x2".into(), domain: Domain::Range { lo: 0.0, hi: 15.0, log: false } },
        ]
    }

    /// Branin–Hoo on [-5, 10] × [0, 15]; its global minimum is 0.397887 at three points
    /// (Dixon & Szegő 1978, "The global optimisation problem: an introduction", Towards Global
    /// Optimisation 2; the value as tabulated by Jones, Schonlau & Welch 1998).
    fn branin(s: &Setting) -> f64 {
        use std::f64::consts::PI;
        let (x1, x2) = (s["a.x1"].as_float().unwrap(), s["a.x2"].as_float().unwrap());
        let b = 5.1 / (4.0 * PI * PI);
        (x2 - b * x1 * x1 + 5.0 / PI * x1 - 6.0).powi(2) + 10.0 * (1.0 - 1.0 / (8.0 * PI)) * x1.cos() + 10.0
    }

    fn search(seed: u64, initial: usize, rounds: usize, batch: usize) -> Vec<Observed> {
        let strategy =
            crate::config::sweep::Strategy { kind: crate::config::sweep::StrategyKind::Ego, samples: initial + rounds * batch, seed, initial, batch };
        let mut observed: Vec<Observed> =
            super::super::sample::settings(&axes(), &strategy).into_iter().map(|s| Observed { objective: branin(&s), setting: s }).collect();
        for round in 0..rounds {
            let known: Vec<Setting> = observed.iter().map(|o| o.setting.clone()).collect();
            let proposed = propose(&axes(), seed + round as u64, &observed, batch, &known).unwrap();
            assert!(proposed.len() <= batch && proposed.iter().all(|s| in_domain(&axes(), s) && !known.contains(s)), "{proposed:?}");
            observed.extend(proposed.into_iter().map(|s| Observed { objective: branin(&s), setting: s }));
        }
        observed
    }

    fn best(observed: &[Observed]) -> f64 {
        observed.iter().map(|o| o.objective).fold(f64::INFINITY, f64::min)
    }

    /// Twelve proposals after an initial design of eight come within 5 % of Branin's known
    /// minimum, where the initial design alone is far from it; the same seed gives the same
    /// settings.
    #[test]
    fn ego_finds_the_branin_minimum_from_a_small_design() {
        let observed = search(1, 8, 12, 1);
        let initial = best(&observed[..8]);
        assert!(initial > 1.0, "the initial design alone is already near the minimum ({initial}); the test shows nothing");
        let found = best(&observed);
        assert!(found < 0.397887 * 1.05, "best after 20 settings {found}, the minimum is 0.397887");
        assert_eq!(observed, search(1, 8, 12, 1), "one seed, one search");
    }

    /// A batch round proposes several distinct settings at once (kriging believer).
    #[test]
    fn a_batch_round_proposes_distinct_settings() {
        let observed = search(3, 6, 2, 3);
        assert!(observed.len() > 8, "two rounds of 3 proposed {} settings", observed.len() - 6);
    }

    #[test]
    fn a_model_needs_two_settings() {
        let one = [Observed { setting: [("a.x1".into(), 0.0.into()), ("a.x2".into(), 1.0.into())].into(), objective: 1.0 }];
        let err = propose(&axes(), 0, &one, 1, &[]).unwrap_err().to_string();
        assert!(err.contains("at least 2 settings"), "{err}");
    }
}
