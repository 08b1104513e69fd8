//! Error types shared by every environment.

use thiserror::Error;

/// What can go wrong when an [`Env`](crate::Env) is reset or stepped.
///
/// Every variant says what was wrong and, where it helps, what to do about it.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum EnvError {
    /// The action has the wrong number of elements.
    #[error("action has {got} elements but the action space of {env} has {expected}")]
    ActionDim {
        /// Environment id.
        env: String,
        /// Length the action space requires.
        expected: usize,
        /// Length that was passed.
        got: usize,
    },
    /// The action contains NaN or an infinity.
    #[error(
        "action element {index} is {value}: actions must be finite (check the policy's output)"
    )]
    NonFiniteAction {
        /// Index of the first offending element.
        index: usize,
        /// The offending value.
        value: f32,
    },
    /// A state vector passed to `set_state` has the wrong length.
    #[error("{what} has {got} elements, the model needs {expected}")]
    StateDim {
        /// Which vector (`qpos` or `qvel`).
        what: &'static str,
        /// Required length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// A state vector contains NaN or an infinity.
    #[error("{what}[{index}] is {value}: states must be finite")]
    NonFiniteState {
        /// Which vector (`qpos` or `qvel`).
        what: &'static str,
        /// Index of the first offending element.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// `step` was called before the first `reset`, or after an episode ended.
    #[error("{0}: call reset() first")]
    NeedsReset(String),
    /// The physics simulation became unstable (MuJoCo raised a warning and reset its data).
    #[error(
        "simulation of {env} became unstable at t = {time:.4}s ({warning}); the episode cannot \
         continue: reset the env (large actions or a bad injected state usually cause this)"
    )]
    Unstable {
        /// Environment id.
        env: String,
        /// Name of the MuJoCo warning.
        warning: String,
        /// Simulation time when it was detected.
        time: f64,
    },
    /// The environment could not be built or configured.
    #[error("invalid environment: {0}")]
    Invalid(String),
    /// The environment cannot save or restore its state (checkpoints need both).
    #[error("{env} does not support {what}: implement Env::snapshot and Env::restore")]
    Unsupported {
        /// Environment id.
        env: String,
        /// The missing capability.
        what: &'static str,
    },
    /// A snapshot does not belong to this environment.
    #[error("snapshot does not fit {env}: {detail}")]
    Snapshot {
        /// Environment id.
        env: String,
        /// What does not fit.
        detail: String,
    },
}

/// Errors of spaces and of the core numerical helpers.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum CoreError {
    /// Bounds of a box have different lengths or a low bound exceeds its high bound.
    #[error("invalid box space: {0}")]
    InvalidSpace(String),
    /// Two shapes that must agree do not.
    #[error("shape mismatch in {context}: expected {expected}, got {got}")]
    Shape {
        /// Where the mismatch was found.
        context: String,
        /// Expected size.
        expected: usize,
        /// Actual size.
        got: usize,
    },
}

/// A failed [`check_env`](crate::check_env) check.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum CheckError {
    /// The environment returned an error where it should have succeeded.
    #[error("env error during check: {0}")]
    Env(#[from] EnvError),
    /// A property the [`Env`](crate::Env) contract requires does not hold.
    #[error("{env} fails check `{check}`: {detail}")]
    Violation {
        /// Environment id.
        env: String,
        /// Name of the check.
        check: &'static str,
        /// What was observed.
        detail: String,
    },
}
