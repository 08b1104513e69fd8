//! The command line shared by `train_gail` and `hopper_gail`.

use crate::cli::{
    CommonArgs, env_factory, parse_with_defaults, print_outputs, progress_printer, resume_run,
    with_mpi,
};
use clap::Parser;
use sam::algos::gail::PolicyOptimizer;
use sam::algos::{CpuAutodiff, GailConfig, resume_gail, train_gail};

/// Train GAIL (the seed paper's baseline settings by default) from expert demonstrations.
#[derive(Parser)]
pub struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Policy optimiser: trpo or ppo.
    #[arg(long)]
    optimizer: Option<PolicyOptimizer>,
    /// Continue the run in this directory from its newest checkpoint (its config, task and
    /// demonstrations; `--interactions` may extend the budget).
    #[arg(long)]
    resume: Option<std::path::PathBuf>,
}

/// What `--help` shows as each flag's default: the config this trainer starts from.
fn defaults(env: &str, interactions: usize) -> Vec<(&'static str, String)> {
    let cfg = GailConfig {
        interactions,
        ..GailConfig::default()
    };
    let optimizer = format!("{:?}", cfg.optimizer).to_lowercase();
    let mut d = CommonArgs::defaults(cfg, "gail-<optimizer>", env);
    d.push(("optimizer", optimizer));
    d
}

/// Parses the flags and trains.
pub fn run(
    default_env: &str,
    default_interactions: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    let args = parse_with_defaults::<Args>(&defaults(default_env, default_interactions));
    // Under `mpirun` (feature `mpi`) every process runs one worker; rank 0 writes and prints.
    with_mpi(|| train(args, default_env, default_interactions))
}

/// Trains as the flags say.
fn train(
    args: Args,
    default_env: &str,
    default_interactions: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    let Args {
        common: args,
        optimizer,
        resume,
    } = args;
    let lead = sam::algos::parallel::process_rank() == 0;
    if let Some(dir) = resume {
        return resume_run(&args, &dir, |env_id, demos, interactions| {
            resume_gail::<CpuAutodiff, _>(
                env_factory(env_id),
                Some(demos),
                &dir,
                interactions,
                &Default::default(),
                &progress_printer(),
            )
        });
    }
    let env_id = args.env_id(default_env);
    let mut cfg = args.config(GailConfig {
        interactions: default_interactions,
        ..GailConfig::default()
    })?;
    if let Some(v) = optimizer {
        cfg.optimizer = v;
    }
    cfg.validate()?;
    let demos = args.demos_for(&env_id)?;
    let algo = match cfg.optimizer {
        PolicyOptimizer::Trpo => "gail-trpo",
        PolicyOptimizer::Ppo => "gail-ppo",
    };
    let out = args.out_dir(algo, &env_id, cfg.seed);
    let stats = args.check_new_run(&env_id, &demos, cfg.demos, &out)?;
    if lead {
        println!(
            "GAIL ({:?}) on {env_id}: {} workers, {} interactions, {} expert trajectories (return {:.1} +- {:.1}) -> {}",
            cfg.optimizer,
            cfg.workers,
            cfg.interactions,
            cfg.demos,
            stats.return_mean,
            stats.return_std,
            out.display()
        );
    }
    let report = train_gail::<CpuAutodiff, _>(
        env_factory(&env_id),
        Some(&demos),
        cfg,
        &out,
        &Default::default(),
        &progress_printer(),
    )?;
    if lead {
        print_outputs(
            &format!("{} interactions", report.interactions),
            report.seconds,
            &out,
        );
    }
    Ok(())
}
