//! GAIL on Hopper-v5 from the shipped expert demonstrations, with the seed paper's baseline
//! settings (TRPO, 4 workers, 1024 interactions per worker per rollout, 4 demonstrations).
//! Outputs go to runs/gail-trpo/Hopper-v5-s<seed> (`--optimizer ppo` for PPO).
//!
//! ```text
//! cargo run --release --example hopper_gail
//! cargo run --release --example hopper_gail -- --optimizer ppo
//! ```

#[path = "common/alloc.rs"]
mod alloc;

#[path = "common/failure.rs"]
mod failure;
use failure::Failure;

#[path = "common/cli.rs"]
mod cli;
#[path = "common/gail_cli.rs"]
mod gail_cli;

fn main() -> Result<(), Failure> {
    Ok(gail_cli::run("Hopper-v5", 1_000_000)?)
}
