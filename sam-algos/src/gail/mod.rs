//! GAIL (Ho & Ermon 2016) as the seed paper's baseline: an on-policy Gaussian policy optimised by
//! TRPO or PPO on the reward of the same [`Discriminator`](crate::adversarial::Discriminator) SAM uses.
//!
//! Defaults are the seed's figure 2 and OpenAI baselines' GAIL (the repository's
//! `docs/DEFAULTS.md`);
//! see [`GailConfig`]. Each iteration runs `g_steps` times "collect `rollout_steps` per worker,
//! update the policy, fit the value function", then `d_steps` passes of discriminator minibatch
//! updates over the last rollout.
//!
//! - [`config`]: [`GailConfig`] and [`PolicyOptimizer`].
//! - [`worker`]: [`GailWorker`], generic over its value function ([`GailValue`]) and reward
//!   ([`RewardLearner`](crate::adversarial::RewardLearner)); [`GailParts`] are the paper's.
//! - [`trpo`]: conjugate gradient, Fisher-vector products, the trust-region step and its line
//!   search.
//! - [`run`]: [`train_gail`] / [`resume_gail`] (worker threads, evaluation, logs, checkpoints).

pub mod config;
pub mod run;
pub mod trpo;
pub mod worker;

pub use config::{GailConfig, LrSchedule, PolicyOptimizer};
pub use run::{
    GailPartsContext, GailReport, resume_gail, resume_gail_with, train_gail, train_gail_with,
};
pub use worker::{GailParts, GailRollout, GailStats, GailValue, GailWorker, SampledAction};
