//! Building registered tasks by id.

use crate::tasks::{Hopper, InvertedDoublePendulum, InvertedPendulum, Reacher, Walker2d};
use crate::{EnvsError, PhysicsEnv};

/// The ids [`make`] knows.
pub const ENV_IDS: [&str; 5] = [
    "InvertedPendulum-v5",
    "InvertedDoublePendulum-v5",
    "Reacher-v5",
    "Hopper-v5",
    "Walker2d-v5",
];

/// Builds a registered task with its default options, wrapped in a
/// [`TimeLimit`](crate::TimeLimit) of its step limit (1000, or 50 for Reacher).
///
/// The result implements [`Env`](crate::Env) and [`PhysicsEnv`]; it must be reset before the
/// first step.
///
/// # Errors
/// [`EnvsError::UnknownId`], listing the known ids.
pub fn make(id: &str) -> Result<Box<dyn PhysicsEnv>, EnvsError> {
    Ok(match id {
        "InvertedPendulum-v5" => Box::new(InvertedPendulum::env()?.time_limited()),
        "InvertedDoublePendulum-v5" => Box::new(InvertedDoublePendulum::env()?.time_limited()),
        "Reacher-v5" => Box::new(Reacher::env()?.time_limited()),
        "Hopper-v5" => Box::new(Hopper::env()?.time_limited()),
        "Walker2d-v5" => Box::new(Walker2d::env()?.time_limited()),
        _ => return Err(unknown(id)),
    })
}

/// Like [`make`] but without the time limit (episodes end only by termination).
///
/// # Errors
/// [`EnvsError::UnknownId`], listing the known ids.
pub fn make_unlimited(id: &str) -> Result<Box<dyn PhysicsEnv>, EnvsError> {
    Ok(match id {
        "InvertedPendulum-v5" => Box::new(InvertedPendulum::env()?),
        "InvertedDoublePendulum-v5" => Box::new(InvertedDoublePendulum::env()?),
        "Reacher-v5" => Box::new(Reacher::env()?),
        "Hopper-v5" => Box::new(Hopper::env()?),
        "Walker2d-v5" => Box::new(Walker2d::env()?),
        _ => return Err(unknown(id)),
    })
}

fn unknown(id: &str) -> EnvsError {
    EnvsError::UnknownId {
        id: id.into(),
        known: ENV_IDS.to_vec(),
    }
}
