//! The behavioural-cloning baseline on any task: GAIL's policy mean regressed onto the shipped
//! expert demonstrations, evaluated every `eval_every` epochs. It never interacts while
//! learning (`interactions` is 0 in eval.csv). `--bc-epochs` sets the number of epochs.
//!
//! ```text
//! cargo run --release --example train_bc -- --env Hopper-v5 --demos 4 --bc-epochs 200
//! ```

#[path = "common/alloc.rs"]
mod alloc;

#[path = "common/failure.rs"]
mod failure;
use failure::Failure;

#[path = "common/cli.rs"]
mod cli;

use clap::Parser;
use cli::{CommonArgs, parse_with_defaults, print_outputs, progress_printer};
use sam::algos::{BcConfig, CpuAutodiff, train_bc};

/// Train the behavioural-cloning baseline from expert demonstrations.
#[derive(Parser)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
}

fn main() -> Result<(), Failure> {
    let Args { common: args } = parse_with_defaults::<Args>(&CommonArgs::defaults(
        BcConfig::default(),
        "bc",
        "InvertedPendulum-v5",
    ));
    let cfg = args.config(BcConfig::default())?;
    let env_id = args.env_id("InvertedPendulum-v5");
    cfg.validate()?;
    let demos = args.demos_for(&env_id)?;
    let out = args.out_dir("bc", &env_id, cfg.seed);
    args.check_new_run(&env_id, &demos, cfg.demos, &out)?;
    println!(
        "BC on {env_id}: {} expert trajectories, {} epochs -> {}",
        cfg.demos,
        cfg.epochs,
        out.display()
    );
    let mut env = sam::envs::make(&env_id)?;
    let report = train_bc::<CpuAutodiff>(
        &mut env,
        &demos,
        cfg,
        &out,
        &Default::default(),
        &progress_printer(),
    )?;
    print_outputs("behavioural cloning", report.seconds, &out);
    Ok(())
}
