//! SAM on Hopper-v5 from the shipped expert demonstrations, with the paper's settings
//! (4 workers, 4 demonstrations). Outputs go to runs/sam/Hopper-v5-s<seed>.
//!
//! ```text
//! cargo run --release --example hopper_sam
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
    Ok(sam_cli::run("Hopper-v5", 200_000)?)
}
