//! Train SAM on any task from its shipped expert demonstrations.
//!
//! ```text
//! cargo run --release --example train_sam -- --env InvertedPendulum-v5 --interactions 10000
//! ```

#[path = "common/alloc.rs"]
mod alloc;

#[path = "common/failure.rs"]
mod failure;
use failure::Failure;

#[path = "common/cli.rs"]
mod cli;
#[path = "common/sam_cli.rs"]
mod sam_cli;

fn main() -> Result<(), Failure> {
    Ok(sam_cli::run("InvertedPendulum-v5", 100_000)?)
}
