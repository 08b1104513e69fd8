//! SAM (Blondé & Kalousis, AISTATS 2019): off-policy adversarial imitation. A DDPG-style
//! actor-critic (layer norm, 1-step + n-step TD, Pop-Art, prioritised replay, parameter + OU
//! noise) learns from the reward of a discriminator trained to tell expert from policy
//! `(s, a)` pairs (gradient penalty, one-sided label smoothing).
//!
//! - [`config`]: [`SamConfig`], every default the paper's (seed supplementary, figure 3) or
//!   the original code's (the repository's `docs/DEFAULTS.md`), and named [`SamPreset`]s.
//! - [`collector`]: a worker's env, replay memory, noise and generator ([`Collector`]).
//! - [`learner`]: the one set of networks, updated on all collectors' stacked sub-batches
//!   ([`SamLearner`]), generic over its actor ([`SamActor`]), critic ([`SamCritic`]) and
//!   reward ([`RewardLearner`](crate::adversarial::RewardLearner)); [`SamNetworks`] are the paper's.
//! - [`run`]: [`train_sam`] / [`resume_sam`] (threads, evaluation, logs, checkpoints), and
//!   [`train_sam_with`] / [`resume_sam_with`]: the same run with pieces of one's own.

pub mod collector;
pub mod config;
pub mod learner;
pub mod run;
pub(crate) mod state;

pub use collector::Collector;
pub use config::{DiscWindowRows, SamConfig, SamPreset};
pub use learner::{SamActor, SamCritic, SamLearner, SamNetworks, SamParts, SamStats};
pub use run::{PartsContext, SamReport, resume_sam, resume_sam_with, train_sam, train_sam_with};
