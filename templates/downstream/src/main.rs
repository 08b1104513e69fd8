//! SAM driven from your own crate: a reward model defined here (nowhere in sam), the library's
//! actor and critic, a few iterations on InvertedPendulum-v5, then the results read back.
//!
//! ```text
//! cargo run --release
//! ```

use sam::algos::adversarial::FixedReward;
use sam::algos::parallel::{Single, in_pool};
use sam::algos::sam::{Collector, SamLearner, SamNetworks, SamParts};
use sam::algos::{CpuAutodiff, SamConfig};
use sam::burn::tensor::{Tensor, backend::Backend};
use sam::core::{Env, RewardModel, Transitions};
use std::error::Error;

/// Your reward model: the pole's uprightness `1 - theta^2` (observation 1 is the angle). SAM's
/// learner scores every transition it samples with it, where it would otherwise use its
/// discriminator; no demonstrations are needed.
#[derive(Debug, Clone, Copy)]
struct Uprightness;

impl<B: Backend> RewardModel<B> for Uprightness {
    fn reward(&self, t: &Transitions<B>) -> Tensor<B, 2> {
        let theta = t.obs.clone().slice([0..t.obs.dims()[0], 1..2]);
        theta.powi_scalar(2).neg().add_scalar(1.0)
    }
}

/// Mean return of the noise-free actor over `episodes` evaluation episodes.
fn evaluate(env: &mut dyn Env, act: &dyn Fn(&[f32]) -> Vec<f32>, episodes: u64) -> f64 {
    let mut total = 0.0;
    for e in 0..episodes {
        let Ok(mut obs) = env.reset(Some(10_000_000 + e)) else {
            return f64::NAN;
        };
        while let Ok(step) = env.step(&act(&obs)) {
            total += step.reward;
            if step.done() {
                break;
            }
            obs = step.obs;
        }
    }
    total / episodes as f64
}

fn main() -> Result<(), Box<dyn Error>> {
    // The paper's schedule with 2 collectors and a short budget.
    let cfg = SamConfig {
        workers: 2,
        interactions: 1600,
        seed: 2,
        ..SamConfig::default()
    };
    cfg.validate()?;
    let id = "InvertedPendulum-v5";
    let device = Default::default();
    let mut eval_env = sam::envs::make(id)?;
    let obs_dim = eval_env.observation_space().dim();
    let space = eval_env.action_space().clone();

    let evaluations = in_pool(
        cfg.update_threads,
        || -> Result<_, Box<dyn Error + Send + Sync>> {
            // The library's actor and critic, your reward.
            let nets = SamNetworks::<CpuAutodiff>::new(obs_dim, &space, &cfg, &device);
            let parts = SamParts {
                actor: nets.actor,
                critic: nets.critic,
                reward: FixedReward(Uprightness),
            };
            let mut learner =
                SamLearner::with_parts(parts, obs_dim, &space, None, cfg.clone(), Single, &device)?;
            let mut collectors = Vec::new();
            for rank in 0..cfg.workers {
                let env: Box<dyn Env> = Box::new(sam::envs::make(id)?);
                collectors.push(Collector::new(
                    rank,
                    env,
                    learner.policy().0,
                    &cfg,
                    &device,
                )?);
            }
            learner.start(&mut collectors)?;
            let per_iteration = cfg.workers * cfg.rollout_steps;
            let mut evaluations = Vec::new();
            for it in 1..=cfg.interactions / per_iteration {
                learner.collect(&mut collectors)?;
                for _ in 0..cfg.train_steps {
                    learner.train_step(&mut collectors)?;
                }
                if it % 25 == 0 {
                    let ret = evaluate(&mut eval_env, &|o| learner.act_eval(o), 2);
                    evaluations.push((it * per_iteration, ret));
                }
            }
            Ok(evaluations)
        },
    )?
    .map_err(|e| e as Box<dyn Error>)?;

    // Read the results: every evaluation and the best one.
    for (interactions, ret) in &evaluations {
        println!("interactions {interactions:>5}  eval return {ret:7.1}");
    }
    let (at, best) = evaluations
        .iter()
        .copied()
        .fold((0, f64::MIN), |a, e| if e.1 > a.1 { e } else { a });
    println!("best eval return {best:.1} at {at} interactions (1000 is the task's maximum)");
    Ok(())
}
