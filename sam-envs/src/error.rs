//! Errors of sam-envs.

use sam_core::EnvError;
use thiserror::Error;

/// What can go wrong when building or running a MuJoCo environment.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum EnvsError {
    /// `make` was given an id that is not registered.
    #[error("unknown environment id `{id}`; known ids: {}", known.join(", "))]
    UnknownId {
        /// The id that was asked for.
        id: String,
        /// The ids that exist.
        known: Vec<&'static str>,
    },
    /// MuJoCo could not compile the model.
    #[error("cannot load MuJoCo model from {origin}: {message}")]
    Model {
        /// File path or `"<string>"`.
        origin: String,
        /// MuJoCo's message.
        message: String,
    },
    /// A body, site or joint the task needs is not in the model.
    #[error("the model has no {kind} named `{name}`")]
    MissingName {
        /// `body`, `site`, ...
        kind: &'static str,
        /// The name looked up.
        name: String,
    },
    /// The model does not fit the task (for example its number of actuators).
    #[error("model does not fit the task: {0}")]
    Incompatible(String),
    /// An environment error.
    #[error(transparent)]
    Env(#[from] EnvError),
}
