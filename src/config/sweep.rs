//! A sweep file: base pipelines (files, or a set of generated scenes), the parameters to vary
//! (axes), how to pick points among them (strategy), what to minimise (objective), and for
//! `wespr tune` a held-out set of scenes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use super::source::{ConfigError, SourceFile};
use crate::plan::costmap::CostModel;
use crate::scene_family::Family;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepDoc {
    name: Spanned<String>,
    /// Pipeline files, relative to the sweep file.
    pipelines: Option<Spanned<Vec<Spanned<String>>>>,
    scenes: Option<Spanned<SceneSet>>,
    /// `"table.key" = value` applied to every base pipeline before the axes.
    #[serde(default)]
    set: BTreeMap<String, toml::Value>,
    axes: Spanned<BTreeMap<String, Spanned<AxisDoc>>>,
    #[serde(default)]
    strategy: Option<Spanned<StrategyDoc>>,
    objective: Spanned<ObjectiveDoc>,
    /// `wespr tune`: the held-out scenes the chosen setting is judged on.
    test: Option<Spanned<SceneSet>>,
    #[serde(default)]
    output: Option<OutputDoc>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum AxisDoc {
    Values(Vec<toml::Value>),
    Range(RangeDoc),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RangeDoc {
    range: [f64; 2],
    #[serde(default)]
    log: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StrategyDoc {
    kind: StrategyKind,
    samples: Option<usize>,
    #[serde(default)]
    seed: u64,
    initial: Option<usize>,
    batch: Option<usize>,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StrategyKind {
    /// Every combination of the axes' values.
    #[default]
    Grid,
    /// `samples` points drawn independently: a value of a list, uniform (or log-uniform) in a range.
    Random,
    /// `samples` points, each axis cut into `samples` equal strata and every stratum used once.
    Lhs,
    /// Efficient global optimisation: a Latin hypercube of `initial` settings, then rounds of
    /// `batch` settings, each proposed by a Gaussian-process model of the objective fitted on
    /// every setting before it, until `samples` settings.
    Ego,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectiveDoc {
    minimise: Spanned<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct OutputDoc {
    dir: String,
}

/// Generated scenes (`wespr scenes generate`): `count` of each family, scenes `first ..
/// first + count` of the family's stream for `seed`, each run as its family's pipeline.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSet {
    pub families: Vec<Family>,
    pub count: usize,
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub first: usize,
    /// The generated pipelines' `[costmap] model`.
    #[serde(default = "default_model")]
    pub model: CostModel,
}

fn default_model() -> CostModel {
    CostModel::DragOffset
}

impl SceneSet {
    /// (family, index) of every scene, family by family.
    pub fn scenes(&self) -> impl Iterator<Item = (Family, usize)> + '_ {
        self.families.iter().flat_map(move |&f| (self.first..self.first + self.count).map(move |i| (f, i)))
    }
}

/// What a sweep's points are variations of.
#[derive(Debug, Clone, PartialEq)]
pub enum Bases {
    Pipelines(Vec<PathBuf>),
    Scenes(SceneSet),
}

/// One parameter the sweep varies.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// `table.key`, as `Pipeline::with` takes it.
    pub key: String,
    pub domain: Domain,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Domain {
    Values(Vec<toml::Value>),
    /// A continuous range, sampled uniformly (or uniformly in its logarithm).
    Range {
        lo: f64,
        hi: f64,
        log: bool,
    },
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct Strategy {
    pub kind: StrategyKind,
    /// Settings to draw (random, lhs), or to run in all (ego).
    pub samples: usize,
    pub seed: u64,
    /// Ego: the initial design's settings, and the settings each later round proposes.
    pub initial: usize,
    pub batch: usize,
}

impl Strategy {
    /// Ego's initial design when the file names none: ten settings per axis (Loeppky, Sacks &
    /// Welch 2009, "Choosing the sample size of a computer experiment", Technometrics 51(4)),
    /// but never more than half the budget, so the model proposes at least half, and at least
    /// one more than the axes, so the first model has a setting to spare.
    pub fn default_initial(samples: usize, axes: usize) -> usize {
        (10 * axes).min(samples / 2).max(axes + 1).min(samples)
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    pub name: String,
    pub path: PathBuf,
    pub bases: Bases,
    pub set: BTreeMap<String, toml::Value>,
    pub axes: Vec<Axis>,
    pub strategy: Strategy,
    /// The objective's text (parsed by `sweep::objective`).
    pub objective: String,
    pub test: Option<SceneSet>,
    /// Where results go: `<output dir>/<name>/`.
    pub out_dir: PathBuf,
}

impl Sweep {
    pub fn load(path: &Path) -> Result<Sweep, ConfigError> {
        let src = SourceFile::read(path)?;
        let doc: SweepDoc = src.parse()?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let name = doc.name.get_ref().clone();
        if !super::is_valid_name(&name) {
            return Err(src.error(Some(doc.name.span()), format!("sweep name {name:?} must be non-empty letters, digits, '-' or '_'")));
        }
        let bases = match (&doc.pipelines, &doc.scenes) {
            (Some(p), None) if p.get_ref().is_empty() => {
                return Err(src.error(Some(p.span()), "pipelines is empty; list pipeline files, e.g. pipelines = [\"env2.toml\"]"));
            }
            (Some(p), None) => Bases::Pipelines(
                p.get_ref()
                    .iter()
                    .map(|f| {
                        let file = dir.join(f.get_ref());
                        if file.is_file() {
                            Ok(file)
                        } else {
                            Err(src.error(Some(f.span()), format!("pipeline file {} does not exist", file.display())))
                        }
                    })
                    .collect::<Result<_, _>>()?,
            ),
            (None, Some(s)) => Bases::Scenes(check_scene_set(&src, s, "scenes")?),
            _ => {
                return Err(src.error(
                    Some(doc.name.span()),
                    "a sweep needs exactly one of `pipelines = [\"env2.toml\"]` or a `[scenes]` table (families, count, seed)",
                ));
            }
        };
        if doc.axes.get_ref().is_empty() {
            return Err(
                src.error(Some(doc.axes.span()), "[axes] is empty; vary at least one parameter, e.g. \"costmap.w_offset\" = [1.0, 4.0, 16.0]")
            );
        }
        let mut axes = Vec::new();
        for (key, axis) in doc.axes.get_ref() {
            let err = |m: String| src.error(Some(axis.span()), format!("[axes] {key:?}: {m}"));
            if doc.set.contains_key(key) {
                return Err(err("is also in [set]; a parameter is either fixed or varied".into()));
            }
            let domain = match axis.get_ref() {
                AxisDoc::Values(v) if v.is_empty() => return Err(err("has no values".into())),
                AxisDoc::Values(v) => Domain::Values(v.clone()),
                AxisDoc::Range(r) => {
                    let [lo, hi] = r.range;
                    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                        return Err(err(format!("range [{lo}, {hi}] must be two finite numbers, the lower first")));
                    }
                    if r.log && lo <= 0.0 {
                        return Err(err(format!("a log range must be positive; {lo} is not")));
                    }
                    Domain::Range { lo, hi, log: r.log }
                }
            };
            axes.push(Axis { key: key.clone(), domain });
        }
        let strategy = match &doc.strategy {
            None => Strategy::default(),
            Some(s) => check_strategy(&src, s, axes.len())?,
        };
        let axis_error = |axis: &Axis, message: String| src.error(Some(doc.axes.get_ref()[&axis.key].span()), message);
        match strategy.kind {
            StrategyKind::Grid => {
                if let Some(axis) = axes.iter().find(|a| matches!(a.domain, Domain::Range { .. })) {
                    return Err(axis_error(
                        axis,
                        format!(
                            "[axes] {:?} is a range, which a grid cannot enumerate; list its values or use [strategy] kind = \"random\" or \"lhs\"",
                            axis.key
                        ),
                    ));
                }
            }
            StrategyKind::Ego => {
                if let Some(axis) = axes.iter().find(|a| matches!(a.domain, Domain::Values(_))) {
                    return Err(axis_error(
                        axis,
                        format!(
                            "[axes] {:?} lists values, but ego models the objective over continuous ranges; give it a range, e.g. {{ range = [1.0, 64.0], log = true }}, or put a fixed value in [set]",
                            axis.key
                        ),
                    ));
                }
            }
            StrategyKind::Random | StrategyKind::Lhs => {}
        }
        let test = match &doc.test {
            None => None,
            Some(t) => {
                let test = check_scene_set(&src, t, "test")?;
                if let Bases::Scenes(train) = &bases
                    && let Some((f, i)) = test.scenes().find(|s| train.seed == test.seed && train.scenes().any(|t| t == *s))
                {
                    return Err(src.error(
                        Some(t.span()),
                        format!(
                            "[test] shares scene {}-{i:03} (seed {}) with [scenes]; a held-out set must not; give it another seed or `first`",
                            f.name(),
                            test.seed
                        ),
                    ));
                }
                Some(test)
            }
        };
        let out_dir = dir.join(doc.output.as_ref().map_or("sweeps", |o| o.dir.as_str())).join(&name);
        Ok(Sweep {
            name,
            path: path.to_owned(),
            bases,
            set: doc.set,
            axes,
            strategy,
            objective: doc.objective.get_ref().minimise.get_ref().clone(),
            test,
            out_dir,
        })
    }
}

fn check_strategy(src: &SourceFile, s: &Spanned<StrategyDoc>, axes: usize) -> Result<Strategy, ConfigError> {
    let d = s.get_ref();
    let err = |m: &str| Err(src.error(Some(s.span()), format!("[strategy] {m}")));
    if d.kind != StrategyKind::Ego && (d.initial.is_some() || d.batch.is_some()) {
        return err("initial and batch apply to kind = \"ego\" only");
    }
    match (d.kind, d.samples) {
        (StrategyKind::Grid, Some(_)) => err("a grid takes every combination; samples applies to random, lhs and ego only"),
        (StrategyKind::Random | StrategyKind::Lhs, None | Some(0)) => err("random and lhs need samples ≥ 1, e.g. samples = 16"),
        (StrategyKind::Ego, None | Some(0..=2)) => {
            err("ego needs samples ≥ 3 (the initial design and at least one proposed setting), e.g. samples = 16")
        }
        (StrategyKind::Ego, Some(samples)) => {
            let initial = d.initial.unwrap_or_else(|| Strategy::default_initial(samples, axes));
            if initial < 2 || initial >= samples {
                return err(&format!(
                    "ego's initial design of {initial} settings must be at least 2 (a model needs two) and fewer than samples = {samples}"
                ));
            }
            if d.batch == Some(0) {
                return err("batch is the settings each round proposes; it must be at least 1");
            }
            Ok(Strategy { kind: StrategyKind::Ego, samples, seed: d.seed, initial, batch: d.batch.unwrap_or(1) })
        }
        (kind, samples) => Ok(Strategy { kind, samples: samples.unwrap_or(0), seed: d.seed, ..Strategy::default() }),
    }
}

fn check_scene_set(src: &SourceFile, set: &Spanned<SceneSet>, table: &str) -> Result<SceneSet, ConfigError> {
    let s = set.get_ref();
    if s.families.is_empty() || s.count == 0 {
        return Err(src.error(Some(set.span()), format!("[{table}] needs families and count ≥ 1, e.g. families = [\"random\"], count = 50")));
    }
    Ok(s.clone())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str) -> Result<Sweep, ConfigError> {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("env.toml"), "").unwrap();
        let path = dir.path().join("sweep.toml");
        std::fs::write(&path, text).unwrap();
        Sweep::load(&path)
    }

    const HEAD: &str = "name = \"s\"\n[scenes]\nfamilies = [\"random\"]\ncount = 3\n[objective]\nminimise = \"displacement.wespr.max_dev_m\"\n";

    #[test]
    fn a_scene_set_sweep_loads_with_its_axes_and_a_disjoint_test_set() {
        let s = load(&format!(
            "{HEAD}[axes]\n\"costmap.w_offset\" = {{ range = [0.5, 32.0], log = true }}\n\"costmap.buffer_m\" = [0.03, 0.05]\n\
             [strategy]\nkind = \"lhs\"\nsamples = 8\n[test]\nfamilies = [\"random\"]\ncount = 3\nfirst = 3\n"
        ))
        .unwrap();
        assert_eq!(s.axes.len(), 2);
        assert_eq!(s.axes[1].domain, Domain::Range { lo: 0.5, hi: 32.0, log: true });
        assert_eq!(s.strategy, Strategy { kind: StrategyKind::Lhs, samples: 8, ..Strategy::default() });
        assert!(s.out_dir.ends_with("sweeps/s"));
        let Bases::Scenes(set) = &s.bases else { panic!("{s:?}") };
        assert_eq!(set.scenes().collect::<Vec<_>>(), vec![(Family::Random, 0), (Family::Random, 1), (Family::Random, 2)]);
    }

    const RANGE: &str = "[axes]\n\"costmap.w_offset\" = { range = [1.0, 64.0], log = true }\n";

    #[test]
    fn an_ego_strategy_defaults_its_initial_design_and_batch() {
        let s = load(&format!("{HEAD}{RANGE}[strategy]\nkind = \"ego\"\nsamples = 30\nseed = 2\n")).unwrap();
        assert_eq!(s.strategy, Strategy { kind: StrategyKind::Ego, samples: 30, seed: 2, initial: 10, batch: 1 });
        let s = load(&format!("{HEAD}{RANGE}[strategy]\nkind = \"ego\"\nsamples = 8\ninitial = 3\nbatch = 2\n")).unwrap();
        assert_eq!((s.strategy.initial, s.strategy.batch), (3, 2));
        assert_eq!(Strategy::default_initial(8, 1), 4, "half the budget when 10 per axis is more");
        assert_eq!(Strategy::default_initial(5, 2), 3, "one more than the axes when half the budget is fewer");
    }

    #[test]
    fn bad_sweeps_are_refused_with_the_fix() {
        let cases = [
            (format!("{HEAD}[axes]\n"), "vary at least one parameter"),
            (format!("{HEAD}[axes]\n\"costmap.w_offset\" = {{ range = [4.0, 1.0] }}\n"), "the lower first"),
            (format!("{HEAD}[axes]\n\"costmap.w_offset\" = {{ range = [0.0, 1.0], log = true }}\n"), "log range must be positive"),
            (format!("{HEAD}[axes]\n\"costmap.w_offset\" = {{ range = [1.0, 2.0] }}\n"), "a grid cannot enumerate"),
            (format!("{HEAD}[axes]\n\"costmap.w_offset\" = [1.0]\n[strategy]\nkind = \"random\"\n"), "need samples"),
            (format!("{HEAD}[axes]\n\"costmap.w_offset\" = [1.0, 2.0]\n[strategy]\nkind = \"ego\"\nsamples = 8\n"), "give it a range"),
            (format!("{HEAD}{RANGE}[strategy]\nkind = \"ego\"\nsamples = 8\ninitial = 8\n"), "fewer than samples = 8"),
            (format!("{HEAD}{RANGE}[strategy]\nkind = \"ego\"\nsamples = 2\n"), "ego needs samples ≥ 3"),
            (format!("{HEAD}{RANGE}[strategy]\nkind = \"ego\"\nsamples = 8\nbatch = 0\n"), "at least 1"),
            (format!("{HEAD}{RANGE}[strategy]\nkind = \"lhs\"\nsamples = 8\nbatch = 2\n"), "apply to kind"),
            (format!("{HEAD}[set]\n\"costmap.w_offset\" = 2.0\n[axes]\n\"costmap.w_offset\" = [1.0]\n"), "either fixed or varied"),
            (
                format!("{HEAD}[axes]\n\"costmap.w_offset\" = [1.0]\n[test]\nfamilies = [\"random\"]\ncount = 2\nfirst = 2\n"),
                "shares scene random-002",
            ),
            (format!("{}[axes]\n\"costmap.w_offset\" = [1.0]\n", HEAD.replacen('\n', "\npipelines = [\"env.toml\"]\n", 1)), "exactly one of"),
        ];
        for (text, expected) in cases {
            let err = load(&text).unwrap_err().to_string();
            assert!(err.contains(expected), "{expected:?} not in: {err}");
        }
    }
}
