//! Paper-style learning curves from run directories (the seed's section 5).
//!
//! Every argument is a run directory or a folder searched recursively for run directories (those
//! with a `run.json`). With runs of one task, `--out` gets that task's figure; with several tasks
//! it gets the grid of all tasks, and `--per-task DIR` also writes one figure per task.
//!
//! ```text
//! cargo run --release --example plot -- runs/ --out docs/figures/all.svg
//! cargo run --release --example plot -- runs/sam/Hopper-v5-s0 runs/gail-trpo --out hopper.png
//! ```

#[path = "common/alloc.rs"]
mod alloc;

#[path = "common/failure.rs"]
mod failure;
use clap::Parser;
use failure::Failure;
use sam::plot::{PlotOptions, RunData, plot_grid, plot_task, tasks};
use std::path::{Path, PathBuf};

/// Plot episodic return against interactions (log scale) from run directories.
#[derive(Parser)]
struct Args {
    /// Run directories, or folders holding them.
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// Output figure (.svg or .png).
    #[arg(long)]
    out: PathBuf,
    /// Also write one figure per task into this folder (same format as --out).
    #[arg(long)]
    per_task: Option<PathBuf>,
    /// Half-width of each algorithm's band, in standard deviations.
    #[arg(long, default_value_t = 0.5)]
    band: f64,
}

fn find_runs(p: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    if p.join("run.json").is_file() {
        out.push(p.to_path_buf());
        return Ok(());
    }
    if p.is_dir() {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(p)?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        entries.sort();
        for e in entries {
            if e.is_dir() {
                find_runs(&e, out)?;
            }
        }
    }
    Ok(())
}

fn main() -> Result<(), Failure> {
    let args = Args::parse();
    let mut dirs = Vec::new();
    for p in &args.runs {
        if !p.exists() {
            return Err(format!("{}: no such file or directory", p.display()).into());
        }
        find_runs(p, &mut dirs)?;
    }
    if dirs.is_empty() {
        return Err("no run directories (folders with a run.json) found".into());
    }
    let runs: Vec<RunData> = dirs
        .iter()
        .map(|d| RunData::load(d))
        .collect::<Result<_, _>>()?;
    let opts = PlotOptions {
        band_fraction: args.band,
        ..PlotOptions::default()
    };
    let all = tasks(&runs);
    if all.len() == 1 {
        plot_task(&runs, &args.out, &opts)?;
    } else {
        plot_grid(&runs, &args.out, &opts)?;
    }
    println!(
        "{} runs of {} task(s) -> {}",
        runs.len(),
        all.len(),
        args.out.display()
    );
    if let Some(dir) = &args.per_task {
        let ext = args
            .out
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("svg");
        for t in &all {
            let mine: Vec<RunData> = runs.iter().filter(|r| &r.info.env == t).cloned().collect();
            let path = dir.join(format!("{t}.{ext}"));
            plot_task(&mine, &path, &opts)?;
            println!("{t} -> {}", path.display());
        }
    }
    Ok(())
}
