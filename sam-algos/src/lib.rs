//! Learners of `sam`: SAM, the off-policy adversarial imitation learner of Blondé & Kalousis
//! (AISTATS 2019), and its baseline GAIL with TRPO or PPO.
//!
//! This crate is being built issue by issue (see `docs/ARCHITECTURE.md`); the learners will
//! implement their parts through the traits of [`sam_core`]: actors are
//! [`Policy`](sam_core::Policy)s, critics [`Critic`](sam_core::Critic)s and the discriminator a
//! [`RewardModel`](sam_core::RewardModel).
#![warn(missing_docs)]

pub use sam_core;
