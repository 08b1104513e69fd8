//! Print statistics of a demonstration file or dataset, one `name: value` per line.
//!
//! ```text
//! cargo run --example demos_info -- PATH [--layout native|sam|baselines|minari|d4rl] [--max-episode-steps N]
//! ```
//!
//! `PATH` is an `.npz` file, a Minari dataset (its directory, `data/` directory or
//! `main_data.hdf5`) or a D4RL-style HDF5 file.

#[path = "common/alloc.rs"]
mod alloc;

use clap::{Parser, ValueEnum};
use sam::data::{Demonstrations, Layout, LoadOptions};
use std::process::ExitCode;

/// File layouts on the command line.
#[derive(Clone, Copy, ValueEnum)]
enum LayoutArg {
    /// sam's own layout.
    Native,
    /// The SAM authors' layout.
    Sam,
    /// OpenAI baselines' GAIL layout.
    Baselines,
    /// A Farama Minari dataset (HDF5).
    Minari,
    /// A D4RL-style HDF5 file.
    D4rl,
}

/// Command-line options.
#[derive(Parser)]
#[command(
    about = "Statistics of expert demonstrations: an .npz file, a Minari dataset or a D4RL-style HDF5 file"
)]
struct Args {
    /// The .npz file, Minari dataset directory (or its main_data.hdf5) or D4RL-style file.
    file: std::path::PathBuf,
    /// Layout; detected from the keys when omitted.
    #[arg(long, value_enum)]
    layout: Option<LayoutArg>,
    /// The env's step limit, to read done flags on that step as truncations.
    #[arg(long)]
    max_episode_steps: Option<usize>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let opts = LoadOptions {
        layout: args.layout.map(|l| match l {
            LayoutArg::Native => Layout::Native,
            LayoutArg::Sam => Layout::Sam,
            LayoutArg::Baselines => Layout::Baselines,
            LayoutArg::Minari => Layout::Minari,
            LayoutArg::D4rl => Layout::D4rl,
        }),
        max_episode_steps: args.max_episode_steps,
        ..LoadOptions::default()
    };
    let result = Demonstrations::load_with(&args.file, &opts).and_then(|d| {
        let stats = d.stats()?;
        println!("file: {}", args.file.display());
        println!("env_id: {}", d.env_id.as_deref().unwrap_or("unknown"));
        println!("obs_dim: {}", d.obs_dim);
        println!("act_dim: {}", d.act_dim);
        println!("{stats}");
        Ok(())
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
