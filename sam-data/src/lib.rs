//! Data for `sam`: replay memory with n-step targets, prioritised replay, on-policy rollouts.
//!
//! - [`ReplayBuffer`]: a fixed-capacity ring over flat `f32` storage with `terminated` and
//!   `truncated` kept apart, uniform seeded sampling into typed [`Batch`]es, and n-step targets
//!   ([`NStep`]) computed at sample time (SAM uses `n = 96`).
//! - [`PrioritizedReplay`]: proportional prioritised replay on a [`SumTree`], with `alpha`,
//!   `beta`, importance weights and priority updates.
//! - [`RolloutBuffer`]: on-policy steps with GAE(lambda), bootstrapping through truncation from
//!   the value of the final observation.
//!
//! - [`Demonstrations`] of [`Trajectory`]s: `.npz` files in the native, SAM and baselines
//!   layouts, and with the `hdf5` feature Farama Minari datasets and D4RL-style HDF5 files
//!   ([`Layout`], autodetected), selection ([`Demonstrations::first`], `random`,
//!   `subsample`, `split`), [`DemoStats`], validation against an env, [`record`]ing from an
//!   [`Actor`](sam_core::Actor) (a stochastic expert: [`GaussianActionNoise`]), atomic writes.
//!
//! # Example
//! ```
//! use rand::{SeedableRng, rngs::StdRng};
//! use sam_data::{NStep, ReplayBuffer, Transition};
//!
//! let mut buf = ReplayBuffer::new(100_000, 11, 3)?;
//! let obs = [0.0f32; 11];
//! for t in 0..1000 {
//!     let truncated = t % 100 == 99; // a time limit, not a terminal state
//!     buf.push(Transition { obs: &obs, action: &[0.0; 3], reward: 1.0, next_obs: &obs,
//!                           terminated: false, truncated })?;
//! }
//! let mut rng = StdRng::seed_from_u64(0);
//! let batch = buf.sample(32, Some(NStep::new(96, 0.99)?), &mut rng)?;
//! let n = batch.nstep.as_ref().unwrap();
//! // Windows stop at the time limit but still bootstrap (discount > 0).
//! assert!(n.steps.iter().all(|&k| k <= 96));
//! assert!(n.discounts.iter().all(|&d| d > 0.0));
//! # Ok::<(), sam_data::DataError>(())
//! ```
#![warn(missing_docs)]

mod demos;
mod error;
mod prioritized;
mod replay;
mod rollout;
mod sum_tree;

pub use demos::{
    DemoError, DemoStats, Demonstrations, GaussianActionNoise, Layout, LoadOptions,
    MAX_UNLIMITED_EPISODE, Trajectory, record,
};
pub use error::DataError;
pub use prioritized::PrioritizedReplay;
pub use replay::{Batch, NStep, NStepBatch, NStepWindows, ReplayBuffer, Transition};
pub use rollout::{RolloutBuffer, RolloutStep};
pub use sum_tree::SumTree;
