//! `sam`: sample-efficient adversarial imitation learning on MuJoCo, in Rust.
//!
//! This facade re-exports the crates of the family:
//!
//! | module | crate | what it holds |
//! | --- | --- | --- |
//! | [`core`] | `sam-core` | `Env`, spaces, `TimeLimit`, `Policy`/`Critic`/`RewardModel` traits, `check_env` |
//! | [`envs`] | `sam-envs` | MuJoCo tasks with Gymnasium v5 semantics, `make(id)` |
//! | [`data`] | `sam-data` | demonstrations, replay and rollout buffers |
//! | [`algos`] | `sam-algos` | SAM, GAIL (TRPO/PPO) and BC learners |
//! | [`plot`] | (this crate, feature `plot`) | paper-style learning curves from run directories |
//!
//! # Example
//! ```
//! use sam::core::Env;
//! let mut env = sam::envs::make("InvertedPendulum-v5")?;
//! env.reset(Some(1))?;
//! let step = env.step(&[0.0])?;
//! assert_eq!(step.reward, 1.0);
//! # Ok::<(), sam::envs::EnvsError>(())
//! ```
#![warn(missing_docs)]

pub use sam_algos as algos;
pub use sam_core as core;
/// burn, the tensor and autodiff library the traits and learners are generic over
/// (`sam::burn::tensor::Tensor`, `sam::burn::tensor::backend::Backend`): use it to write your own
/// networks and reward models without a burn dependency of your own.
pub use sam_core::burn;
pub use sam_data as data;
pub use sam_envs as envs;

#[cfg(feature = "plot")]
pub mod plot;
