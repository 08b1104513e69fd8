//! SAM driven from your own crate: a reward model defined here (nowhere in sam), the library's
//! actor and critic, trained through the library's run layer (`train_sam_with`: run directory,
//! logs, TensorBoard, evaluations, checkpoints) on InvertedPendulum-v5, then the saved policy
//! loaded back and rolled out with the library's `evaluate`.
//!
//! ```text
//! cargo run --release
//! ```

use sam::algos::adversarial::FixedReward;
use sam::algos::run::evaluate;
use sam::algos::sam::{PartsContext, SamParts, train_sam_with};
use sam::algos::{Cpu, CpuAutodiff, SamConfig, Saved, TrainedPolicy};
use sam::burn::tensor::{Tensor, backend::Backend};
use sam::core::{Actor, RewardModel, Transitions};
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

fn main() -> Result<(), Box<dyn Error>> {
    // The paper's schedule with 2 collectors, a short budget, an evaluation every 100
    // interactions (2 collectors x 4 steps per iteration).
    let cfg = SamConfig {
        workers: 2,
        interactions: 1600,
        seed: 2,
        eval_every: 25,
        eval_episodes: 2,
        ..SamConfig::default()
    };
    let id = "InvertedPendulum-v5";
    let run_dir = std::env::temp_dir().join(format!("sam-downstream-{}", std::process::id()));
    let make_env = sam::env_factory(id);
    // The library's actor and critic, your reward.
    let parts = |ctx: &PartsContext<'_, CpuAutodiff>| {
        let paper = ctx.paper_parts();
        Ok(SamParts {
            actor: paper.actor,
            critic: paper.critic,
            reward: FixedReward(Uprightness),
        })
    };
    let device = Default::default();
    let report = train_sam_with(parts, make_env, None, cfg, &run_dir, &device, &|p| {
        if p.evaluated {
            println!("{p}");
        }
    })?;

    // Read the results: every evaluation, the best one, and the saved policy rolled out again.
    for (interactions, ret) in &report.evaluations {
        println!("interactions {interactions:>5}  eval return {ret:7.1}");
    }
    let (at, best) = report
        .evaluations
        .iter()
        .copied()
        .fold((0, f64::MIN), |a, e| if e.1 > a.1 { e } else { a });
    println!("best eval return {best:.1} at {at} interactions (1000 is the task's maximum)");
    let mut policy = TrainedPolicy::<Cpu>::load(&run_dir, Saved::Best, &device)?;
    let mut env = sam::envs::make(id)?;
    let episodes = evaluate(&mut env, &mut |o| policy.act(o).unwrap_or_default(), 2, 7)?;
    println!("best policy, two new episodes: {episodes:?} (return, length)");
    println!("run directory: {}", run_dir.display());
    Ok(())
}
