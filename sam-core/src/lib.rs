//! Core traits and types of `sam`, the sample-efficient imitation learning crates.
//!
//! This crate holds what every other `sam` crate agrees on:
//!
//! - [`Env`], with Gymnasium's semantics: [`Env::reset`] takes an optional seed,
//!   [`Env::step`] returns a [`Step`] with `terminated` and `truncated` kept apart, and
//!   [`TimeLimit`] is the only source of truncation. Spaces are [`BoxSpace`]s, and an [`EnvSpec`]
//!   names the task. [`check_env`] checks that an implementation honours the contract.
//! - The learner-facing traits, generic over burn's [`Backend`](burn::tensor::backend::Backend):
//!   [`Policy`] (deterministic actor or the mean of a stochastic policy), [`StochasticPolicy`]
//!   with its [`DiagGaussian`] (log-probabilities, entropy, KL), [`Critic`] (`Q(s, a)`),
//!   [`ValueFunction`] (`V(s)`), [`PerturbablePolicy`] (parameter noise) and [`RewardModel`]
//!   (`r(s, a, s')` over [`Transitions`]: a discriminator, the environment's reward, or any
//!   fixed function). These are the seams of `sam-algos`' learners.
//! - [`Actor`]: anything that picks an action for a flat observation (closures included).
//! - Error enums: [`EnvError`], [`CoreError`], [`CheckError`].
//! - [`testing::PointEnv`] and [`testing::Countdown`], tiny deterministic environments for
//!   tests.
//!
//! # Example
//! ```
//! use sam_core::{Env, TimeLimit, testing::PointEnv};
//!
//! let mut env = TimeLimit::new(PointEnv::new(), 50);
//! let mut obs = env.reset(Some(7))?;
//! let mut ret = 0.0;
//! loop {
//!     // A proportional controller pushes the point mass back to the origin.
//!     let action = [(-2.0 * obs[0] - 3.0 * obs[1]).clamp(-1.0, 1.0)];
//!     let step = env.step(&action)?;
//!     ret += step.reward;
//!     obs = step.obs;
//!     if step.terminated || step.truncated {
//!         assert!(step.truncated && !step.terminated);
//!         break;
//!     }
//! }
//! assert!(ret > -5.0);
//! # Ok::<(), sam_core::EnvError>(())
//! ```
#![warn(missing_docs)]

mod actor;
mod checker;
mod env;
mod error;
mod policy;
mod quiet;
mod space;
pub mod testing;

pub use actor::Actor;
/// The burn version every trait here is generic over (`Tensor`, `Backend`, `Module`), so that a
/// crate depending on sam needs no burn dependency of its own and cannot pick a mismatched one.
pub use burn;
pub use checker::{CheckReport, check_env};
pub use env::{Env, EnvSnapshot, Step, TimeLimit, random_policy_returns, validate_action};
pub use error::{CheckError, CoreError, EnvError};
pub use policy::{
    Critic, DiagGaussian, PerturbablePolicy, Policy, RewardModel, StochasticPolicy, Transitions,
    ValueFunction, act_flat,
};
pub use quiet::catch_panic_quietly;
pub use space::{BoxSpace, EnvSpec, normalized_score};
