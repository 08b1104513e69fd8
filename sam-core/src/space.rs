//! Observation and action spaces.

use crate::CoreError;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// A box in `R^n`: per-dimension bounds `low[i] <= x[i] <= high[i]` (bounds may be infinite).
///
/// Observations and actions cross the [`Env`](crate::Env) boundary as flat `f32` vectors whose
/// length is [`BoxSpace::dim`]; `shape` records the logical shape (for these tasks always `[n]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxSpace {
    low: Vec<f32>,
    high: Vec<f32>,
    shape: Vec<usize>,
}

impl BoxSpace {
    /// A flat box from its bounds.
    ///
    /// # Errors
    /// [`CoreError::InvalidSpace`] if the bounds differ in length, contain NaN, or `low > high`.
    ///
    /// ```
    /// let s = sam_core::BoxSpace::new(vec![-1.0, -2.0], vec![1.0, 2.0])?;
    /// assert_eq!(s.dim(), 2);
    /// assert!(sam_core::BoxSpace::new(vec![1.0], vec![0.0]).is_err());
    /// # Ok::<(), sam_core::CoreError>(())
    /// ```
    pub fn new(low: Vec<f32>, high: Vec<f32>) -> Result<Self, CoreError> {
        if low.len() != high.len() {
            return Err(CoreError::InvalidSpace(format!(
                "low has {} elements, high has {}",
                low.len(),
                high.len()
            )));
        }
        for (i, (l, h)) in low.iter().zip(&high).enumerate() {
            if l.is_nan() || h.is_nan() || l > h {
                return Err(CoreError::InvalidSpace(format!(
                    "dimension {i}: low {l} and high {h} do not form an interval"
                )));
            }
        }
        let shape = vec![low.len()];
        Ok(Self { low, high, shape })
    }

    /// An unbounded box of `dim` dimensions (typical for observations).
    pub fn unbounded(dim: usize) -> Self {
        Self {
            low: vec![f32::NEG_INFINITY; dim],
            high: vec![f32::INFINITY; dim],
            shape: vec![dim],
        }
    }

    /// Lower bounds.
    pub fn low(&self) -> &[f32] {
        &self.low
    }

    /// Upper bounds.
    pub fn high(&self) -> &[f32] {
        &self.high
    }

    /// Logical shape.
    pub fn shape(&self) -> &[usize] {
        &self.shape
    }

    /// Number of scalar elements.
    pub fn dim(&self) -> usize {
        self.low.len()
    }

    /// Whether every bound is finite.
    pub fn is_bounded(&self) -> bool {
        self.low.iter().chain(&self.high).all(|v| v.is_finite())
    }

    /// Whether `x` has the right length and lies inside the box.
    pub fn contains(&self, x: &[f32]) -> bool {
        x.len() == self.dim()
            && x.iter()
                .zip(self.low.iter().zip(&self.high))
                .all(|(v, (l, h))| *l <= *v && *v <= *h)
    }

    /// Clamps `x` into the box in place (NaN stays NaN).
    pub fn clip(&self, x: &mut [f32]) {
        for (v, (l, h)) in x.iter_mut().zip(self.low.iter().zip(&self.high)) {
            *v = v.clamp(*l, *h);
        }
    }

    /// A uniform sample for bounded dimensions; unbounded ones get a standard normal draw.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec<f32> {
        self.low
            .iter()
            .zip(&self.high)
            .map(|(&l, &h)| {
                if l.is_finite() && h.is_finite() {
                    if l == h { l } else { rng.random_range(l..=h) }
                } else {
                    rand_distr_normal(rng)
                }
            })
            .collect()
    }
}

/// Box-Muller standard normal, so that sam-core does not need rand_distr.
fn rand_distr_normal<R: Rng + ?Sized>(rng: &mut R) -> f32 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// Static description of an environment, as in Gymnasium's registry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvSpec {
    /// Identifier such as `"Hopper-v5"`.
    pub id: String,
    /// Step limit applied by the [`TimeLimit`](crate::TimeLimit) wrapper, if any.
    pub max_episode_steps: Option<usize>,
    /// Return above which the task counts as solved, if defined.
    pub reward_threshold: Option<f64>,
    /// Mean return of a uniformly random policy, if measured: the zero of the normalised score
    /// `(R - R_random) / (R_expert - R_random)` (see [`EnvSpec::normalized_score`]).
    #[serde(default)]
    pub random_return: Option<f64>,
}

impl EnvSpec {
    /// The normalised score `(ret - R_random) / (expert - R_random)` of a return `ret`: 0 for
    /// the random policy, 1 for the expert whose mean return is `expert`. `None` when the task
    /// has no [`random_return`](Self::random_return) or `expert` does not exceed it.
    ///
    /// ```
    /// use sam_core::EnvSpec;
    /// let spec = EnvSpec {
    ///     id: "Reacher-v5".into(),
    ///     max_episode_steps: Some(50),
    ///     reward_threshold: Some(-3.75),
    ///     random_return: Some(-42.83),
    /// };
    /// // Reacher's returns are negative: an expert at -4.8, a learner at -8.6.
    /// let score = spec.normalized_score(-8.6, -4.8).unwrap();
    /// assert!((score - 0.9001).abs() < 1e-3);
    /// ```
    pub fn normalized_score(&self, ret: f64, expert: f64) -> Option<f64> {
        normalized_score(ret, self.random_return?, expert)
    }
}

/// The normalised score `(ret - random) / (expert - random)`: 0 at the random policy's mean
/// return `random`, 1 at the expert's `expert`. `None` when `expert` does not exceed `random`
/// or `ret` is not finite.
pub fn normalized_score(ret: f64, random: f64, expert: f64) -> Option<f64> {
    (expert > random && ret.is_finite()).then(|| (ret - random) / (expert - random))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn contains_and_clip() {
        let s = BoxSpace::new(vec![-1.0, 0.0], vec![1.0, 2.0]).unwrap();
        assert!(s.contains(&[0.5, 2.0]));
        assert!(!s.contains(&[0.5, 2.5]));
        assert!(!s.contains(&[0.5]));
        let mut x = [3.0, -1.0];
        s.clip(&mut x);
        assert_eq!(x, [1.0, 0.0]);
        assert!(s.is_bounded());
        assert!(!BoxSpace::unbounded(3).is_bounded());
    }

    #[test]
    fn sample_stays_inside_and_is_seeded() {
        let s = BoxSpace::new(vec![-3.0; 4], vec![3.0; 4]).unwrap();
        let mut a = rand::rngs::StdRng::seed_from_u64(7);
        let mut b = rand::rngs::StdRng::seed_from_u64(7);
        for _ in 0..100 {
            let x = s.sample(&mut a);
            assert!(s.contains(&x));
            assert_eq!(x, s.sample(&mut b));
        }
    }

    #[test]
    fn invalid_spaces_are_errors() {
        assert!(BoxSpace::new(vec![0.0], vec![1.0, 2.0]).is_err());
        assert!(BoxSpace::new(vec![f32::NAN], vec![1.0]).is_err());
    }
}
