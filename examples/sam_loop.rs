//! SAM top to bottom, the way the paper's figure 3 reads: W collectors with their own envs,
//! replay memories and noise feed one learner (actor, critic, discriminator). `train_sam` runs
//! the same loop with logs, evaluations on a schedule and checkpoints; this is the loop alone.
//!
//! ```text
//! cargo run --release --example sam_loop            # InvertedPendulum-v5, 10 000 interactions
//! ```
//!
//! Prints the noise-free actor's mean return every 1 600 interactions. Measured: 1 000 (the
//! expert's level) at 1 600 and at every evaluation after, 125 s for the 10 000 interactions with
//! another run sharing the 2 cores.

#[path = "common/alloc.rs"]
mod alloc;

use sam::algos::parallel::{Single, in_pool};
use sam::algos::sam::{Collector, SamLearner, SamNetworks};
use sam::algos::{CpuAutodiff, SamConfig};
use sam::core::Env;
use sam::data::Demonstrations;
use std::error::Error;

fn main() -> Result<(), Box<dyn Error>> {
    // The paper's settings (seed supplementary, figure 3): 4 workers, 4 env steps each per
    // iteration, 20 training steps of 1 discriminator and 3 actor-critic updates.
    let cfg = SamConfig {
        interactions: 10_000,
        ..SamConfig::default()
    };
    cfg.validate()?;
    let device = Default::default();
    let id = "InvertedPendulum-v5";
    // Four expert trajectories (the first of the shipped file).
    let demos = Demonstrations::load(format!("data/demos/{id}.npz"))?.first(cfg.demos)?;
    let mut eval_env = sam::envs::make(id)?;
    demos.check_env(&eval_env)?;
    let obs_dim = eval_env.observation_space().dim();
    let space = eval_env.action_space().clone();

    // The learner's compute pool: actor and critic gradients run side by side.
    in_pool(cfg.update_threads, || -> Result<(), Box<dyn Error + Send + Sync>> {
        // One set of networks (actor, critic, discriminator), initialised from the seed.
        let nets = SamNetworks::<CpuAutodiff>::new(obs_dim, &space, &cfg, &device);
        let mut learner =
            SamLearner::new(nets, obs_dim, &space, Some(&demos), cfg.clone(), Single, &device)?;
        // W collectors: env, prioritised replay, OU noise and a perturbed actor each, seeded
        // `seed + 1_000_000 * rank`.
        let mut collectors = Vec::new();
        for rank in 0..cfg.workers {
            let env: Box<dyn Env> = Box::new(sam::envs::make(id)?);
            collectors.push(Collector::new(rank, env, learner.policy().0, &cfg, &device)?);
        }
        learner.start(&mut collectors)?;

        let per_iteration = cfg.workers * cfg.rollout_steps;
        for it in 1..=cfg.interactions / per_iteration {
            // Interact: every collector acts with its perturbed actor plus OU noise and stores
            // the transitions; observation statistics are shared.
            learner.collect(&mut collectors)?;
            // Train: per step, the discriminator against expert rows (gradient penalty, label
            // smoothing), then 3 actor-critic updates on rewards re-scored by the discriminator
            // (1-step + n-step TD, Pop-Art, prioritised replay), targets by Polyak averaging.
            for _ in 0..cfg.train_steps {
                learner.train_step(&mut collectors)?;
            }
            // Evaluate the noise-free actor now and then.
            if it % 100 == 0 {
                let mut total = 0.0;
                for episode in 0..5 {
                    let mut obs = eval_env.reset(Some(10_000_000 + episode))?;
                    loop {
                        let step = eval_env.step(&learner.act_eval(&obs))?;
                        total += step.reward;
                        if step.done() {
                            break;
                        }
                        obs = step.obs;
                    }
                }
                let s = learner.stats();
                println!(
                    "interactions {:>6}  eval return {:7.1}  critic loss {:.3}  D(expert) {:.2}  D(policy) {:.2}",
                    it * per_iteration,
                    total / 5.0,
                    s.critic_loss,
                    s.disc.d_expert,
                    s.disc.d_policy
                );
            }
        }
        Ok(())
    })?
    .map_err(|e| e as Box<dyn Error>)
}
