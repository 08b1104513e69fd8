//! The command line shared by `train_sam` and `hopper_sam`.

use clap::Parser;
use sam::algos::{CpuAutodiff, Progress, SamConfig, train_sam};
use sam::data::Demonstrations;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;

/// Train SAM (paper settings by default) from expert demonstrations.
#[derive(Parser)]
pub struct Args {
    /// Task id.
    #[arg(long)]
    pub env: Option<String>,
    /// Number of expert trajectories (the first N of the file).
    #[arg(long)]
    pub demos: Option<usize>,
    /// Seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Worker threads.
    #[arg(long)]
    pub workers: Option<usize>,
    /// Total environment interactions over all workers.
    #[arg(long)]
    pub interactions: Option<usize>,
    /// Run directory (default runs/sam/<env>-s<seed>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Config file (JSON or TOML-free JSON subset of SamConfig fields); flags override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Demonstration file (default data/demos/<env>.npz).
    #[arg(long)]
    pub demo_file: Option<PathBuf>,
}

/// Parses the flags and trains.
pub fn run(
    default_env: &str,
    default_interactions: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let mut cfg: SamConfig = match &args.config {
        Some(p) => serde_json::from_str(&std::fs::read_to_string(p)?)
            .map_err(|e| format!("{}: {e}", p.display()))?,
        None => SamConfig {
            interactions: default_interactions,
            ..SamConfig::default()
        },
    };
    let env_id = args.env.unwrap_or_else(|| default_env.to_string());
    if let Some(v) = args.demos {
        cfg.demos = v;
    }
    if let Some(v) = args.seed {
        cfg.seed = v;
    }
    if let Some(v) = args.workers {
        cfg.workers = v;
    }
    if let Some(v) = args.interactions {
        cfg.interactions = v;
    }
    cfg.validate()?;
    let demo_file = args
        .demo_file
        .unwrap_or_else(|| PathBuf::from(format!("data/demos/{env_id}.npz")));
    let demos = Demonstrations::load(&demo_file)?;
    let out = args
        .out
        .unwrap_or_else(|| PathBuf::from(format!("runs/sam/{env_id}-s{}", cfg.seed)));
    let stats = demos.first(cfg.demos)?.stats()?;
    println!(
        "SAM on {env_id}: {} workers, {} interactions, {} expert trajectories (return {:.1} +- {:.1}) -> {}",
        cfg.workers,
        cfg.interactions,
        cfg.demos,
        stats.return_mean,
        stats.return_std,
        out.display()
    );
    let make_env = |_rank: usize| -> Result<Box<dyn sam::core::Env>, sam::algos::AlgoError> {
        let env = sam::envs::make(&env_id).map_err(|e| sam::algos::AlgoError::Io {
            path: env_id.clone(),
            message: e.to_string(),
        })?;
        Ok(Box::new(env))
    };
    // A live progress line on a terminal; one plain line per evaluation otherwise.
    let tty = std::io::stdout().is_terminal();
    let show = |p: &Progress| {
        if tty {
            print!("\r{p}");
            if p.evaluated {
                println!();
            }
            let _ = std::io::stdout().flush();
        } else if p.evaluated {
            println!("{p}");
        }
    };
    let report = train_sam::<CpuAutodiff, _>(
        make_env,
        Some(&demos),
        cfg,
        &out,
        &Default::default(),
        &show,
    )?;
    println!(
        "done: {} interactions in {:.0} s; outputs in {}: config.json, metrics.csv, eval.csv, actor.mpk, obs_norm.json",
        report.interactions,
        report.seconds,
        out.display()
    );
    Ok(())
}
