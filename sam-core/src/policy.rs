//! The decoupling points between learners: policies, critics and reward models.
//!
//! All of them work on batches of burn tensors and are generic over the backend `B`, so that the
//! same network runs on `NdArray`, `Flex` or `Autodiff<_>` of either. They are the seams of the
//! learners in `sam-algos`: SAM's learner takes any deterministic [`Policy`] that is a
//! [`PerturbablePolicy`] (parameter noise), any [`Critic`] and any [`RewardModel`] (the
//! discriminator, the environment's reward, or a function of the user's); GAIL's takes any
//! [`ValueFunction`] and [`RewardModel`] around its Gaussian [`StochasticPolicy`]; behavioural
//! cloning fits any [`Policy`].

use crate::CoreError;
use burn::tensor::{Tensor, TensorData, backend::Backend};

/// A policy that maps observations to actions (deterministic, or the mean of a stochastic one).
pub trait Policy<B: Backend> {
    /// The action for each observation.
    ///
    /// # Shapes
    /// - `obs`: `[batch, obs_dim]`
    /// - output: `[batch, act_dim]`
    fn act(&self, obs: Tensor<B, 2>) -> Tensor<B, 2>;
}

/// A policy with a diagonal Gaussian action distribution (GAIL's generator, BC).
pub trait StochasticPolicy<B: Backend>: Policy<B> {
    /// The action distribution for each observation.
    ///
    /// # Shapes
    /// - `obs`: `[batch, obs_dim]`
    /// - output: a [`DiagGaussian`] over `[batch, act_dim]`
    fn distribution(&self, obs: Tensor<B, 2>) -> DiagGaussian<B>;
}

/// A state-action value function `Q(s, a)` (SAM's critic).
///
/// Besides `Q(s, a)` a critic says how to keep its outputs when the return statistics move
/// (Pop-Art) and which weight penalty its loss carries; a twin critic rescales both heads and
/// returns the smaller value.
pub trait Critic<B: Backend> {
    /// `Q(s, a)` for each row.
    ///
    /// # Shapes
    /// - `obs`: `[batch, obs_dim]`, `action`: `[batch, act_dim]`
    /// - output: `[batch, 1]`
    fn q_value(&self, obs: Tensor<B, 2>, action: Tensor<B, 2>) -> Tensor<B, 2>;

    /// Every head's `Q(s, a)`, each trained towards the same targets by the critic's loss:
    /// `[q_value]` for a single critic (the default), both heads for a twin critic, whose
    /// [`Critic::q_value`] (what bootstrap targets use) is their minimum.
    ///
    /// # Shapes
    /// - `obs`: `[batch, obs_dim]`, `action`: `[batch, act_dim]`
    /// - output: one `[batch, 1]` tensor per head, the first the one priorities are taken from
    fn q_heads(&self, obs: Tensor<B, 2>, action: Tensor<B, 2>) -> Vec<Tensor<B, 2>> {
        vec![self.q_value(obs, action)]
    }

    /// The value the actor ascends: [`Critic::q_value`] by default, a twin critic's first head
    /// (TD3).
    ///
    /// # Shapes
    /// - `obs`: `[batch, obs_dim]`, `action`: `[batch, act_dim]`
    /// - output: `[batch, 1]`
    fn actor_value(&self, obs: Tensor<B, 2>, action: Tensor<B, 2>) -> Tensor<B, 2> {
        self.q_value(obs, action)
    }

    /// The same critic with its output layer rescaled from return statistics `old` to `new`
    /// (`(mean, std)` pairs) so that de-normalised outputs are preserved: the new critic's
    /// `new.1 * Q' + new.0` equals the old one's `old.1 * Q + old.0` (Pop-Art's "preserving
    /// outputs precisely", van Hasselt et al. 2016). On an autodiff backend the rescaled
    /// parameters must be fresh leaves (`detach().require_grad()`).
    fn rescale_output(self, old: (f64, f64), new: (f64, f64)) -> Self
    where
        Self: Sized;

    /// The weight penalty the critic's loss adds (times the learner's weight decay): SAM's
    /// critic returns the squared L2 norm of its hidden layers' weights. `None` for none.
    ///
    /// # Shapes
    /// - output: `[1]`
    fn weight_penalty(&self) -> Option<Tensor<B, 1>> {
        None
    }
}

/// A deterministic policy whose parameters can be perturbed, for parameter-space exploration
/// (Plappert et al. 2018; SAM's collectors act with a perturbed copy of the actor).
pub trait PerturbablePolicy<B: Backend>: Policy<B> {
    /// A copy with independent `N(0, std^2)` noise added to the parameters that parameter noise
    /// perturbs (the original code: every weight and bias but layer norm's), drawn from `rng`.
    fn perturbed(&self, std: f64, rng: &mut dyn rand::RngCore) -> Self
    where
        Self: Sized;
}

/// A state value function `V(s)` (GAIL's baseline).
pub trait ValueFunction<B: Backend> {
    /// `V(s)` for each row.
    ///
    /// # Shapes
    /// - `obs`: `[batch, obs_dim]`
    /// - output: `[batch, 1]`
    fn value(&self, obs: Tensor<B, 2>) -> Tensor<B, 2>;
}

/// The transitions a [`RewardModel`] scores: `(s, a, s')` and the environment's own reward.
///
/// # Shapes
/// - `obs`, `next_obs`: `[batch, obs_dim]`; `action`: `[batch, act_dim]`;
///   `env_reward`: `[batch, 1]`
#[derive(Debug, Clone)]
pub struct Transitions<B: Backend> {
    /// Observations `s`.
    pub obs: Tensor<B, 2>,
    /// Actions `a`.
    pub action: Tensor<B, 2>,
    /// Next observations `s'`.
    pub next_obs: Tensor<B, 2>,
    /// The environment's reward for each transition.
    pub env_reward: Tensor<B, 2>,
}

/// A reward `r(s, a, s')` for the learner to maximise: an adversarial discriminator's, the
/// environment's own (which returns [`Transitions::env_reward`]), or any fixed function.
///
/// ```
/// use burn::backend::NdArray;
/// use burn::tensor::{Tensor, TensorData};
/// use sam_core::{RewardModel, Transitions};
/// /// One per step alive: InvertedPendulum's reward, without looking at it.
/// struct Alive;
/// impl RewardModel<NdArray> for Alive {
///     fn reward(&self, t: &Transitions<NdArray>) -> Tensor<NdArray, 2> {
///         t.env_reward.ones_like()
///     }
/// }
/// let d = Default::default();
/// let t = |v: Vec<f32>, c: usize| Tensor::<NdArray, 2>::from_data(TensorData::new(v, [2, c]), &d);
/// let batch = Transitions {
///     obs: t(vec![0.0; 4], 2),
///     action: t(vec![0.0; 2], 1),
///     next_obs: t(vec![0.0; 4], 2),
///     env_reward: t(vec![0.5, 0.0], 1),
/// };
/// assert_eq!(Alive.reward(&batch).into_data().to_vec::<f32>().unwrap(), vec![1.0, 1.0]);
/// ```
pub trait RewardModel<B: Backend> {
    /// The reward for each transition.
    ///
    /// # Shapes
    /// - output: `[batch, 1]`
    fn reward(&self, transitions: &Transitions<B>) -> Tensor<B, 2>;
}

/// A diagonal Gaussian distribution over a batch of actions.
///
/// # Shapes
/// `mean` and `log_std` are both `[batch, act_dim]` (use [`DiagGaussian::with_shared_log_std`]
/// for a state-independent log-std). Log-densities, entropies and KL divergences are `[batch, 1]`,
/// summed over action dimensions.
#[derive(Debug, Clone)]
pub struct DiagGaussian<B: Backend> {
    /// Means.
    pub mean: Tensor<B, 2>,
    /// Log standard deviations.
    pub log_std: Tensor<B, 2>,
}

const LN_2PI: f64 = 1.837_877_066_409_345_3;

impl<B: Backend> DiagGaussian<B> {
    /// A distribution from per-row means and log-stds of the same shape.
    pub fn new(mean: Tensor<B, 2>, log_std: Tensor<B, 2>) -> Self {
        Self { mean, log_std }
    }

    /// A distribution whose log-std is the same for every row.
    ///
    /// # Shapes
    /// - `mean`: `[batch, act_dim]`, `log_std`: `[act_dim]`
    pub fn with_shared_log_std(mean: Tensor<B, 2>, log_std: Tensor<B, 1>) -> Self {
        let [batch, _] = mean.dims();
        let log_std = log_std.unsqueeze_dim::<2>(0).repeat_dim(0, batch);
        Self { mean, log_std }
    }

    /// Number of action dimensions.
    pub fn dim(&self) -> usize {
        self.mean.dims()[1]
    }

    /// Standard deviations.
    pub fn std(&self) -> Tensor<B, 2> {
        self.log_std.clone().exp()
    }

    /// `log p(action)`, summed over dimensions.
    ///
    /// # Shapes
    /// - `action`: `[batch, act_dim]`; output `[batch, 1]`
    pub fn log_prob(&self, action: Tensor<B, 2>) -> Tensor<B, 2> {
        let z = (action - self.mean.clone()) / self.std();
        let k = self.dim() as f64;
        (z.powi_scalar(2) * (-0.5))
            .sum_dim(1)
            .sub(self.log_std.clone().sum_dim(1))
            .sub_scalar(0.5 * k * LN_2PI)
    }

    /// Differential entropy, summed over dimensions: `sum(log_std) + k/2 (1 + ln 2 pi)`.
    pub fn entropy(&self) -> Tensor<B, 2> {
        let k = self.dim() as f64;
        self.log_std
            .clone()
            .sum_dim(1)
            .add_scalar(0.5 * k * (1.0 + LN_2PI))
    }

    /// `KL(self || other)`, summed over dimensions.
    pub fn kl(&self, other: &Self) -> Tensor<B, 2> {
        let var_p = (self.log_std.clone() * 2.0).exp();
        let var_q = (other.log_std.clone() * 2.0).exp();
        let diff2 = (self.mean.clone() - other.mean.clone()).powi_scalar(2);
        (other.log_std.clone() - self.log_std.clone() + (var_p + diff2) / (var_q * 2.0))
            .sub_scalar(0.5)
            .sum_dim(1)
    }

    /// The reparameterised sample `mean + std * noise` for standard-normal `noise`.
    ///
    /// # Shapes
    /// - `noise`: `[batch, act_dim]`; output `[batch, act_dim]`
    pub fn sample_with(&self, noise: Tensor<B, 2>) -> Tensor<B, 2> {
        self.mean.clone() + self.std() * noise
    }
}

/// Runs a [`Policy`] on one flat observation, for acting in an [`Env`](crate::Env).
///
/// Use a non-autodiff backend (burn's `module.valid()`) for acting: batch-1 inference on an
/// autodiff backend is several times slower.
///
/// # Errors
/// [`CoreError::Shape`] if `obs` is not `obs_dim` long.
///
/// ```
/// use burn::backend::NdArray;
/// use burn::tensor::Tensor;
/// use sam_core::{Policy, act_flat};
/// struct Negate;
/// impl Policy<NdArray> for Negate {
///     fn act(&self, obs: Tensor<NdArray, 2>) -> Tensor<NdArray, 2> { -obs }
/// }
/// let a = act_flat::<NdArray, _>(&Negate, &[1.0, -2.0], 2, &Default::default())?;
/// assert_eq!(a, vec![-1.0, 2.0]);
/// # Ok::<(), sam_core::CoreError>(())
/// ```
pub fn act_flat<B: Backend, P: Policy<B> + ?Sized>(
    policy: &P,
    obs: &[f32],
    obs_dim: usize,
    device: &B::Device,
) -> Result<Vec<f32>, CoreError> {
    if obs.len() != obs_dim {
        return Err(CoreError::Shape {
            context: "act_flat observation".into(),
            expected: obs_dim,
            got: obs.len(),
        });
    }
    let x = Tensor::<B, 2>::from_data(TensorData::new(obs.to_vec(), [1, obs_dim]), device);
    policy
        .act(x)
        .into_data()
        .into_vec::<f32>()
        .map_err(|e| CoreError::Shape {
            context: format!("policy output is not f32: {e:?}"),
            expected: 0,
            got: 0,
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::backend::NdArray;

    type B = NdArray<f32>;

    fn t(v: &[f32], rows: usize) -> Tensor<B, 2> {
        Tensor::from_data(
            TensorData::new(v.to_vec(), [rows, v.len() / rows]),
            &Default::default(),
        )
    }

    fn vals(x: Tensor<B, 2>) -> Vec<f32> {
        x.into_data().into_vec::<f32>().unwrap()
    }

    #[test]
    fn log_prob_matches_hand_computation() {
        // N(mu = [0, 1], sigma = [1, 2]) at a = [1, 1]:
        // -0.5*(1^2 + 0^2) - (0 + ln 2) - ln(2 pi) = -0.5 - 0.693147 - 1.837877 = -3.031024
        let d = DiagGaussian::new(t(&[0.0, 1.0], 1), t(&[0.0, 2f32.ln()], 1));
        let lp = vals(d.log_prob(t(&[1.0, 1.0], 1)));
        assert!((lp[0] - (-3.031_024)).abs() < 1e-5, "{lp:?}");
    }

    #[test]
    fn entropy_and_kl_match_closed_forms() {
        let p = DiagGaussian::new(t(&[0.0], 1), t(&[0.0], 1));
        // entropy of N(0, 1) = 0.5 * ln(2 pi e) = 1.4189385
        assert!((vals(p.entropy())[0] - 1.418_938_5).abs() < 1e-6);
        // KL(N(0,1) || N(1, 2^2)) = ln 2 + (1 + 1)/(2*4) - 0.5 = 0.693147 + 0.25 - 0.5
        let q = DiagGaussian::new(t(&[1.0], 1), t(&[2f32.ln()], 1));
        assert!((vals(p.kl(&q))[0] - 0.443_147_2).abs() < 1e-6);
        assert!(vals(p.kl(&p))[0].abs() < 1e-7);
    }

    #[test]
    fn shared_log_std_is_broadcast() {
        let d = DiagGaussian::with_shared_log_std(
            t(&[0.0, 0.0, 1.0, 1.0, 2.0, 2.0], 3),
            Tensor::from_data(
                TensorData::new(vec![0.1f32, -0.2], [2]),
                &Default::default(),
            ),
        );
        assert_eq!(d.log_std.dims(), [3, 2]);
        let s = vals(d.sample_with(t(&[1.0, 1.0, 0.0, 0.0, -1.0, -1.0], 3)));
        let e1 = 0.1f32.exp();
        let e2 = (-0.2f32).exp();
        let want = [e1, e2, 1.0, 1.0, 2.0 - e1, 2.0 - e2];
        for (a, b) in s.iter().zip(want) {
            assert!((a - b).abs() < 1e-6);
        }
    }
}
