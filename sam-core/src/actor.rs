//! Acting in an environment from flat observations.

use crate::CoreError;

/// Something that chooses an action for a flat observation: a deterministic policy wrapped for
/// acting, an exploring actor, a scripted controller or a closure.
///
/// Closures `FnMut(&[f32]) -> Vec<f32>` are actors:
/// ```
/// use sam_core::Actor;
/// let mut zero = |_obs: &[f32]| vec![0.0_f32];
/// assert_eq!(zero.act(&[1.0, 2.0])?, vec![0.0]);
/// # Ok::<(), sam_core::CoreError>(())
/// ```
pub trait Actor {
    /// The action for `obs`.
    ///
    /// # Errors
    /// Implementation-specific, typically [`CoreError::Shape`] for a wrong observation length.
    fn act(&mut self, obs: &[f32]) -> Result<Vec<f32>, CoreError>;
}

impl<F: FnMut(&[f32]) -> Vec<f32>> Actor for F {
    fn act(&mut self, obs: &[f32]) -> Result<Vec<f32>, CoreError> {
        Ok(self(obs))
    }
}
