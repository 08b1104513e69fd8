//! Record expert demonstrations from a saved actor: deterministic, or from a stochastic expert
//! with `--action-noise` (Gaussian noise in half action ranges, clipped to the bounds).
//!
//! ```text
//! cargo run --release --example record_demos -- --env Hopper-v5 --policy runs/expert/Hopper-v5-s0/actor_best.mpk --episodes 32
//! cargo run --release --example record_demos -- --env Hopper-v5 --policy data/experts/Hopper-v5/actor.mpk \
//!     --action-noise 0.1 --out data/demos-noisy/Hopper-v5.npz
//! ```

#[path = "common/alloc.rs"]
mod alloc;

#[path = "common/failure.rs"]
mod failure;
use clap::Parser;
use failure::Failure;
use sam::algos::Cpu;
use sam::algos::nn::{load_actor, tensor2, values};
use sam::core::Env;
use std::path::PathBuf;

/// Command-line options.
#[derive(Parser)]
#[command(about = "Record expert demonstrations (native .npz layout)")]
struct Args {
    /// Task id.
    #[arg(long, default_value = "Hopper-v5")]
    env: String,
    /// Actor checkpoint (`.mpk` with its `.json` beside it).
    #[arg(long)]
    policy: PathBuf,
    /// Number of episodes.
    #[arg(long, default_value_t = 32)]
    episodes: usize,
    /// Seed of the first reset.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Standard deviation of Gaussian action noise, in half action ranges (0: the deterministic
    /// expert). The noise is seeded with `--seed`.
    #[arg(long, default_value_t = 0.0)]
    action_noise: f32,
    /// Output file (default data/demos/<env>.npz).
    #[arg(long)]
    out: Option<PathBuf>,
}

fn main() -> Result<(), Failure> {
    let args = Args::parse();
    let device = Default::default();
    let (actor, spec) = load_actor::<Cpu>(&args.policy, &device)?;
    let mut env = sam::envs::make(&args.env)?;
    if spec.obs_dim != env.observation_space().dim() {
        return Err(format!(
            "the policy takes {} observation values but {} has {}",
            spec.obs_dim,
            args.env,
            env.observation_space().dim()
        )
        .into());
    }
    let policy = |obs: &[f32]| values(actor.forward(tensor2(obs, spec.obs_dim, &device)));
    let mut noisy = sam::data::GaussianActionNoise::new(
        policy,
        env.action_space(),
        args.action_noise,
        args.seed,
    )?;
    let demos = sam::data::record(&mut env, &mut noisy, args.episodes, args.seed)?;
    let out = args
        .out
        .unwrap_or_else(|| PathBuf::from(format!("data/demos/{}.npz", args.env)));
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir)?;
    }
    demos.save(&out)?;
    println!("wrote {}", out.display());
    println!("{}", demos.stats()?);
    Ok(())
}
