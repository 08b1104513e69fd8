//! A stochastic expert: a deterministic actor with Gaussian action noise, for recording the
//! harder demonstrations of the GAIL and DAC papers' settings.

use super::DemoError;
use rand::{SeedableRng, rngs::StdRng};
use rand_distr::{Distribution, StandardNormal};
use sam_core::{Actor, BoxSpace, CoreError};

/// Wraps an [`Actor`] so that every action gets independent Gaussian noise, then is clipped
/// to the action space: `a = clip(actor(obs) + relative_std * (high - low) / 2 * N(0, 1))`.
///
/// `relative_std` is in units of half the action range (0.1 on Hopper's `[-1, 1]` is a standard
/// deviation of 0.1), the parametrisation of TD3's exploration noise. The noise is seeded, so a
/// recording with [`record`](crate::record) is still reproducible from its seeds.
///
/// ```
/// use sam_core::{Env, TimeLimit, testing::PointEnv};
/// use sam_data::{GaussianActionNoise, record};
/// let mut env = TimeLimit::new(PointEnv::new(), 20);
/// let brake = |obs: &[f32]| vec![(-obs[0] - obs[1]).clamp(-1.0, 1.0)];
/// let mut noisy = GaussianActionNoise::new(brake, env.action_space(), 0.2, 3)?;
/// let demos = record(&mut env, &mut noisy, 2, 7)?;
/// assert_eq!(demos.transitions(), 40);
/// # Ok::<(), sam_data::DemoError>(())
/// ```
pub struct GaussianActionNoise<A> {
    actor: A,
    /// Per-dimension standard deviation.
    std: Vec<f32>,
    /// The box the noisy actions are clipped to.
    space: BoxSpace,
    rng: StdRng,
}

impl<A: Actor> GaussianActionNoise<A> {
    /// Noise of `relative_std` half-ranges of `space` on `actor`'s actions, drawn from a
    /// generator seeded with `seed`.
    ///
    /// # Errors
    /// [`DemoError::Invalid`] for a negative or non-finite `relative_std`, or an action space
    /// with an infinite bound (the noise scale would be infinite).
    pub fn new(
        actor: A,
        space: &BoxSpace,
        relative_std: f32,
        seed: u64,
    ) -> Result<Self, DemoError> {
        if !(relative_std.is_finite() && relative_std >= 0.0) {
            return Err(DemoError::Invalid {
                name: "relative_std",
                value: relative_std.to_string(),
                expected: "a finite standard deviation >= 0, in half action ranges".into(),
            });
        }
        let (low, high) = (space.low(), space.high());
        if low.iter().chain(high).any(|b| !b.is_finite()) {
            return Err(DemoError::Invalid {
                name: "action space",
                value: format!("{low:?} .. {high:?}"),
                expected: "finite bounds (the noise is scaled by half the action range)".into(),
            });
        }
        let std = low
            .iter()
            .zip(high)
            .map(|(l, h)| relative_std * (h - l) / 2.0)
            .collect();
        Ok(Self {
            actor,
            std,
            space: space.clone(),
            rng: StdRng::seed_from_u64(seed),
        })
    }

    /// The wrapped actor.
    pub fn into_inner(self) -> A {
        self.actor
    }
}

impl<A: Actor> Actor for GaussianActionNoise<A> {
    fn act(&mut self, obs: &[f32]) -> Result<Vec<f32>, CoreError> {
        let mut a = self.actor.act(obs)?;
        if a.len() != self.std.len() {
            return Err(CoreError::Shape {
                context: "action of the actor inside GaussianActionNoise".into(),
                expected: self.std.len(),
                got: a.len(),
            });
        }
        for (x, s) in a.iter_mut().zip(&self.std) {
            let z: f32 = StandardNormal.sample(&mut self.rng);
            *x += s * z;
        }
        self.space.clip(&mut a);
        Ok(a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn space() -> BoxSpace {
        BoxSpace::new(vec![-1.0, -2.0], vec![1.0, 2.0]).unwrap()
    }

    #[test]
    fn zero_noise_is_the_actor() {
        let mut n =
            GaussianActionNoise::new(|_: &[f32]| vec![0.3, -1.5], &space(), 0.0, 1).unwrap();
        assert_eq!(n.act(&[0.0]).unwrap(), vec![0.3, -1.5]);
    }

    #[test]
    fn noise_has_the_scaled_standard_deviation_and_stays_in_bounds() {
        let mut n = GaussianActionNoise::new(|_: &[f32]| vec![0.0, 0.0], &space(), 0.1, 5).unwrap();
        let k = 20_000;
        let (mut s0, mut s1) = (0.0f64, 0.0f64);
        for _ in 0..k {
            let a = n.act(&[0.0]).unwrap();
            s0 += f64::from(a[0]).powi(2);
            s1 += f64::from(a[1]).powi(2);
        }
        // std 0.1 x half range: 0.1 and 0.2 (k = 20 000: the estimate is within 2%).
        assert!(((s0 / k as f64).sqrt() - 0.1).abs() < 0.002);
        assert!(((s1 / k as f64).sqrt() - 0.2).abs() < 0.004);
        let mut wide =
            GaussianActionNoise::new(|_: &[f32]| vec![0.9, 1.9], &space(), 5.0, 5).unwrap();
        for _ in 0..1000 {
            let a = wide.act(&[0.0]).unwrap();
            assert!((-1.0..=1.0).contains(&a[0]) && (-2.0..=2.0).contains(&a[1]));
        }
    }

    #[test]
    fn same_seed_same_noise_and_bad_inputs_are_errors() {
        let draw = |seed| {
            let mut n =
                GaussianActionNoise::new(|_: &[f32]| vec![0.0, 0.0], &space(), 0.3, seed).unwrap();
            (0..5).map(|_| n.act(&[0.0]).unwrap()).collect::<Vec<_>>()
        };
        assert_eq!(draw(9), draw(9));
        assert_ne!(draw(9), draw(10));
        for bad in [-0.1, f32::NAN, f32::INFINITY] {
            assert!(GaussianActionNoise::new(|_: &[f32]| vec![0.0], &space(), bad, 0).is_err());
        }
        let unbounded = BoxSpace::new(vec![f32::NEG_INFINITY], vec![1.0]).unwrap();
        assert!(GaussianActionNoise::new(|_: &[f32]| vec![0.0], &unbounded, 0.1, 0).is_err());
        let mut short = GaussianActionNoise::new(|_: &[f32]| vec![0.0], &space(), 0.1, 0).unwrap();
        assert!(short.act(&[0.0]).is_err());
    }
}
