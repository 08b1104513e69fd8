//! Train a TD3 expert on a task and save its actor (the experts behind the shipped
//! demonstrations).
//!
//! ```text
//! cargo run --release --example train_expert -- --env Hopper-v5 --steps 1000000 --seed 0
//! ```

#[path = "common/alloc.rs"]
mod alloc;

#[path = "common/failure.rs"]
mod failure;
use clap::Parser;
use failure::Failure;
use sam::algos::parallel::single_threaded;
use sam::algos::{CpuAutodiff, Td3Config, train_td3};
use std::path::PathBuf;

/// Command-line options (defaults: TD3's published hyperparameters).
#[derive(Parser)]
#[command(about = "Train a TD3 expert on a sam MuJoCo task")]
struct Args {
    /// Task id.
    #[arg(long, default_value = "Hopper-v5")]
    env: String,
    /// Environment steps.
    #[arg(long, default_value_t = 1_000_000)]
    steps: usize,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Uniform random steps before learning (default 25000, or a tenth of --steps if smaller).
    #[arg(long)]
    start_steps: Option<usize>,
    /// Evaluate every N steps.
    #[arg(long, default_value_t = 5000)]
    eval_every: usize,
    /// Run directory (default runs/expert/<env>-s<seed>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// TD3 config as JSON (fields override the defaults; flags override the file).
    #[arg(long)]
    config: Option<PathBuf>,
}

fn main() -> Result<(), Failure> {
    let args = Args::parse();
    let mut cfg: Td3Config = match &args.config {
        Some(p) => serde_json::from_str(&std::fs::read_to_string(p)?)?,
        None => Td3Config::default(),
    };
    cfg.total_steps = args.steps;
    cfg.seed = args.seed;
    cfg.eval_every = args.eval_every;
    cfg.start_steps = args
        .start_steps
        .unwrap_or(cfg.start_steps.min(args.steps / 10));
    let out = args
        .out
        .unwrap_or_else(|| PathBuf::from(format!("runs/expert/{}-s{}", args.env, args.seed)));
    let mut env = sam::envs::make(&args.env)?;
    let mut eval_env = sam::envs::make(&args.env)?;
    println!(
        "training TD3 on {} for {} steps -> {}",
        args.env,
        cfg.total_steps,
        out.display()
    );
    let report = single_threaded(|| {
        train_td3::<CpuAutodiff, _, _>(
            &mut env,
            &mut eval_env,
            cfg,
            &out,
            &Default::default(),
            &mut |line| println!("{line}"),
        )
    })??;
    println!(
        "done in {:.0} s: best eval return {:.2}; best actor {}.mpk, final actor {}.mpk",
        report.seconds,
        report.best_return,
        report.best_actor.display(),
        report.final_actor.display()
    );
    Ok(())
}
