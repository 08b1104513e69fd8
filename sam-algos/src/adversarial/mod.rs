//! The adversarial reward model SAM and GAIL share: a discriminator over normalised `(s, a)`
//! trained with the logistic loss (expert = 1), one-sided label smoothing and a gradient
//! penalty, its reward variants, and the one discriminator step both learners call; the
//! [`RewardLearner`] seam (learned or [`FixedReward`]) and the [`StandardReward`] a config picks;
//! the gradient penalty ([`gradient_penalty`], [`GpNorm`]).

mod files;
mod gp;
mod learner;
mod losses;
mod network;
#[cfg(test)]
mod tests;

use crate::AlgoError;
use crate::absorbing::is_absorbing;
use crate::nn::{Activation, Init, Mlp, MlpConfig};
use crate::nn::{gather_rows, tensor2, values};
use crate::normalize::ObsNormalizer;
use crate::optim::{adam, apply_averaged};
use crate::parallel::AllReduce;
use crate::records::{StateReader, StateWriter};
use burn::module::AutodiffModule;
use burn::optim::{Adam, GradientsParams, adaptor::OptimizerAdaptor};
use burn::tensor::{Tensor, activation, backend::AutodiffBackend};
pub(crate) use files::DiscNorms;
#[cfg(test)]
pub(crate) use files::downgrade_disc_norms;
pub use gp::{GpNorm, gradient_penalty, gradient_penalty_grouped, gradient_penalty_weighted};
pub use learner::{EnvReward, FixedReward, RewardLearner, StandardReward, StandardScorer};
pub(crate) use learner::{absorbing_reward, score_rows};
pub use losses::discriminator_loss;
use losses::{fraction, mean, reward_from_logits};
pub use network::{Discriminator, RewardScorer};
use rand::Rng;
use sam_core::{RewardModel, Transitions};
use serde::{Deserialize, Serialize};

/// Which function of the discriminator's output `D = sigmoid(logit)` is the reward (seed,
/// section 2; `Logit` is not in the paper).
///
/// The sign matters on tasks that end early: a reward that is always positive (`Saturating`)
/// pays for surviving, one that is always negative (`NonSaturating`) pays for ending the episode
/// (Kostrikov et al. 2019); `Logit` is positive where the expert is likelier and negative
/// elsewhere.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum RewardKind {
    /// `-log(1 - D(s, a) + 1e-8)`, always >= 0 (the paper's choice).
    Saturating,
    /// `log(D(s, a) + 1e-8)`, always <= 0.
    NonSaturating,
    /// `log D - log(1 - D)`, i.e. the logit itself (the AIRL / DAC form), of either sign.
    ///
    /// Unsuitable for tasks that end early without DAC's absorbing states
    /// ([`crate::absorbing`], `absorbing_states = true`): without them, on Hopper-v5 the
    /// policy learned to fall within 7 steps (docs/RESULTS.md).
    Logit,
}

/// Where the actor-critic's reward comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum RewardSource {
    /// The discriminator (adversarial imitation: SAM).
    Discriminator,
    /// The environment's own reward: the same learner as plain DDPG-style RL (no
    /// discriminator, no demonstrations needed).
    Environment,
}

/// How a [`Discriminator`] is trained (SAM and GAIL fill it from their configs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscTraining {
    /// Adam learning rate.
    pub lr: f64,
    /// One-sided label smoothing: expert labels drawn from `U(0.7, 1.2)`.
    pub label_smoothing: bool,
    /// Gradient penalty coefficient (0 disables).
    pub gp_coef: f64,
    /// Weight of the entropy bonus: the loss is the logistic loss minus this times the mean
    /// Bernoulli entropy of `D` over all rows ([`discriminator_loss`]; 0 disables).
    pub entropy_coef: f64,
    /// Standard deviation of the instance noise: Gaussian noise added to every input column
    /// (normalised observation and action) of the expert and policy rows the update trains on,
    /// and so to the penalty's interpolates between them (0 disables; rewards are scored on
    /// clean rows). See [`Discriminator::update`].
    pub input_noise: f64,
    /// Which gradient norm the penalty pulls towards 1.
    pub gp_norm: GpNorm,
    /// Global gradient-norm clip after averaging over workers.
    pub clip_norm: f64,
}

/// Losses of one discriminator update.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct DiscStats {
    /// Logistic loss.
    pub loss: f64,
    /// Gradient penalty (already times its coefficient).
    pub penalty: f64,
    /// Mean `D` on expert rows.
    pub d_expert: f64,
    /// Mean `D` on policy rows.
    pub d_policy: f64,
    /// Accuracy on expert rows: the fraction with `D > 0.5`.
    #[serde(default)]
    pub acc_expert: f64,
    /// Accuracy on policy rows: the fraction with `D < 0.5`.
    #[serde(default)]
    pub acc_policy: f64,
}

/// The expert `(s, a)` rows a discriminator is trained against.
#[derive(Debug, Clone, Default)]
pub struct ExpertRows {
    /// Observations, row-major `[rows, obs_dim]`.
    pub obs: Vec<f32>,
    /// Actions, row-major `[rows, act_dim]`.
    pub act: Vec<f32>,
    obs_dim: usize,
    act_dim: usize,
}

impl ExpertRows {
    /// Rows from flat observations and actions.
    pub fn new(obs: Vec<f32>, act: Vec<f32>, obs_dim: usize, act_dim: usize) -> Self {
        Self {
            obs,
            act,
            obs_dim,
            act_dim,
        }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.act.len() / self.act_dim.max(1)
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.act.is_empty()
    }

    /// `n` rows drawn uniformly with replacement: `(obs, act)`.
    pub fn sample<R: Rng + ?Sized>(&self, n: usize, rng: &mut R) -> (Vec<f32>, Vec<f32>) {
        let rows = self.len();
        let idx: Vec<usize> = (0..n).map(|_| rng.random_range(0..rows)).collect();
        (
            gather_rows(&self.obs, self.obs_dim, &idx),
            gather_rows(&self.act, self.act_dim, &idx),
        )
    }
}

/// One group's part of a discriminator step: its policy rows and as many expert rows, with the
/// generator its random draws (labels, interpolation) come from.
pub struct DiscPart<'a, R: Rng + ?Sized> {
    /// Policy observations.
    pub policy_obs: &'a [f32],
    /// Policy actions.
    pub policy_act: &'a [f32],
    /// Expert observations.
    pub expert_obs: &'a [f32],
    /// Expert actions.
    pub expert_act: &'a [f32],
    /// This part's generator.
    pub rng: &'a mut R,
}

/// Test support for the configs that fill a [`DiscTraining`] (SAM's and GAIL's): their two
/// discriminator regularisers are checked (negative, NaN and infinite values name their field)
/// and reach the discriminator, and both are off in `default`. `config(entropy_coef,
/// input_noise)` sets the two fields on the default config and returns its validation and its
/// [`DiscTraining`].
#[cfg(test)]
pub(crate) fn assert_disc_regularisers_are_checked(
    default: DiscTraining,
    config: impl Fn(f64, f64) -> (Result<(), AlgoError>, DiscTraining),
) {
    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        for (name, c, s) in [
            ("disc_entropy_coef", bad, 0.0),
            ("disc_input_noise", 0.0, bad),
        ] {
            match config(c, s).0 {
                Err(AlgoError::Config { field, .. }) => assert_eq!(field, name),
                other => panic!("{name} = {bad}: expected a config error, got {other:?}"),
            }
        }
    }
    for (c, s) in [(0.3, 0.0), (0.0, 0.3)] {
        let (valid, t) = config(c, s);
        assert!(valid.is_ok(), "({c}, {s}): {valid:?}");
        assert_eq!((t.entropy_coef, t.input_noise), (c, s));
    }
    assert_eq!((default.entropy_coef, default.input_noise), (0.0, 0.0));
}
