//! The command line shared by `train_sam` and `hopper_sam`.

use crate::cli::{
    CommonArgs, env_factory, parse_with_defaults, print_outputs, progress_printer, resume_run,
    with_mpi,
};
use clap::Parser;
use sam::algos::sam::SamPreset;
use sam::algos::{CpuAutodiff, SamConfig, resume_sam, train_sam};

/// Train SAM (paper settings by default) from expert demonstrations.
#[derive(Parser)]
pub struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Named settings to start from: `paper` (the paper's and the authors' code's, rewards
    /// scored once at collection), `rescore` (every update re-scores its windows' rewards
    /// with the current discriminator), `td3` (twin critic, target policy smoothing, delayed
    /// actor), `dac` (absorbing states and the logit reward), `entropy` (the discriminator's
    /// entropy bonus), `locomotion` (`td3` with a slow average of the actor), `reaching` (`dac`
    /// with the discriminator's actions normalised and the average), `td3bc` (`locomotion` with
    /// TD3+BC's behavioural-cloning term in the actor's loss: the best on Hopper and Walker2d)
    /// or `reachingbc` (`reaching` with that term: the best on Reacher); the last two are not
    /// the paper's algorithm. Flags and `--set` change fields on top; a `--config` file starts
    /// from `paper` instead (docs/RESULTS.md compares them).
    #[arg(long, conflicts_with_all = ["config", "resume"])]
    preset: Option<SamPreset>,
    /// Continue the run in this directory from its newest checkpoint (its config, task and
    /// demonstrations; `--interactions` may extend the budget).
    #[arg(long)]
    resume: Option<std::path::PathBuf>,
}

/// What `--help` shows as each flag's default: the config this trainer starts from.
fn defaults(env: &str, interactions: usize) -> Vec<(&'static str, String)> {
    let cfg = SamConfig {
        interactions,
        ..SamConfig::default()
    };
    let mut out = CommonArgs::defaults(cfg, "sam", env);
    out.push(("preset", SamPreset::default().to_string()));
    out
}

/// Parses the flags and trains.
pub fn run(
    default_env: &str,
    default_interactions: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    let args = parse_with_defaults::<Args>(&defaults(default_env, default_interactions));
    // Under `mpirun` (feature `mpi`) every process runs its share of the collectors; rank 0
    // writes and prints.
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
        preset,
        resume,
    } = args;
    let lead = sam::algos::parallel::process_rank() == 0;
    if let Some(dir) = resume {
        return resume_run(&args, &dir, |env_id, demos, interactions| {
            resume_sam::<CpuAutodiff, _>(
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
    let cfg = args.config(SamConfig {
        interactions: default_interactions,
        ..SamConfig::preset(preset.unwrap_or_default())
    })?;
    cfg.validate()?;
    let demos = args.demos_for(&env_id)?;
    let out = args.out_dir("sam", &env_id, cfg.seed);
    let stats = args.check_new_run(&env_id, &demos, cfg.demos, &out)?;
    if lead {
        println!(
            "SAM on {env_id}: {} workers, {} interactions, {} expert trajectories (return {:.1} +- {:.1}) -> {}",
            cfg.workers,
            cfg.interactions,
            cfg.demos,
            stats.return_mean,
            stats.return_std,
            out.display()
        );
    }
    let report = train_sam::<CpuAutodiff, _>(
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
