//! Roll out a uniformly random policy on any registered task and report returns and speed.
//!
//! ```text
//! cargo run --release --example rollout -- --env Hopper-v5 --episodes 10 --seed 0
//! ```

#[path = "common/alloc.rs"]
mod alloc;

#[path = "common/failure.rs"]
mod failure;
use clap::Parser;
use failure::Failure;
use rand::{SeedableRng, rngs::StdRng};
use sam::core::Env;
use std::time::Instant;

/// Command-line options.
#[derive(Parser)]
#[command(about = "Random-policy rollouts on a sam MuJoCo task")]
struct Args {
    /// Task id, one of sam::envs::ENV_IDS.
    #[arg(long, default_value = "Hopper-v5")]
    env: String,
    /// Number of episodes.
    #[arg(long, default_value_t = 10)]
    episodes: usize,
    /// Seed of the env and of the action sampler.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

fn main() -> Result<(), Failure> {
    let args = Args::parse();
    let mut env = sam::envs::make(&args.env)?;
    let space = env.action_space().clone();
    let mut rng = StdRng::seed_from_u64(args.seed);
    println!(
        "{}: observation dim {}, action dim {}, step limit {:?}",
        env.spec().id,
        env.observation_space().dim(),
        space.dim(),
        env.spec().max_episode_steps
    );
    let start = Instant::now();
    let mut total_steps = 0usize;
    for episode in 0..args.episodes {
        let seed = (episode == 0).then_some(args.seed);
        env.reset(seed)?;
        let (mut ret, mut len) = (0.0, 0usize);
        loop {
            let step = env.step(&space.sample(&mut rng))?;
            ret += step.reward;
            len += 1;
            if step.done() {
                let why = if step.terminated {
                    "terminated"
                } else {
                    "truncated"
                };
                println!("episode {episode}: return {ret:9.3}, length {len:4} ({why})");
                break;
            }
        }
        total_steps += len;
    }
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{total_steps} steps in {secs:.3} s: {:.0} steps/s",
        total_steps as f64 / secs
    );
    Ok(())
}
