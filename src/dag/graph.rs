//! The stage graph: checked for unknown inputs and cycles, ordered, and drawn.

use std::fmt::Write;

use anyhow::{Result, bail};

use super::Stage;

pub struct Dag {
    stages: Vec<Box<dyn Stage>>,
    /// deps[k]: indices of the stages stage k reads.
    deps: Vec<Vec<usize>>,
    /// A topological order (inputs first); ties keep declaration order, so it is stable.
    order: Vec<usize>,
}

impl Dag {
    pub fn new(stages: Vec<Box<dyn Stage>>) -> Result<Dag> {
        let index = |name: &str| stages.iter().position(|s| s.name() == name);
        for (k, s) in stages.iter().enumerate() {
            if index(s.name()) != Some(k) {
                bail!("two stages are named {:?}", s.name());
            }
        }
        let mut deps = Vec::new();
        for s in &stages {
            let mut d = Vec::new();
            for input in s.inputs() {
                match index(input) {
                    Some(k) => d.push(k),
                    None => bail!("stage {:?} reads {input:?}, which is not a stage of this pipeline", s.name()),
                }
            }
            deps.push(d);
        }
        let mut order = Vec::new();
        let mut placed = vec![false; stages.len()];
        while order.len() < stages.len() {
            let ready = (0..stages.len()).find(|&k| !placed[k] && deps[k].iter().all(|&d| placed[d]));
            match ready {
                Some(k) => {
                    placed[k] = true;
                    order.push(k);
                }
                None => {
                    let stuck: Vec<_> = (0..stages.len()).filter(|&k| !placed[k]).map(|k| stages[k].name()).collect();
                    bail!("the stages {stuck:?} depend on each other in a cycle");
                }
            }
        }
        Ok(Dag { stages, deps, order })
    }

    pub fn len(&self) -> usize {
        self.stages.len()
    }

    pub fn is_empty(&self) -> bool {
        self.stages.is_empty()
    }

    pub fn stage(&self, k: usize) -> &dyn Stage {
        self.stages[k].as_ref()
    }

    pub fn deps(&self, k: usize) -> &[usize] {
        &self.deps[k]
    }

    pub fn order(&self) -> &[usize] {
        &self.order
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.stages.iter().position(|s| s.name() == name)
    }

    /// `k` and every stage it transitively reads.
    pub fn with_ancestors(&self, k: usize) -> Vec<bool> {
        let mut keep = vec![false; self.len()];
        let mut todo = vec![k];
        while let Some(j) = todo.pop() {
            if !std::mem::replace(&mut keep[j], true) {
                todo.extend(&self.deps[j]);
            }
        }
        keep
    }

    fn edges(&self) -> impl Iterator<Item = (&str, &str)> {
        self.order.iter().flat_map(move |&k| self.deps[k].iter().map(move |&d| (self.stages[d].name(), self.stages[k].name())))
    }

    /// One line per stage in run order, with what it reads.
    pub fn to_text(&self) -> String {
        let mut out = String::new();
        for &k in &self.order {
            let s = &self.stages[k];
            let inputs = if s.inputs().is_empty() { "(pipeline config)".to_string() } else { s.inputs().join(", ") };
            writeln!(out, "{:<10} v{:<8} <- {inputs}", s.name(), s.version()).unwrap();
        }
        out
    }

    pub fn to_dot(&self, title: &str) -> String {
        let mut out = format!("digraph \"{title}\" {{\n  rankdir=LR;\n  node [shape=box];\n");
        for &k in &self.order {
            writeln!(out, "  \"{0}\" [label=\"{0}\\nv{1}\"];", self.stages[k].name(), self.stages[k].version()).unwrap();
        }
        for (from, to) in self.edges() {
            writeln!(out, "  \"{from}\" -> \"{to}\";").unwrap();
        }
        out + "}\n"
    }

    pub fn to_mermaid(&self) -> String {
        let mut out = String::from("flowchart LR\n");
        for &k in &self.order {
            writeln!(out, "  {0}[\"{0} v{1}\"]", self.stages[k].name(), self.stages[k].version()).unwrap();
        }
        for (from, to) in self.edges() {
            writeln!(out, "  {from} --> {to}").unwrap();
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dag::StageContext;

    struct Fake(&'static str, &'static [&'static str]);
    impl Stage for Fake {
        fn name(&self) -> &'static str {
            self.0
        }
        fn version(&self) -> &'static str {
            "1.0.0"
        }
        fn inputs(&self) -> &'static [&'static str] {
            self.1
        }
        fn params(&self) -> serde_json::Value {
            serde_json::Value::Null
        }
        fn run(&self, _: &StageContext) -> Result<()> {
            Ok(())
        }
    }

    fn dag(stages: Vec<Fake>) -> Result<Dag> {
        Dag::new(stages.into_iter().map(|s| Box::new(s) as Box<dyn Stage>).collect())
    }

    #[test]
    fn orders_inputs_first_and_draws_edges() {
        let d = dag(vec![Fake("grid", &["scene"]), Fake("scene", &[]), Fake("field", &["grid", "scene"])]).unwrap();
        let names: Vec<_> = d.order().iter().map(|&k| d.stage(k).name()).collect();
        assert_eq!(names, ["scene", "grid", "field"]);
        assert!(d.to_mermaid().contains("  scene --> grid\n"));
        assert!(d.to_dot("p").contains("\"grid\" -> \"field\";"));
        assert_eq!(d.with_ancestors(d.index_of("grid").unwrap()), vec![true, true, false]);
    }

    #[test]
    fn rejects_cycles_and_unknown_inputs() {
        let err = dag(vec![Fake("a", &["b"]), Fake("b", &["a"])]).err().unwrap().to_string();
        assert!(err.contains("cycle"), "{err}");
        let err = dag(vec![Fake("a", &["nope"])]).err().unwrap().to_string();
        assert!(err.contains("\"nope\""), "{err}");
    }
}
