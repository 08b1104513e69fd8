//! Rolls out a trained policy from its run directory (SAM's actor or GAIL's / BC's policy mean,
//! with the observation normaliser it was trained with) and prints its returns next to the
//! expert's, with each episode's sum of squared actions (the control cost every MuJoCo task's
//! reward charges, at its weight: 1 on Reacher, 1e-3 on Hopper and Walker2d), so a return can
//! be split into what the policy reached and what its actions cost.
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
    // `evaluate` calls the policy once per step, episode after episode, so the squared action
    // norms of the calls split into episodes by the episodes' lengths.
    let mut action_sq = Vec::new();
    let episodes = evaluate(
        &mut env,
        &mut |o| {
            let a = policy.act_unchecked(o);
            action_sq.push(a.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>());
            a
        },
        args.episodes,
        args.seed,
    )?;
    let mut costs = Vec::with_capacity(episodes.len());
    let mut start = 0;
    for &(_, len) in &episodes {
        let end = (start + len).min(action_sq.len());
        costs.push(action_sq[start..end].iter().sum::<f64>());
        start = end;
    }
    println!(
        "{} policy ({which:?}) of {} on {}:",
        info.algorithm,
        args.run.display(),
        info.env
    );
    for (k, ((ret, len), cost)) in episodes.iter().zip(&costs).enumerate() {
        println!(
            "  episode {k:>3}: return {ret:9.2}  length {len:>4}  sum of squared actions {cost:8.3}"
        );
    }
    let n = episodes.len().max(1) as f64;
    let mean = episodes.iter().map(|e| e.0).sum::<f64>() / n;
    let sd = (episodes.iter().map(|e| (e.0 - mean).powi(2)).sum::<f64>() / n).sqrt();
    let mean_cost = costs.iter().sum::<f64>() / n;
    println!(
        "mean return {mean:.2} +- {sd:.2} over {} episodes; mean sum of squared actions {mean_cost:.3}",
        episodes.len()
    );
    if let Some(e) = &info.expert {
        // The normalised score (0: the random policy, 1: the expert) is meaningful for negative
        // returns too (Reacher's), where a ratio of returns is not.
        let score = match info.normalized_score(mean) {
            Some(s) => format!("normalised score {s:.3}"),
            None => format!("{:.0}% of it", 100.0 * mean / e.return_mean),
        };
        println!(
            "expert ({} trajectories): {:.2} +- {:.2}; this is {score}",
            e.trajectories, e.return_mean, e.return_std,
        );
    }
    Ok(())
}
