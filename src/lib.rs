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

/// The environment factory the training entry points take (`make_env(rank)`: one environment
/// per collector, `usize::MAX` for the evaluation environment), for a task of [`envs`]: every
/// rank gets `envs::make(id)`, and an unknown id or a model that does not load becomes an
/// [`algos::AlgoError`] naming the task.
///
/// ```
/// use sam::core::Env;
/// let make_env = sam::env_factory("InvertedPendulum-v5");
/// let env = make_env(0)?;
/// assert_eq!(env.spec().id, "InvertedPendulum-v5");
/// assert!(sam::env_factory("NoSuchTask-v0")(0).is_err());
/// # Ok::<(), sam::algos::AlgoError>(())
/// ```
pub fn env_factory(
    id: &str,
) -> impl Fn(usize) -> Result<Box<dyn core::Env>, algos::AlgoError> + Send + Sync + Clone + '_ {
    move |_rank| {
        let env = envs::make(id).map_err(|e| algos::AlgoError::Io {
            path: id.to_string(),
            message: e.to_string(),
        })?;
        Ok(Box::new(env) as Box<dyn core::Env>)
    }
}
