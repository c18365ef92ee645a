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
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StrategyKind {
    /// Every combination of the axes' values.
    Grid,
    /// `samples` points drawn independently: a value of a list, uniform (or log-uniform) in a range.
    Random,
    /// `samples` points, each axis cut into `samples` equal strata and every stratum used once.
    Lhs,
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

#[derive(Debug, Clone, PartialEq)]
pub struct Strategy {
    pub kind: StrategyKind,
    /// Points to draw (random, lhs).
    pub samples: usize,
    pub seed: u64,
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
            None => Strategy { kind: StrategyKind::Grid, samples: 0, seed: 0 },
            Some(s) => {
                let d = s.get_ref();
                match (d.kind, d.samples) {
                    (StrategyKind::Grid, Some(_)) => {
                        return Err(src.error(Some(s.span()), "[strategy] a grid takes every combination; samples applies to random and lhs only"));
                    }
                    (StrategyKind::Random | StrategyKind::Lhs, None | Some(0)) => {
                        return Err(src.error(Some(s.span()), "[strategy] random and lhs need samples ≥ 1, e.g. samples = 16"));
                    }
                    (kind, samples) => Strategy { kind, samples: samples.unwrap_or(0), seed: d.seed },
                }
            }
        };
        if strategy.kind == StrategyKind::Grid
            && let Some(axis) = axes.iter().find(|a| matches!(a.domain, Domain::Range { .. }))
        {
            let span = doc.axes.get_ref()[&axis.key].span();
            return Err(src.error(
                Some(span),
                format!(
                    "[axes] {:?} is a range, which a grid cannot enumerate; list its values or use [strategy] kind = \"random\" or \"lhs\"",
                    axis.key
                ),
            ));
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
        assert_eq!(s.strategy, Strategy { kind: StrategyKind::Lhs, samples: 8, seed: 0 });
        assert!(s.out_dir.ends_with("sweeps/s"));
        let Bases::Scenes(set) = &s.bases else { panic!("{s:?}") };
        assert_eq!(set.scenes().collect::<Vec<_>>(), vec![(Family::Random, 0), (Family::Random, 1), (Family::Random, 2)]);
    }

    #[test]
    fn bad_sweeps_are_refused_with_the_fix() {
        let cases = [
            (format!("{HEAD}[axes]\n"), "vary at least one parameter"),
            (format!("{HEAD}[axes]\n\"costmap.w_offset\" = {{ range = [4.0, 1.0] }}\n"), "the lower first"),
            (format!("{HEAD}[axes]\n\"costmap.w_offset\" = {{ range = [0.0, 1.0], log = true }}\n"), "log range must be positive"),
            (format!("{HEAD}[axes]\n\"costmap.w_offset\" = {{ range = [1.0, 2.0] }}\n"), "a grid cannot enumerate"),
            (format!("{HEAD}[axes]\n\"costmap.w_offset\" = [1.0]\n[strategy]\nkind = \"random\"\n"), "need samples"),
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
