//! The rules every demonstration decoder applies (npz and HDF5 alike): bounded inflation,
//! finite values, stored returns that match the rewards.

use super::{DemoError, Trajectory};

/// Entries above this inflated size are checked against [`BOMB_RATIO`].
pub(crate) const BOMB_MIN_BYTES: u64 = 64 << 20;
/// Largest inflation ratio accepted for an entry above [`BOMB_MIN_BYTES`] (recorded float
/// arrays compress 1-3x; flags of zeros far more, but they are small).
pub(crate) const BOMB_RATIO: u64 = 200;

/// `v` has no NaN or infinity; the first one found names `key` and its index.
pub(crate) fn check_finite(origin: &str, key: &str, v: &[f64]) -> Result<(), DemoError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(DemoError::NonFinite {
            origin: origin.into(),
            key: key.into(),
            index,
            value: v[index],
        }),
        None => Ok(()),
    }
}

/// `v` as `f32`.
pub(crate) fn to_f32(v: &[f64]) -> Vec<f32> {
    v.iter().map(|&x| x as f32).collect()
}

/// Every whole trajectory's stored return equals the sum of its rewards (to 1e-4, relative).
pub(crate) fn check_returns(origin: &str, trajs: &[Trajectory]) -> Result<(), DemoError> {
    for (i, t) in trajs.iter().enumerate() {
        if t.len() == t.episode_length {
            let sum: f64 = t.rewards.iter().sum();
            if (sum - t.episode_return).abs() > 1e-4 * t.episode_return.abs().max(1.0) {
                return Err(DemoError::Inconsistent {
                    origin: origin.into(),
                    detail: format!(
                        "trajectory {i}: stored return {} but its rewards sum to {sum}",
                        t.episode_return
                    ),
                });
            }
        }
    }
    Ok(())
}
