//! Rolls out a trained policy from its run directory (SAM's actor or GAIL's / BC's policy mean,
//! with the observation normaliser it was trained with) and prints its returns next to the
//! expert's.
//!
//! ```text
//! cargo run --release --example evaluate -- --run runs/sam/Hopper-v5-s0 --best --episodes 10
//! ```

#[path = "common/alloc.rs"]
mod alloc;

#[path = "common/failure.rs"]
mod failure;
use clap::Parser;
use failure::Failure;
use sam::algos::run::{RunInfo, evaluate};
use sam::algos::{Cpu, Saved, TrainedPolicy};
use std::path::PathBuf;

/// Evaluate a trained policy.
#[derive(Parser)]
struct Args {
    /// Run directory written by train_sam, train_gail, train_bc (or hopper_sam / hopper_gail).
    #[arg(long)]
    run: PathBuf,
    /// The policy of the best evaluation (`*_best.*`) instead of the final one.
    #[arg(long)]
    best: bool,
    /// Episodes.
    #[arg(long, default_value_t = 10)]
    episodes: usize,
    /// Seed of the first reset.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

fn main() -> Result<(), Failure> {
    let args = Args::parse();
    let info = RunInfo::load(&args.run)?;
    let which = if args.best { Saved::Best } else { Saved::Final };
    let policy = TrainedPolicy::<Cpu>::load(&args.run, which, &Default::default())?;
    let mut env = sam::envs::make(&info.env)?;
    let episodes = evaluate(
        &mut env,
        &mut |o| policy.act_unchecked(o),
        args.episodes,
        args.seed,
    )?;
    println!(
        "{} policy ({which:?}) of {} on {}:",
        info.algorithm,
        args.run.display(),
        info.env
    );
    for (k, (ret, len)) in episodes.iter().enumerate() {
        println!("  episode {k:>3}: return {ret:9.2}  length {len}");
    }
    let n = episodes.len().max(1) as f64;
    let mean = episodes.iter().map(|e| e.0).sum::<f64>() / n;
    let sd = (episodes.iter().map(|e| (e.0 - mean).powi(2)).sum::<f64>() / n).sqrt();
    println!(
        "mean return {mean:.2} +- {sd:.2} over {} episodes",
        episodes.len()
    );
    if let Some(e) = &info.expert {
        println!(
            "expert ({} trajectories): {:.2} +- {:.2}; this is {:.0}% of it",
            e.trajectories,
            e.return_mean,
            e.return_std,
            100.0 * mean / e.return_mean
        );
    }
    Ok(())
}
