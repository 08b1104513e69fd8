//! Train GAIL (TRPO or PPO) on any task from its shipped expert demonstrations.
//!
//! ```text
//! cargo run --release --example train_gail -- --env InvertedPendulum-v5 --optimizer ppo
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
    Ok(gail_cli::run("InvertedPendulum-v5", 200_000)?)
}
