//! Exploration noise: Gaussian, Ornstein-Uhlenbeck, and adaptive parameter noise.

use crate::nn::{Mlp, perturb_mlp};
use burn::tensor::backend::Backend;
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// Independent Gaussian action noise `N(0, std^2)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaussianNoise {
    /// Standard deviation.
    pub std: f64,
}

impl GaussianNoise {
    /// Adds noise to `action` in place.
    pub fn apply<R: Rng + ?Sized>(&self, action: &mut [f32], rng: &mut R) {
        for a in action {
            *a += (self.std * rng.sample::<f64, _>(StandardNormal)) as f32;
        }
    }
}

/// Ornstein-Uhlenbeck process noise:
/// `x <- x + theta (mu - x) dt + sigma sqrt(dt) N(0, 1)`, with `mu = 0`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OuNoise {
    /// Mean reversion rate (0.15).
    pub theta: f64,
    /// Scale (SAM: 0.2).
    pub sigma: f64,
    /// Time step (0.01).
    pub dt: f64,
    state: Vec<f64>,
}

impl OuNoise {
    /// A process of `dim` dimensions starting at 0.
    pub fn new(dim: usize, sigma: f64, theta: f64, dt: f64) -> Self {
        Self {
            theta,
            sigma,
            dt,
            state: vec![0.0; dim],
        }
    }

    /// Resets the state to 0 (at episode starts).
    pub fn reset(&mut self) {
        self.state.iter_mut().for_each(|x| *x = 0.0);
    }

    /// Current state.
    pub fn state(&self) -> &[f64] {
        &self.state
    }

    /// Advances the process and adds it to `action`.
    pub fn apply<R: Rng + ?Sized>(&mut self, action: &mut [f32], rng: &mut R) {
        self.apply_scaled(action, 1.0, rng);
    }

    /// Advances the process and adds `scale` times it to `action` (a noise schedule's factor;
    /// the process itself, and so the random stream, is the same whatever the scale).
    ///
    /// ```
    /// use rand::SeedableRng;
    /// use sam_algos::noise::OuNoise;
    /// let (mut full, mut half) = (OuNoise::new(2, 0.2, 0.15, 0.01), OuNoise::new(2, 0.2, 0.15, 0.01));
    /// let (mut a, mut b) = ([0.0f32; 2], [0.0f32; 2]);
    /// full.apply(&mut a, &mut rand::rngs::StdRng::seed_from_u64(0));
    /// half.apply_scaled(&mut b, 0.5, &mut rand::rngs::StdRng::seed_from_u64(0));
    /// assert_eq!(full.state(), half.state());
    /// assert!((b[0] - 0.5 * a[0]).abs() < 1e-7 && (b[1] - 0.5 * a[1]).abs() < 1e-7);
    /// ```
    pub fn apply_scaled<R: Rng + ?Sized>(&mut self, action: &mut [f32], scale: f64, rng: &mut R) {
        for (x, a) in self.state.iter_mut().zip(action) {
            *x += self.theta * (0.0 - *x) * self.dt
                + self.sigma * self.dt.sqrt() * rng.sample::<f64, _>(StandardNormal);
            *a += (scale * *x) as f32;
        }
    }
}

/// Adaptive parameter-space noise (Plappert et al. 2018): the actor's weights are perturbed
/// with `N(0, std^2)`, and `std` is adapted so that the induced change in actions, measured as
/// `sqrt(mean((mu(s) - mu~(s))^2))` on a batch of states, tracks `target`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveParamNoise {
    /// Current parameter std.
    pub std: f64,
    /// Target action-space distance (SAM: 0.2).
    pub target: f64,
    /// Multiplicative adaptation factor (1.01).
    pub factor: f64,
}

impl AdaptiveParamNoise {
    /// Noise starting at `initial_std` with action-space target `target`.
    pub fn new(initial_std: f64, target: f64) -> Self {
        Self {
            std: initial_std,
            target,
            factor: 1.01,
        }
    }

    /// Shrinks `std` when the measured distance exceeds the target, grows it otherwise.
    pub fn adapt(&mut self, distance: f64) {
        if distance > self.target {
            self.std /= self.factor;
        } else {
            self.std *= self.factor;
        }
    }

    /// A copy of `actor` with every linear weight and bias perturbed by `N(0, std^2)` (layer
    /// norm parameters are left alone, as in the original).
    pub fn perturb<B: Backend, R: Rng + ?Sized>(&self, actor: &Mlp<B>, rng: &mut R) -> Mlp<B> {
        perturb_mlp(actor, self.std, rng)
    }

    /// `sqrt(mean((a - b)^2))` of two action batches.
    pub fn distance(a: &[f32], b: &[f32]) -> f64 {
        let n = a.len().max(1) as f64;
        (a.iter()
            .zip(b)
            .map(|(x, y)| f64::from(x - y).powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
    }
}
