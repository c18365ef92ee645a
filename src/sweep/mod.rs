//! Sweeps: a sweep file's settings (its axes combined by its strategy) applied to each base
//! pipeline, every point a pipeline run through one store up to its metrics, so points that
//! differ only downstream of the field share it. Each finished point leaves a result file in
//! `<out>/points/`, written atomically, which is all a resumed sweep (or a cluster's collect
//! job) needs: a point is done exactly when its file is there.

pub mod ego;
pub mod objective;
pub mod sample;
pub mod slurm;
pub mod tune;

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

use crate::artifact::Artifact;
use crate::artifact::metrics::MetricsSummary;
use crate::artifact::sweep::SweepRow;
use crate::config::Pipeline;
use crate::config::sweep::{Bases, SceneSet, StrategyKind, Sweep};
use crate::report::sweep::SweepSummary;
use crate::run::Session;
use crate::scene_family::{generate, pipeline_toml};
use crate::store::runs::Outcome;
use crate::store::write_atomic;
use objective::{Figure, Objective};
use sample::Setting;

/// The last stage a point runs: a sweep compares metrics, so it publishes no reports.
pub const LAST_STAGE: &str = "metrics";

/// One point: a setting on a base pipeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub index: usize,
    pub setting: usize,
    pub base: String,
    pub params: Setting,
}

/// A sweep made concrete: its base pipelines (the sweep's `[set]` applied), its settings and
/// its points, setting-major (point = setting × bases + base). An ego sweep's settings are its
/// initial design and the rounds recorded so far; [`Plan::advance`] adds the next.
pub struct Plan {
    pub sweep: Sweep,
    pub objective: Objective,
    pub bases: Vec<Pipeline>,
    pub settings: Vec<Setting>,
    pub points: Vec<Point>,
    pub rounds: Vec<ego::Round>,
}

/// A point's run failed: what the point's `.failed` file says.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    pub point: Point,
    pub error: String,
}

/// Where a sweep's points stand.
#[derive(Debug, Default)]
pub struct Progress {
    pub done: Vec<SweepRow>,
    pub failed: Vec<Failure>,
    /// Neither done nor failed (not started, running, or killed).
    pub pending: Vec<usize>,
}

impl Plan {
    /// Generates the scene set's pipelines into `<out>/scenes/` (same bytes every time), loads
    /// the bases with the session's options and checks every setting against every base, so a
    /// bad parameter stops the sweep before anything runs.
    pub fn new(sweep: &Sweep, session: &Session) -> Result<Plan> {
        let mut plan = Plan::with_settings(sweep, session, sample::settings(&sweep.axes, &sweep.strategy))?;
        if sweep.strategy.kind == StrategyKind::Ego {
            for round in ego::recorded(sweep, &plan.settings)? {
                plan.add_settings(round.proposed.clone())?;
                plan.rounds.push(round);
            }
        }
        Ok(plan)
    }

    /// [`Plan::new`] with the settings given rather than sampled from the axes.
    pub fn with_settings(sweep: &Sweep, session: &Session, settings: Vec<Setting>) -> Result<Plan> {
        let objective =
            Objective::parse(&sweep.objective).map_err(anyhow::Error::msg).with_context(|| format!("{}: [objective]", sweep.path.display()))?;
        let files = match &sweep.bases {
            Bases::Pipelines(files) => files.clone(),
            Bases::Scenes(set) => write_scene_set(set, &sweep.out_dir.join("scenes"))?,
        };
        let bases = files
            .iter()
            .map(|f| {
                session
                    .load(f)?
                    .with(&sweep.set)
                    .map_err(anyhow::Error::msg)
                    .with_context(|| format!("{}: [set] on {}", sweep.path.display(), f.display()))
            })
            .collect::<Result<Vec<_>>>()?;
        for (k, b) in bases.iter().enumerate() {
            if let Some(other) = bases[..k].iter().find(|o| o.name == b.name) {
                bail!("{}: two base pipelines are named {:?} ({} and {})", sweep.path.display(), b.name, other.path.display(), b.path.display());
            }
        }
        let mut plan = Plan { sweep: sweep.clone(), objective, bases, settings: vec![], points: vec![], rounds: vec![] };
        plan.add_settings(settings)?;
        Ok(plan)
    }

    /// Appends settings (and their points, checked on every base); the new points' indices.
    fn add_settings(&mut self, settings: Vec<Setting>) -> Result<Vec<usize>> {
        let first = self.points.len();
        for setting in settings {
            let s = self.settings.len();
            for base in &self.bases {
                base.with(&setting)
                    .map_err(anyhow::Error::msg)
                    .with_context(|| format!("{}: setting {s} on {}", self.sweep.path.display(), base.name))?;
                self.points.push(Point { index: self.points.len(), setting: s, base: base.name.clone(), params: setting.clone() });
            }
            self.settings.push(setting);
        }
        Ok((first..self.points.len()).collect())
    }

    /// Whether an ego sweep has settings left to propose.
    pub fn rounds_left(&self) -> bool {
        let s = &self.sweep.strategy;
        s.kind == StrategyKind::Ego && self.settings.len() < s.samples && self.rounds.last().is_none_or(|r| !r.proposed.is_empty())
    }

    /// An ego sweep's next round, once every setting so far has its results (`done`): the model
    /// fitted on each setting's mean objective proposes it and it is recorded before it runs.
    /// The new points (none when no round is left or the model proposes only settings already run).
    pub fn advance(&mut self, done: &[SweepRow]) -> Result<Vec<usize>> {
        if !self.rounds_left() {
            return Ok(vec![]);
        }
        let fitted_on: Vec<ego::Observed> = crate::report::sweep::settings(done)
            .into_iter()
            .filter_map(|r| r.objective.map(|objective| ego::Observed { setting: r.params, objective }))
            .collect();
        let strategy = &self.sweep.strategy;
        let number = self.rounds.len() + 1;
        let count = strategy.batch.min(strategy.samples - self.settings.len());
        let proposed = ego::propose(&self.sweep.axes, strategy.seed.wrapping_add(number as u64), &fitted_on, count, &self.settings)
            .with_context(|| format!("sweep {:?}, round {number}", self.sweep.name))?;
        let round = ego::record(&self.sweep, ego::Round { round: number, fitted_on, proposed })?;
        let points = self.add_settings(round.proposed.clone())?;
        self.rounds.push(round);
        Ok(points)
    }

    /// The point's pipeline: its base with its setting, named `<sweep>-s<setting>-<base>`.
    pub fn pipeline(&self, point: &Point) -> Result<Pipeline> {
        let base = self.bases.iter().find(|b| b.name == point.base).expect("points name their plan's bases");
        base.variant(&format!("{}-s{:03}-{}", self.sweep.name, point.setting, base.name), &point.params).map_err(anyhow::Error::msg)
    }

    /// Points in the order they can run: each base's first setting (they compute the fields),
    /// then the rest (which find their fields in the store). Two lists, so a cluster can make
    /// them two jobs, the second after the first.
    pub fn levels(&self, todo: &[usize]) -> [Vec<usize>; 2] {
        let (first, rest): (Vec<usize>, Vec<usize>) = todo.iter().partition(|&&p| self.points[p].setting == 0);
        [first, rest]
    }

    fn points_dir(&self) -> PathBuf {
        points_dir(&self.sweep)
    }

    fn result_file(&self, point: usize) -> PathBuf {
        self.points_dir().join(format!("{point:05}.json"))
    }

    fn failure_file(&self, point: usize) -> PathBuf {
        self.points_dir().join(format!("{point:05}.failed.json"))
    }

    /// What the points directory says, checked against this plan: a result of another
    /// definition of the sweep is an error, not a point done.
    pub fn progress(&self) -> Result<Progress> {
        let mut progress = Progress::default();
        for point in &self.points {
            let read = |path: &Path| -> Result<Option<Vec<u8>>> {
                match std::fs::read(path) {
                    Ok(b) => Ok(Some(b)),
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
                    Err(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
                }
            };
            if let Some(bytes) = read(&self.result_file(point.index))? {
                let mut row: SweepRow = serde_json::from_slice(&bytes)
                    .with_context(|| format!("{}: not a sweep point's result", self.result_file(point.index).display()))?;
                if row.setting != point.setting || row.base != point.base || row.params != point.params {
                    bail!(
                        "{} holds a result of another definition of sweep {:?} (point {} was setting {} on {}); start over with --restart",
                        self.sweep.out_dir.display(),
                        self.sweep.name,
                        point.index,
                        row.setting,
                        row.base
                    );
                }
                self.score(&mut row);
                progress.done.push(row);
            } else if let Some(bytes) = read(&self.failure_file(point.index))? {
                progress
                    .failed
                    .push(serde_json::from_slice(&bytes).with_context(|| format!("{}: unreadable", self.failure_file(point.index).display()))?);
            } else {
                progress.pending.push(point.index);
            }
        }
        Ok(progress)
    }

    /// Runs one point through `session` and leaves its result (or its failure) in `<out>/points/`.
    pub fn run_point(&self, session: &Session, index: usize) -> Result<SweepRow> {
        let point = self.points.get(index).with_context(|| {
            format!("sweep {:?} has points 0 to {}; there is no point {index}", self.sweep.name, self.points.len().saturating_sub(1))
        })?;
        let _ = std::fs::remove_file(self.failure_file(index));
        let result = self.pipeline(point).and_then(|p| self.measure(session, point, &p));
        match &result {
            Ok(row) => write_atomic(&self.result_file(index), &serde_json::to_vec_pretty(row)?)?,
            Err(e) => {
                write_atomic(&self.failure_file(index), &serde_json::to_vec_pretty(&Failure { point: point.clone(), error: format!("{e:#}") })?)?
            }
        }
        result
    }

    fn measure(&self, session: &Session, point: &Point, pipeline: &Pipeline) -> Result<SweepRow> {
        let run = session.pipeline(pipeline)?;
        let stages: Vec<_> = run.record.stages.iter().filter(|s| matches!(s.outcome, Outcome::Ran | Outcome::Cached)).collect();
        let metrics =
            stages.iter().find(|s| s.stage == LAST_STAGE).with_context(|| format!("{}: the run did not reach its metrics", pipeline.name))?;
        let summary = MetricsSummary::read(&session.store().file(&metrics.key, MetricsSummary::FILE_NAME))?.0.0;
        let mut row = SweepRow {
            point: point.index,
            setting: point.setting,
            base: point.base.clone(),
            params: point.params.clone(),
            objective: None,
            missing: None,
            metrics: summary.iter().map(|r| (Figure::of(r).to_string(), r.mean)).collect(),
            keys: stages.iter().map(|s| (s.stage.clone(), s.key.clone())).collect(),
            ran: stages.iter().filter(|s| s.outcome == Outcome::Ran).map(|s| s.stage.clone()).collect(),
        };
        self.score(&mut row);
        Ok(row)
    }

    /// The row's objective from its figures, by this plan's objective: a result read back is
    /// scored again, so one written under an earlier `[objective]` counts by the current one.
    fn score(&self, row: &mut SweepRow) {
        (row.objective, row.missing) = match self.objective.evaluate(|f| row.metrics.get(&f.to_string()).copied().flatten()) {
            Ok(v) => (Some(v), None),
            Err(figure) => (None, Some(figure.to_string())),
        };
    }

    /// Runs `todo` level by level, `jobs` points at a time; `each` sees every point as it ends.
    /// A failed point is recorded and the others go on; the failures come back.
    pub fn run_local(&self, session: &Session, todo: &[usize], jobs: usize, each: &(dyn Fn(usize, &Result<SweepRow>) + Sync)) -> Vec<Failure> {
        let failures = Mutex::new(Vec::new());
        for level in self.levels(todo) {
            let next = AtomicUsize::new(0);
            std::thread::scope(|scope| {
                for _ in 0..jobs.clamp(1, level.len().max(1)) {
                    scope.spawn(|| {
                        while let Some(&p) = level.get(next.fetch_add(1, Ordering::Relaxed)) {
                            let result = self.run_point(session, p);
                            each(p, &result);
                            if let Err(e) = result {
                                failures
                                    .lock()
                                    .expect("no worker panics holding it")
                                    .push(Failure { point: self.points[p].clone(), error: format!("{e:#}") });
                            }
                        }
                    });
                }
            });
        }
        let mut failures = failures.into_inner().expect("no worker panicked");
        failures.sort_by_key(|f| f.point.index);
        failures
    }

    /// Writes `sweep.parquet` and the report page from every point's result; the files written.
    pub fn collect(&self, rows: &[SweepRow]) -> Result<Vec<PathBuf>> {
        let out = &self.sweep.out_dir;
        let table = out.join("sweep.parquet");
        let tmp = out.join(format!("{}sweep.parquet", crate::store::TMP_PREFIX));
        crate::artifact::sweep::write(&tmp, rows, self.definition())?;
        std::fs::rename(&tmp, &table).with_context(|| format!("cannot write {}", table.display()))?;
        let mut written = vec![table];
        let summary = SweepSummary {
            name: &self.sweep.name,
            objective: &self.objective.to_string(),
            strategy: &self.strategy_text(),
            axes: self.sweep.axes.iter().map(|a| a.key.clone()).collect(),
        };
        for file in crate::report::sweep::render(&summary, rows)? {
            let path = out.join(&file.name);
            write_atomic(&path, &file.bytes)?;
            written.push(path);
        }
        Ok(written)
    }

    fn strategy_text(&self) -> String {
        let s = &self.sweep.strategy;
        match s.kind {
            StrategyKind::Grid => "every combination of the axes".into(),
            StrategyKind::Random => format!("{} random draws, seed {}", s.samples, s.seed),
            StrategyKind::Lhs => format!("a Latin hypercube of {} points, seed {}", s.samples, s.seed),
            StrategyKind::Ego => format!(
                "efficient global optimisation, seed {}: a Latin hypercube of {}, then rounds of {} proposed by a Gaussian-process model's expected improvement, {} settings at most",
                s.seed, s.initial, s.batch, s.samples
            ),
        }
    }

    /// The sweep as the table's metadata records it.
    fn definition(&self) -> serde_json::Value {
        serde_json::json!({
            "name": self.sweep.name,
            "file": self.sweep.path.display().to_string(),
            "objective": self.objective.to_string(),
            "strategy": self.strategy_text(),
            "bases": self.bases.iter().map(|b| b.name.clone()).collect::<Vec<_>>(),
            "settings": self.settings,
        })
    }
}

fn points_dir(sweep: &Sweep) -> PathBuf {
    sweep.out_dir.join("points")
}

/// Removes every result and every proposed round, for a sweep started over (before its plan
/// is made, which reads the rounds).
pub fn restart(sweep: &Sweep) -> Result<()> {
    for dir in [points_dir(sweep), ego::rounds_dir(sweep)] {
        match std::fs::remove_dir_all(&dir) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e).with_context(|| format!("cannot remove {}", dir.display())),
            _ => {}
        }
    }
    Ok(())
}

/// Writes each scene of `set` and its pipeline into `dir`; the pipeline files, in set order.
pub fn write_scene_set(set: &SceneSet, dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for (family, index) in set.scenes() {
        let g = generate(family, set.seed, index, None)?;
        let scene_file = format!("{}.scene.toml", g.name);
        let pipeline = dir.join(format!("{}.toml", g.name));
        let write_if_changed = |path: &Path, text: &str| -> Result<()> {
            // Several cluster tasks plan the same sweep at once: same bytes, written once.
            if std::fs::read(path).ok().as_deref() != Some(text.as_bytes()) {
                write_atomic(path, text.as_bytes())?;
            }
            Ok(())
        };
        write_if_changed(&dir.join(&scene_file), &g.scene_toml)?;
        write_if_changed(&pipeline, &pipeline_toml(&g.name, &g, &scene_file, set.model))?;
        files.push(pipeline);
    }
    Ok(files)
}
