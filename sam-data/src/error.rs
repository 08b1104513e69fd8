//! Errors of sam-data.

use thiserror::Error;

/// What can go wrong when storing or sampling data.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum DataError {
    /// A vector has the wrong length for the buffer it goes into.
    #[error("{what} has {got} elements, the buffer stores {expected}")]
    Dim {
        /// Which field.
        what: &'static str,
        /// Length the buffer was created with.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A value is NaN or infinite.
    #[error("{what}[{index}] is {value}: stored data must be finite")]
    NonFinite {
        /// Which field.
        what: &'static str,
        /// Index of the first offending element.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// Sampling from a buffer that holds nothing.
    #[error("cannot sample from an empty buffer: push transitions first")]
    Empty,
    /// An invalid parameter.
    #[error("invalid {name} = {value}: {expected}")]
    Invalid {
        /// Parameter name.
        name: &'static str,
        /// Given value.
        value: String,
        /// What is required.
        expected: &'static str,
    },
    /// A buffer index that does not hold a transition.
    #[error("index {index} out of range: the buffer holds {len} transitions")]
    Index {
        /// The index.
        index: usize,
        /// Number of stored transitions.
        len: usize,
    },
}

pub(crate) fn check_dim(what: &'static str, v: &[f32], expected: usize) -> Result<(), DataError> {
    if v.len() != expected {
        return Err(DataError::Dim {
            what,
            expected,
            got: v.len(),
        });
    }
    check_finite(what, v)
}

pub(crate) fn check_finite(what: &'static str, v: &[f32]) -> Result<(), DataError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(DataError::NonFinite {
            what,
            index,
            value: f64::from(v[index]),
        }),
        None => Ok(()),
    }
}
