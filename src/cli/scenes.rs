//! `wespr scenes generate`: families of scenes with their pipelines, for judging the planner
//! over many scenes (see [`crate::scene_family`]).

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};

use crate::output_dir::{OutputDir, Overwrite};
use crate::plan::costmap::CostModel;
use crate::scene_family::{Family, generate, pipeline_toml};

#[derive(Debug, clap::Args)]
pub struct ScenesArgs {
    #[command(subcommand)]
    command: ScenesCommand,
}

#[derive(Debug, clap::Subcommand)]
enum ScenesCommand {
    /// Write COUNT scenes of a family into OUT: <name>.scene.toml, a pipeline <name>.toml that runs
    /// it (the drag_offset cost model, env1–3's field and flight settings), and scenes.csv, which
    /// lists each scene's family, detour ratio and intended answer. Deterministic for a seed; every
    /// scene passes the scene loader's checks before anything is written.
    #[command(after_help = "Examples:\n  \
        wespr scenes generate --family jet_across --count 20 --seed 0 --out scenes/jet\n  \
        wespr scenes generate --family jet_across --count 5 --detour-ratio 1.3 --out scenes/jet13\n  \
        wespr run scenes/jet/jet_across-000.toml")]
    Generate(GenerateArgs),
}

#[derive(Debug, clap::Args)]
struct GenerateArgs {
    #[arg(long, value_enum)]
    family: Family,
    /// How many scenes.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    count: u32,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// jet_across: the calm alternative's length over the direct route's [default: random in
    /// 1.15–1.5 where the arena allows].
    #[arg(long)]
    detour_ratio: Option<f64>,
    /// Directory for the files (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Replace files in OUT that wespr did not write there or that were edited since.
    #[arg(long)]
    force: bool,
}

pub fn scenes(args: &ScenesArgs, quiet: bool) -> Result<()> {
    match &args.command {
        ScenesCommand::Generate(a) => generate_files(a, quiet),
    }
}

fn generate_files(args: &GenerateArgs, quiet: bool) -> Result<()> {
    if args.detour_ratio.is_some() && args.family != Family::JetAcross {
        bail!("--detour-ratio applies to --family jet_across only");
    }
    let mut files: Vec<(String, String)> = Vec::new();
    let mut index = String::from("name,family,seed,index,detour_ratio,intended\n");
    for i in 0..args.count as usize {
        let g = generate(args.family, args.seed, i, args.detour_ratio)?;
        g.scene().with_context(|| format!("generated scene {} is invalid (a bug in the generator)", g.name))?;
        let scene_file = format!("{}.scene.toml", g.name);
        let _ = writeln!(
            index,
            "{},{},{},{i},{},\"{}\"",
            g.name,
            g.family.name(),
            args.seed,
            g.detour_ratio.map(|r| format!("{r:.4}")).unwrap_or_default(),
            g.intended.replace('"', "\"\"")
        );
        files.push((format!("{}.toml", g.name), pipeline_toml(&g.name, &g, &scene_file, CostModel::DragOffset)));
        files.push((scene_file, g.scene_toml));
    }
    files.push(("scenes.csv".into(), index));
    let mut out = OutputDir::open(&args.out)?;
    let refs: Vec<(&str, &[u8])> = files.iter().map(|(n, t)| (n.as_str(), t.as_bytes())).collect();
    out.put_all(&refs, Overwrite { allowed: args.force, flag: "--force" })?;
    out.save()?;
    if !quiet {
        println!("{}: {} {} scenes with their pipelines, and scenes.csv", args.out.display(), args.count, args.family.name());
    }
    Ok(())
}
