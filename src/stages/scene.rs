//! `scene`: the validated scene, as an artifact. Its parameters are the scene itself, so an
//! edit anywhere in the scene reruns everything downstream, and only such an edit does.

use anyhow::Result;
use serde_json::Value;

use crate::dag::{Stage, StageContext};
use crate::scene::Scene;

pub struct SceneStage {
    pub scene: Scene,
}

impl Stage for SceneStage {
    fn name(&self) -> &'static str {
        "scene"
    }

    fn version(&self) -> &'static str {
        "1.0.0"
    }

    fn inputs(&self) -> &'static [&'static str] {
        &[]
    }

    fn params(&self) -> Value {
        serde_json::to_value(&self.scene).expect("a scene serialises")
    }

    fn run(&self, ctx: &StageContext) -> Result<()> {
        ctx.write(&self.scene)
    }
}
