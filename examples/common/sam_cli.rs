//! The command line shared by `train_sam` and `hopper_sam`.

use crate::cli::{CommonArgs, env_factory, progress_printer};
use clap::Parser;
use sam::algos::{CpuAutodiff, RunInfo, SamConfig, resume_sam, train_sam};

/// Train SAM (paper settings by default) from expert demonstrations.
#[derive(Parser)]
pub struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Continue the run in this directory from its newest checkpoint (its config, task and
    /// demonstrations; `--interactions` may extend the budget).
    #[arg(long)]
    resume: Option<std::path::PathBuf>,
}

/// Parses the flags and trains.
pub fn run(
    default_env: &str,
    default_interactions: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    let Args {
        common: args,
        resume,
    } = Args::parse();
    if let Some(dir) = resume {
        let info = RunInfo::load(&dir)?;
        let demos = args.demos_for(&info.env)?;
        println!(
            "resuming SAM on {} from {} (newest checkpoint)",
            info.env,
            dir.display()
        );
        let report = resume_sam::<CpuAutodiff, _>(
            env_factory(&info.env),
            Some(&demos),
            &dir,
            args.interactions,
            &Default::default(),
            &progress_printer(),
        )?;
        println!(
            "done: {} interactions in {:.0} s (both sessions); outputs in {}",
            report.interactions,
            report.seconds,
            dir.display()
        );
        return Ok(());
    }
    let env_id = args.env_id(default_env);
    let cfg = args.config(SamConfig {
        interactions: default_interactions,
        ..SamConfig::default()
    })?;
    cfg.validate()?;
    let demos = args.demos_for(&env_id)?;
    let out = args.out_dir("sam", &env_id, cfg.seed);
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
    let report = train_sam::<CpuAutodiff, _>(
        env_factory(&env_id),
        Some(&demos),
        cfg,
        &out,
        &Default::default(),
        &progress_printer(),
    )?;
    println!(
        "done: {} interactions in {:.0} s; outputs in {}: config.json, metrics.csv, eval.csv, actor.mpk, actor_best.mpk, obs_norm.json",
        report.interactions,
        report.seconds,
        out.display()
    );
    Ok(())
}
