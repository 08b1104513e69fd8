//! The adversarial reward model SAM and GAIL share: a discriminator over normalised `(s, a)`
//! trained with the logistic loss (expert = 1), one-sided label smoothing and a gradient
//! penalty, its reward variants, and the one discriminator step both learners call; the
//! [`RewardLearner`] seam (learned or [`FixedReward`]) and the [`StandardReward`] a config picks;
//! the gradient penalty ([`gradient_penalty`], [`GpNorm`]).

mod gp;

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
pub use gp::{GpNorm, gradient_penalty, gradient_penalty_grouped, gradient_penalty_weighted};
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

/// The adversarial reward model: an [`Mlp`] discriminator over normalised `(s, a)`, trained with
/// the logistic loss (expert = 1), one-sided label smoothing and a gradient penalty. Shared by
/// SAM and GAIL.
#[derive(Clone)]
pub struct Discriminator<B: AutodiffBackend> {
    /// The network (one logit per row).
    pub net: Mlp<B>,
    /// Its own observation statistics.
    pub obs_norm: ObsNormalizer,
    /// Its action statistics when it normalises actions too
    /// ([`Discriminator::with_action_normalization`]); `None` feeds raw actions (the paper's).
    pub act_norm: Option<ObsNormalizer>,
    opt: OptimizerAdaptor<Adam, Mlp<B>, B>,
    obs_dim: usize,
    act_dim: usize,
    kind: RewardKind,
    normalize_obs: bool,
}

/// Name of the discriminator's statistics file in a checkpoint (after the owner's prefix).
pub(crate) const NORMS_FILE: &str = "disc_norms.msgpack";

/// A [`Discriminator`]'s input statistics as its checkpoint file holds them.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct DiscNorms {
    /// [`Discriminator::obs_norm`].
    pub obs: ObsNormalizer,
    /// [`Discriminator::act_norm`].
    pub act: Option<ObsNormalizer>,
}

impl DiscNorms {
    /// `input` with `legacy` statistics as its `disc_norms.msgpack` when the checkpoint has no
    /// such file: a checkpoint of the formats before it (SAM's 4, GAIL's 1) kept them in the
    /// learner's state file.
    ///
    /// # Errors
    /// [`AlgoError::Checkpoint`] when the statistics cannot be encoded.
    pub(crate) fn migrate<'a>(
        legacy: Option<Self>,
        input: StateReader<'a>,
    ) -> Result<StateReader<'a>, AlgoError> {
        match legacy {
            Some(norms) if !input.contains(NORMS_FILE) => {
                let bytes = crate::records::to_msgpack(&norms)?;
                Ok(input.with_migrated(NORMS_FILE, bytes))
            }
            _ => Ok(input),
        }
    }
}

impl<B: AutodiffBackend> Discriminator<B> {
    /// A discriminator for these dimensions.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        hidden: &[usize],
        slope: f64,
        layer_norm: bool,
        kind: RewardKind,
        normalize_obs: bool,
        device: &B::Device,
    ) -> Self {
        let net = MlpConfig::new(obs_dim + act_dim, hidden.to_vec(), 1)
            .with_activation(Activation::LeakyRelu(slope))
            .with_layer_norm(layer_norm)
            .with_init(Init::HeNormal)
            .init(device);
        Self::from_net(net, obs_dim, act_dim, kind, normalize_obs)
    }

    /// A discriminator around an existing network over `obs_dim + act_dim` inputs.
    pub fn from_net(
        net: Mlp<B>,
        obs_dim: usize,
        act_dim: usize,
        kind: RewardKind,
        normalize_obs: bool,
    ) -> Self {
        Self {
            net,
            obs_norm: ObsNormalizer::new(obs_dim),
            act_norm: None,
            opt: adam(),
            obs_dim,
            act_dim,
            kind,
            normalize_obs,
        }
    }

    /// With `on`, the observation input's last column is DAC's absorbing-state indicator
    /// ([`crate::absorbing`]): the normaliser passes it and maps absorbing rows to zeros, and
    /// the gradient penalty leaves out the interpolates with the absorbing state.
    pub fn with_absorbing_states(mut self, on: bool) -> Self {
        if on {
            self.obs_norm = ObsNormalizer::with_absorbing(self.obs_dim.saturating_sub(1), true);
        }
        self
    }

    /// With `on`, actions are normalised like observations before they enter the network:
    /// `clip((a - mean) / std, -5, 5)` with running statistics of the policy and expert actions
    /// of every update (variance floor 1e-2), updated in [`Discriminator::step`] beside the
    /// observations'. Without it (the paper's and the authors' code) raw actions in `[-1, 1]`
    /// meet observations in units of their standard deviation, and the gradient penalty, which
    /// bounds the logit's slope in input units, lets the logit change far less across the range
    /// the expert's actions span than across an observation's: where the expert acts gently
    /// (Reacher's, `|a|` about 0.05), an imitator's saturated actions cost it little reward.
    pub fn with_action_normalization(mut self, on: bool) -> Self {
        self.act_norm = on.then(|| ObsNormalizer::new(self.act_dim));
        self
    }

    fn inputs(&self, obs: &[f32], act: &[f32]) -> Vec<f32> {
        let norm = self.normalize_obs.then_some(&self.obs_norm);
        disc_inputs(
            norm,
            self.act_norm.as_ref(),
            obs,
            act,
            self.obs_dim,
            self.act_dim,
        )
    }

    /// Writes the discriminator's whole trainable state into a checkpoint being staged: the
    /// network as `disc.mpk`, its Adam state as `disc_opt.mpk` and its input statistics
    /// (observations, and actions with
    /// [`Discriminator::with_action_normalization`]) as `disc_norms.msgpack`, each under the
    /// writer's prefix.
    ///
    /// # Errors
    /// [`AlgoError::Io`] or [`AlgoError::Checkpoint`] when a file cannot be written.
    pub fn save_state(&self, out: &StateWriter<'_>) -> Result<(), AlgoError> {
        out.write_module("disc.mpk", &self.net)?;
        out.write_optimizer::<B, Mlp<B>, _>("disc_opt.mpk", &self.opt)?;
        let norms = DiscNorms {
            obs: self.obs_norm.clone(),
            act: self.act_norm.clone(),
        };
        out.write_value(NORMS_FILE, &norms)
    }

    /// Restores what [`Discriminator::save_state`] wrote, each file checked against its
    /// checksum. (A checkpoint written before the statistics had their own file, SAM's format 4
    /// and GAIL's format 1, kept them in the learner's state file: the learner hands them to the
    /// reader under the current name.)
    ///
    /// # Errors
    ///
    /// [`AlgoError::Checkpoint`] when a file is missing, damaged or unreadable, or when the
    /// statistics have other dimensions than this discriminator.
    pub fn load_state(
        &mut self,
        input: &StateReader<'_>,
        device: &B::Device,
    ) -> Result<(), AlgoError> {
        self.net = input.read_module("disc.mpk", self.net.clone(), device)?;
        self.opt =
            input.read_optimizer::<B, Mlp<B>, _>("disc_opt.mpk", self.opt.clone(), device)?;
        let path = input.path(NORMS_FILE);
        if !input.contains(NORMS_FILE) {
            return Err(AlgoError::Checkpoint {
                path: path.display().to_string(),
                detail: "the discriminator's input statistics are neither in this file nor \
                         in the learner's state file; the checkpoint is incomplete, resume \
                         from an earlier one or start the run again"
                    .into(),
            });
        }
        let norms: DiscNorms = input.read_value(NORMS_FILE)?;
        let dims = |n: &ObsNormalizer| n.stats.dim();
        let act_mismatch =
            matches!((&self.act_norm, &norms.act), (Some(a), Some(b)) if dims(a) != dims(b));
        if dims(&norms.obs) != dims(&self.obs_norm) || act_mismatch {
            return Err(AlgoError::Checkpoint {
                path: path.display().to_string(),
                detail: format!(
                    "discriminator statistics of {} observation dimensions{}, expected {}{}",
                    dims(&norms.obs),
                    norms.act.as_ref().map_or(String::new(), |a| format!(
                        " and {} action dimensions",
                        dims(a)
                    )),
                    dims(&self.obs_norm),
                    self.act_norm
                        .as_ref()
                        .map_or(String::new(), |a| format!(" and {}", dims(a))),
                ),
            });
        }
        self.obs_norm = norms.obs;
        // Action statistics only where this discriminator normalises actions (a checkpoint
        // written before `disc_normalize_actions` existed has none: they start afresh).
        if let (Some(norm), Some(saved)) = (self.act_norm.as_mut(), norms.act) {
            *norm = saved;
        }
        Ok(())
    }

    /// Rewards for flat `(obs, act)` rows, computed without autodiff.
    pub fn rewards(&self, obs: &[f32], act: &[f32], device: &B::Device) -> Vec<f32> {
        self.scorer().rewards(obs, act, device)
    }

    /// A non-autodiff snapshot of the current reward function (network and statistics), which
    /// can score rows on another thread while the discriminator trains.
    pub fn scorer(&self) -> RewardScorer<B::InnerBackend> {
        RewardScorer {
            net: self.net.valid(),
            obs_norm: self.normalize_obs.then(|| self.obs_norm.clone()),
            act_norm: self.act_norm.clone(),
            obs_dim: self.obs_dim,
            act_dim: self.act_dim,
            kind: self.kind,
        }
    }

    /// The discriminator step SAM and GAIL share: merge each part's policy and expert
    /// observations (and, with [`Discriminator::with_action_normalization`], actions) into the
    /// discriminator's statistics (in part order, over `group` in rank order), then one update
    /// on all parts stacked (see [`Discriminator::update`]), then the non-finite check.
    /// `update_index` only labels the error.
    ///
    /// # Errors
    /// [`AlgoError::NonFinite`] when the loss or the penalty is not finite.
    pub fn step<G: AllReduce + ?Sized, R: Rng + ?Sized>(
        &mut self,
        parts: &mut [DiscPart<'_, R>],
        cfg: &DiscTraining,
        group: &G,
        update_index: usize,
        device: &B::Device,
    ) -> Result<DiscStats, AlgoError> {
        if self.normalize_obs {
            merge_part_rows(&mut self.obs_norm, parts, group, |p| {
                [p.policy_obs, p.expert_obs].concat()
            });
        }
        if let Some(act_norm) = &mut self.act_norm {
            merge_part_rows(act_norm, parts, group, |p| {
                [p.policy_act, p.expert_act].concat()
            });
        }
        let stats = self.update(parts, cfg, group, device);
        if !(stats.loss.is_finite() && stats.penalty.is_finite()) {
            return Err(AlgoError::NonFinite {
                what: "discriminator loss",
                value: stats.loss,
                update: update_index,
            });
        }
        Ok(stats)
    }

    /// One update on the stacked parts (each with as many expert as policy rows), gradients
    /// averaged over `group` before clipping and Adam. The loss is the mean over all rows, which
    /// equals the mean of the per-part losses for equal-sized parts; the gradient penalty's
    /// interpolates pair each part's rows, and a `GpNorm::Batch` norm is taken per part and
    /// averaged. Each part draws its expert labels (with label smoothing), then its instance
    /// noise (`cfg.input_noise > 0`: one `N(0, input_noise^2)` draw per input entry, expert
    /// rows first; with absorbing states the indicator column and the absorbing rows stay
    /// clean), then its interpolation coefficients, from its own generator.
    pub fn update<G: AllReduce + ?Sized, R: Rng + ?Sized>(
        &mut self,
        parts: &mut [DiscPart<'_, R>],
        cfg: &DiscTraining,
        group: &G,
        device: &B::Device,
    ) -> DiscStats {
        let w = self.obs_dim + self.act_dim;
        let (mut xe, mut xp, mut labels, mut interp) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        // With absorbing states, the penalty leaves out interpolates with the absorbing state
        // (`gradient_penalty_weighted`).
        let absorbing = self.obs_norm.absorbing;
        let mut gp_weights = Vec::new();
        for p in parts.iter_mut() {
            let mut e = self.inputs(p.expert_obs, p.expert_act);
            let mut q = self.inputs(p.policy_obs, p.policy_act);
            let (n_e, n_p) = (e.len() / w, q.len() / w);
            labels.extend((0..n_e).map(|_| {
                if cfg.label_smoothing {
                    p.rng.random_range(0.7..1.2)
                } else {
                    1.0f32
                }
            }));
            if cfg.input_noise > 0.0 {
                add_instance_noise(&mut e, w, self.obs_dim, absorbing, cfg.input_noise, p.rng);
                add_instance_noise(&mut q, w, self.obs_dim, absorbing, cfg.input_noise, p.rng);
            }
            let n = n_e.min(n_p);
            for r in 0..n {
                let eps: f32 = p.rng.random();
                for c in r * w..(r + 1) * w {
                    interp.push(eps * e[c] + (1.0 - eps) * q[c]);
                }
                if absorbing {
                    let obs = r * w..r * w + self.obs_dim;
                    let either = is_absorbing(&e[obs.clone()]) || is_absorbing(&q[obs]);
                    gp_weights.push(if either { 0.0 } else { 1.0 });
                }
            }
            xe.extend_from_slice(&e);
            xp.extend_from_slice(&q);
        }
        let le = self.net.forward(tensor2::<B>(&xe, w, device));
        let lp = self.net.forward(tensor2::<B>(&xp, w, device));
        let y = tensor2::<B>(&labels, 1, device);
        let (loss, bonus) = discriminator_loss(le.clone(), lp.clone(), y, cfg.entropy_coef);
        let penalty = gradient_penalty_weighted(
            &self.net,
            tensor2::<B>(&interp, w, device),
            cfg.gp_norm,
            cfg.gp_coef,
            parts.len().max(1),
            absorbing.then_some(gp_weights.as_slice()),
        );
        let stats = DiscStats {
            loss: f64::from(values(loss.clone().inner())[0]),
            penalty: f64::from(values(penalty.clone().inner().unsqueeze_dim::<2>(0))[0]),
            acc_expert: fraction(&values(le.clone().inner()), |l| l > 0.0),
            acc_policy: fraction(&values(lp.clone().inner()), |l| l < 0.0),
            d_expert: mean(&values(activation::sigmoid(le).inner())),
            d_policy: mean(&values(activation::sigmoid(lp).inner())),
        };
        let total = loss + penalty.unsqueeze_dim::<2>(0).mean();
        let total = match bonus {
            Some(bonus) => total - bonus,
            None => total,
        };
        let grads = GradientsParams::from_grads(total.backward(), &self.net);
        self.net = apply_averaged(
            &mut self.opt,
            cfg.lr,
            self.net.clone(),
            &grads,
            cfg.clip_norm,
            group,
            device,
        );
        stats
    }
}

/// A snapshot of a [`Discriminator`]'s reward function on the inner (non-autodiff) backend
/// ([`Discriminator::scorer`]).
#[derive(Debug, Clone)]
pub struct RewardScorer<B: burn::tensor::backend::Backend> {
    net: Mlp<B>,
    obs_norm: Option<ObsNormalizer>,
    act_norm: Option<ObsNormalizer>,
    obs_dim: usize,
    act_dim: usize,
    kind: RewardKind,
}

impl<B: burn::tensor::backend::Backend> RewardScorer<B> {
    /// Rewards for flat `(obs, act)` rows.
    pub fn rewards(&self, obs: &[f32], act: &[f32], device: &B::Device) -> Vec<f32> {
        let x = disc_inputs(
            self.obs_norm.as_ref(),
            self.act_norm.as_ref(),
            obs,
            act,
            self.obs_dim,
            self.act_dim,
        );
        let logits = self
            .net
            .forward(tensor2(&x, self.obs_dim + self.act_dim, device));
        values(reward_from_logits(logits, self.kind))
    }
}

impl<B: burn::tensor::backend::Backend> RewardModel<B> for RewardScorer<B> {
    /// The discriminator's reward of `(s, a)`; `s'` and the environment's reward are not used.
    fn reward(&self, t: &Transitions<B>) -> Tensor<B, 2> {
        let device = t.obs.device();
        let r = self.rewards(&values(t.obs.clone()), &values(t.action.clone()), &device);
        tensor2(&r, 1, &device)
    }
}

/// The reward piece of SAM's and GAIL's learners: the [`RewardModel`] they score transitions
/// with, and for a learned reward the update that trains it against expert rows.
///
/// Implemented by [`Discriminator`] (learned), by [`FixedReward`] around any [`RewardModel`]
/// (the environment's reward, [`EnvReward`], among them) and by [`StandardReward`], the choice
/// a config's `reward_source` makes. The learners call [`RewardLearner::train`] only when
/// [`RewardLearner::is_learned`], and score with a fresh [`RewardLearner::scorer`] after each
/// training step (rewards of a fixed model are scored once per stored transition).
pub trait RewardLearner<B: AutodiffBackend>: Send {
    /// A snapshot of the reward function on the inner (non-autodiff) backend.
    type Scorer: RewardModel<B::InnerBackend> + Send + Sync;

    /// The current reward function.
    fn scorer(&self) -> Self::Scorer;

    /// Whether it learns from demonstrations. A fixed reward (`false`) needs none: the learner
    /// draws no expert rows and never calls [`RewardLearner::train`].
    fn is_learned(&self) -> bool;

    /// One training step on policy and expert rows, one [`DiscPart`] per collector or worker
    /// (statistics gathered and gradients averaged over `group`). `update_index` labels errors.
    ///
    /// # Errors
    /// [`AlgoError::NonFinite`] on divergence.
    fn train<G: AllReduce + ?Sized, R: Rng + ?Sized>(
        &mut self,
        parts: &mut [DiscPart<'_, R>],
        cfg: &DiscTraining,
        group: &G,
        update_index: usize,
        device: &B::Device,
    ) -> Result<DiscStats, AlgoError>;

    /// Takes rank 0's parameters (called once when a learner is built; nothing to do for a
    /// reward without parameters, the default).
    fn broadcast<G: AllReduce + ?Sized>(&mut self, group: &G) {
        let _ = group;
    }

    /// Writes the reward's whole trainable state into a checkpoint being staged (parameters,
    /// optimiser state, statistics: everything [`RewardLearner::train`] changes), so that a
    /// resumed run continues bit for bit. A reward without state writes nothing. Called on the
    /// first learner only (every learner holds the same values).
    ///
    /// # Errors
    /// [`AlgoError::Io`] or [`AlgoError::Checkpoint`] from the writer.
    fn save_state(&self, out: &StateWriter<'_>) -> Result<(), AlgoError>;

    /// Restores what [`RewardLearner::save_state`] wrote (every learner reads it).
    ///
    /// # Errors
    /// [`AlgoError::Checkpoint`] when a file is missing, damaged or does not fit.
    fn load_state(&mut self, input: &StateReader<'_>, device: &B::Device) -> Result<(), AlgoError>;
}

impl<B: AutodiffBackend> RewardLearner<B> for Discriminator<B> {
    type Scorer = RewardScorer<B::InnerBackend>;

    fn scorer(&self) -> Self::Scorer {
        Discriminator::scorer(self)
    }

    fn is_learned(&self) -> bool {
        true
    }

    fn train<G: AllReduce + ?Sized, R: Rng + ?Sized>(
        &mut self,
        parts: &mut [DiscPart<'_, R>],
        cfg: &DiscTraining,
        group: &G,
        update_index: usize,
        device: &B::Device,
    ) -> Result<DiscStats, AlgoError> {
        self.step(parts, cfg, group, update_index, device)
    }

    fn broadcast<G: AllReduce + ?Sized>(&mut self, group: &G) {
        self.net = crate::optim::broadcast_module(group, self.net.clone());
    }

    fn save_state(&self, out: &StateWriter<'_>) -> Result<(), AlgoError> {
        Discriminator::save_state(self, out)
    }

    fn load_state(&mut self, input: &StateReader<'_>, device: &B::Device) -> Result<(), AlgoError> {
        Discriminator::load_state(self, input, device)
    }
}

/// The environment's own reward as a [`RewardModel`]: [`Transitions::env_reward`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EnvReward;

impl<B: burn::tensor::backend::Backend> RewardModel<B> for EnvReward {
    fn reward(&self, t: &Transitions<B>) -> Tensor<B, 2> {
        t.env_reward.clone()
    }
}

/// A [`RewardModel`] that never trains, as a [`RewardLearner`] (no demonstrations needed).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FixedReward<M>(pub M);

impl<B, M> RewardLearner<B> for FixedReward<M>
where
    B: AutodiffBackend,
    M: RewardModel<B::InnerBackend> + Clone + Send + Sync,
{
    type Scorer = M;

    fn scorer(&self) -> M {
        self.0.clone()
    }

    fn is_learned(&self) -> bool {
        false
    }

    fn train<G: AllReduce + ?Sized, R: Rng + ?Sized>(
        &mut self,
        _parts: &mut [DiscPart<'_, R>],
        _cfg: &DiscTraining,
        _group: &G,
        _update_index: usize,
        _device: &B::Device,
    ) -> Result<DiscStats, AlgoError> {
        Ok(DiscStats::default())
    }

    /// Nothing to save: the model never changes.
    fn save_state(&self, _out: &StateWriter<'_>) -> Result<(), AlgoError> {
        Ok(())
    }

    fn load_state(
        &mut self,
        _input: &StateReader<'_>,
        _device: &B::Device,
    ) -> Result<(), AlgoError> {
        Ok(())
    }
}

/// The reward a config's `reward_source` picks: the adversarial [`Discriminator`] (SAM, GAIL)
/// or the environment's reward (plain RL with the same learner). What `train_sam` and
/// `train_gail` run with, and what their checkpoints hold.
#[derive(Clone)]
pub enum StandardReward<B: AutodiffBackend> {
    /// Adversarial imitation (boxed: the discriminator with its Adam state is large).
    Discriminator(Box<Discriminator<B>>),
    /// The environment's reward ([`EnvReward`]).
    Environment,
}

impl<B: AutodiffBackend> StandardReward<B> {
    /// The discriminator, if this is the adversarial reward.
    pub fn discriminator(&self) -> Option<&Discriminator<B>> {
        match self {
            Self::Discriminator(d) => Some(d.as_ref()),
            Self::Environment => None,
        }
    }

    /// The discriminator, mutably.
    pub fn discriminator_mut(&mut self) -> Option<&mut Discriminator<B>> {
        match self {
            Self::Discriminator(d) => Some(d.as_mut()),
            Self::Environment => None,
        }
    }
}

/// [`StandardReward`]'s scorer.
#[derive(Debug, Clone)]
pub enum StandardScorer<B: burn::tensor::backend::Backend> {
    /// The discriminator's snapshot (boxed, as [`StandardReward`]'s discriminator).
    Discriminator(Box<RewardScorer<B>>),
    /// The environment's reward.
    Environment,
}

impl<B: burn::tensor::backend::Backend> RewardModel<B> for StandardScorer<B> {
    fn reward(&self, t: &Transitions<B>) -> Tensor<B, 2> {
        match self {
            Self::Discriminator(s) => s.reward(t),
            Self::Environment => EnvReward.reward(t),
        }
    }
}

impl<B: AutodiffBackend> RewardLearner<B> for StandardReward<B> {
    type Scorer = StandardScorer<B::InnerBackend>;

    fn scorer(&self) -> Self::Scorer {
        match self {
            Self::Discriminator(d) => StandardScorer::Discriminator(Box::new(d.scorer())),
            Self::Environment => StandardScorer::Environment,
        }
    }

    fn is_learned(&self) -> bool {
        matches!(self, Self::Discriminator(_))
    }

    fn train<G: AllReduce + ?Sized, R: Rng + ?Sized>(
        &mut self,
        parts: &mut [DiscPart<'_, R>],
        cfg: &DiscTraining,
        group: &G,
        update_index: usize,
        device: &B::Device,
    ) -> Result<DiscStats, AlgoError> {
        match self {
            Self::Discriminator(d) => d.train(parts, cfg, group, update_index, device),
            Self::Environment => Ok(DiscStats::default()),
        }
    }

    fn save_state(&self, out: &StateWriter<'_>) -> Result<(), AlgoError> {
        match self {
            Self::Discriminator(d) => d.save_state(out),
            Self::Environment => Ok(()),
        }
    }

    fn load_state(&mut self, input: &StateReader<'_>, device: &B::Device) -> Result<(), AlgoError> {
        match self {
            Self::Discriminator(d) => d.load_state(input, device),
            Self::Environment => Ok(()),
        }
    }

    fn broadcast<G: AllReduce + ?Sized>(&mut self, group: &G) {
        if let Self::Discriminator(d) = self {
            RewardLearner::<B>::broadcast(d.as_mut(), group);
        }
    }
}

/// The reward `model` gives the absorbing transition `(s_a, 0, s_a)` of an `obs_dim`-dimensional
/// task with `act_dim` actions (environment reward 0): the `r_a` of the absorbing state's value
/// `r_a / (1 - gamma)`, which SAM's targets and GAIL's bootstrap use.
pub(crate) fn absorbing_reward<B, M>(
    model: &M,
    obs_dim: usize,
    act_dim: usize,
    device: &B::Device,
) -> Result<f32, AlgoError>
where
    B: burn::tensor::backend::Backend,
    M: RewardModel<B> + Sync + ?Sized,
{
    let s_a = crate::absorbing::absorbing_state(obs_dim);
    let zero = vec![0.0; act_dim];
    Ok(score_rows(model, (&s_a, &zero, &s_a), &[0.0], device)?[0])
}

/// Rows per forward when [`score_rows`] splits a large batch: big enough that burn's per-op
/// cost is small against the arithmetic, small enough that a layer's activations stay in cache.
/// Fixed, so the chunks (and the rewards) do not depend on the number of threads.
const SCORE_CHUNK_ROWS: usize = 2048;

/// Scores flat transition rows (row-major, `env_reward.len()` rows) with `model`: one reward
/// per row, or [`AlgoError::Config`] if the model returns another count. What SAM's re-scoring
/// and GAIL's rollouts call. Batches above [`SCORE_CHUNK_ROWS`] rows are scored in chunks of
/// that size on the current rayon pool's threads.
pub(crate) fn score_rows<B, M>(
    model: &M,
    (obs, act, next_obs): (&[f32], &[f32], &[f32]),
    env_reward: &[f32],
    device: &B::Device,
) -> Result<Vec<f32>, AlgoError>
where
    B: burn::tensor::backend::Backend,
    M: RewardModel<B> + Sync + ?Sized,
{
    use rayon::prelude::*;
    let n = env_reward.len();
    if n == 0 {
        return Ok(Vec::new());
    }
    let (od, ad) = (obs.len() / n, act.len() / n);
    let score = |from: usize, to: usize| {
        let scored = values(model.reward(&Transitions {
            obs: tensor2(&obs[from * od..to * od], od, device),
            action: tensor2(&act[from * ad..to * ad], ad, device),
            next_obs: tensor2(&next_obs[from * od..to * od], od, device),
            env_reward: tensor2(&env_reward[from..to], 1, device),
        }));
        if scored.len() == to - from {
            Ok(scored)
        } else {
            Err(AlgoError::Config {
                field: "reward",
                value: format!("{} rewards for {} transitions", scored.len(), to - from),
                expected: "a reward model returning one reward per transition ([batch, 1])",
            })
        }
    };
    if n <= SCORE_CHUNK_ROWS {
        return score(0, n);
    }
    let parts = (0..n.div_ceil(SCORE_CHUNK_ROWS))
        .into_par_iter()
        .map(|k| score(k * SCORE_CHUNK_ROWS, ((k + 1) * SCORE_CHUNK_ROWS).min(n)))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(parts.concat())
}

/// Adds `N(0, sd^2)` instance noise to every entry of the discriminator's input rows `x`
/// (`w` columns, the first `obs_dim` the observation). With `absorbing`, the observation's
/// last column is the absorbing-state indicator: it stays clean, and so do absorbing rows
/// (their all-zero observation is what marks them).
fn add_instance_noise<R: Rng + ?Sized>(
    x: &mut [f32],
    w: usize,
    obs_dim: usize,
    absorbing: bool,
    sd: f64,
    rng: &mut R,
) {
    for row in x.chunks_exact_mut(w) {
        let skip = absorbing && is_absorbing(&row[..obs_dim]);
        for (c, v) in row.iter_mut().enumerate() {
            let z: f64 = rng.sample(rand_distr::StandardNormal);
            let clean = skip || (absorbing && c == obs_dim - 1);
            if !clean {
                *v += (z * sd) as f32;
            }
        }
    }
}

/// Merges into `norm` the rows `rows(part)` of every part, in part order, over `group` in rank
/// order (so every worker and rank ends with the same statistics).
fn merge_part_rows<G: AllReduce + ?Sized, R: Rng + ?Sized>(
    norm: &mut ObsNormalizer,
    parts: &[DiscPart<'_, R>],
    group: &G,
    rows: impl Fn(&DiscPart<'_, R>) -> Vec<f32>,
) {
    let chunks: Vec<Vec<f32>> = parts.iter().map(rows).collect();
    for merged in crate::parallel::gather_parts(group, &chunks) {
        norm.update(&merged);
    }
}

/// The discriminator's input rows `[normalised obs, action]` from flat observations and actions
/// (the actions normalised too with `act_norm`).
fn disc_inputs(
    norm: Option<&ObsNormalizer>,
    act_norm: Option<&ObsNormalizer>,
    obs: &[f32],
    act: &[f32],
    obs_dim: usize,
    act_dim: usize,
) -> Vec<f32> {
    let obs = match norm {
        Some(n) => n.normalized(obs),
        None => obs.to_vec(),
    };
    let normalized_act;
    let act = match act_norm {
        Some(n) => {
            normalized_act = n.normalized(act);
            normalized_act.as_slice()
        }
        None => act,
    };
    let mut x = Vec::with_capacity(obs.len() + act.len());
    for (o, a) in obs.chunks_exact(obs_dim).zip(act.chunks_exact(act_dim)) {
        x.extend_from_slice(o);
        x.extend_from_slice(a);
    }
    x
}

/// The discriminator's loss on one update's logits `l` (`D = sigmoid(l)`): the logistic loss
/// with expert labels `labels` and policy rows labelled 0,
/// `mean_e[y softplus(-l) + (1 - y) softplus(l)] + mean_p[softplus(l)]`, and the entropy bonus
/// `entropy_coef * mean(H(l))` over the expert and the policy rows together, with
/// `H(l) = softplus(l) - sigmoid(l) l` the Bernoulli entropy of `D` in nats. The update
/// minimises `loss - bonus`; the bonus is `None` when `entropy_coef` is 0 (nothing is added
/// to the graph, so runs without it are unchanged).
///
/// # Shapes
/// - `expert_logits`, `labels`: `[n_e, 1]`; `policy_logits`: `[n_p, 1]`; both outputs `[1]`
pub fn discriminator_loss<B: burn::tensor::backend::Backend>(
    expert_logits: Tensor<B, 2>,
    policy_logits: Tensor<B, 2>,
    labels: Tensor<B, 2>,
    entropy_coef: f64,
) -> (Tensor<B, 1>, Option<Tensor<B, 1>>) {
    let (le, lp, y) = (expert_logits, policy_logits, labels);
    let bonus = (entropy_coef != 0.0).then(|| {
        let l = Tensor::cat(vec![le.clone(), lp.clone()], 0);
        let entropy = activation::softplus(l.clone(), 1.0) - activation::sigmoid(l.clone()) * l;
        entropy.mean().mul_scalar(entropy_coef)
    });
    // BCE with logits: y * softplus(-l) + (1 - y) * softplus(l).
    let loss_e = (y.clone() * activation::softplus(-le.clone(), 1.0)
        + (y.neg().add_scalar(1.0)) * activation::softplus(le, 1.0))
    .mean();
    let loss_p = activation::softplus(lp, 1.0).mean();
    (loss_e + loss_p, bonus)
}

fn reward_from_logits<B: burn::tensor::backend::Backend>(
    logits: Tensor<B, 2>,
    kind: RewardKind,
) -> Tensor<B, 2> {
    match kind {
        RewardKind::Saturating => (activation::sigmoid(logits).neg().add_scalar(1.0 + 1e-8))
            .log()
            .neg(),
        RewardKind::NonSaturating => activation::sigmoid(logits).add_scalar(1e-8).log(),
        RewardKind::Logit => logits,
    }
}

/// The fraction of `v` for which `pred` holds (0 for an empty slice).
fn fraction(v: &[f32], pred: impl Fn(f32) -> bool) -> f64 {
    v.iter().filter(|&&x| pred(x)).count() as f64 / v.len().max(1) as f64
}

fn mean(v: &[f32]) -> f64 {
    v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len().max(1) as f64
}

#[cfg(test)]
mod reward_tests {
    use super::*;

    type B = burn::backend::NdArray;

    fn rewards(kind: RewardKind, logits: &[f32]) -> Vec<f32> {
        let dev = Default::default();
        values(reward_from_logits(tensor2::<B>(logits, 1, &dev), kind))
    }

    #[test]
    fn reward_variants_match_their_formulas() {
        let logits = [-2.0_f32, 0.0, 3.0];
        let sig = |l: f32| 1.0 / (1.0 + (-l).exp());
        let sat = rewards(RewardKind::Saturating, &logits);
        let non = rewards(RewardKind::NonSaturating, &logits);
        let logit = rewards(RewardKind::Logit, &logits);
        for (i, &l) in logits.iter().enumerate() {
            let d = sig(l);
            assert!((sat[i] - -(1.0 - d + 1e-8).ln()).abs() < 1e-6, "{sat:?}");
            assert!((non[i] - (d + 1e-8).ln()).abs() < 1e-6, "{non:?}");
            assert_eq!(logit[i], l);
            // log D - log(1 - D) is the sum of the other two.
            assert!((logit[i] - (non[i] + sat[i])).abs() < 1e-5);
        }
        // At D = 1/2: ln 2, -ln 2 and 0.
        assert!((sat[1] - std::f32::consts::LN_2).abs() < 1e-6);
        assert!((non[1] + std::f32::consts::LN_2).abs() < 1e-6);
        assert!(sat.iter().all(|&r| r >= 0.0) && non.iter().all(|&r| r <= 0.0));
    }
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

/// Rewrites the checkpoint `dir` as the older `format` that kept the discriminator's statistics
/// in the learner's state files: for each `(state_file, prefix)` the statistics are moved from
/// `{prefix}disc_norms.msgpack` into the state by `put` and `meta.json` is rewritten (tests of
/// the migrations).
#[cfg(test)]
pub(crate) fn downgrade_disc_norms<T: Serialize + serde::de::DeserializeOwned>(
    dir: &std::path::Path,
    files: &[(&str, &str)],
    format: u32,
    put: impl Fn(&mut T, DiscNorms),
) {
    use crate::records::{FileEntry, from_msgpack, read_file, to_msgpack, write_file};
    let meta_path = dir.join("meta.json");
    let mut meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&meta_path).unwrap()).unwrap();
    let mut entries: Vec<FileEntry> = serde_json::from_value(meta["files"].clone()).unwrap();
    for (state_file, prefix) in files {
        let norms_file = format!("{prefix}{}", NORMS_FILE);
        let norms = from_msgpack(&read_file(dir, &norms_file, &entries).unwrap(), dir).unwrap();
        let mut state: T =
            from_msgpack(&read_file(dir, state_file, &entries).unwrap(), dir).unwrap();
        put(&mut state, norms);
        let entry = write_file(dir, state_file, &to_msgpack(&state).unwrap()).unwrap();
        std::fs::remove_file(dir.join(&norms_file)).unwrap();
        entries.retain(|e| e.name != norms_file);
        for e in &mut entries {
            if e.name == *state_file {
                *e = entry.clone();
            }
        }
    }
    meta["format"] = format.into();
    meta["files"] = serde_json::to_value(&entries).unwrap();
    std::fs::write(&meta_path, serde_json::to_string_pretty(&meta).unwrap()).unwrap();
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::CpuAutodiff;
    use crate::absorbing::{absorbing_state, widen};
    use rand::SeedableRng;

    /// The absorbing state only ever appears among the policy's rows, so the discriminator
    /// learns that it is not the expert's: its logit falls below every real row's, for each of
    /// five initialisations (-2.8 to -4.1 measured, against -1.7 to -0.6 for the policy-like
    /// row), because the gradient penalty leaves out the interpolates with it; with them, seed
    /// 0 gives -0.34, above the policy-like row's -1.48.
    #[test]
    fn the_discriminator_learns_that_the_absorbing_state_is_not_the_experts() {
        for seed in 0..5 {
            let r = absorbing_logits(seed);
            assert!(r[0] < r[1] && r[0] < r[2], "seed {seed}: {r:?}");
            assert!(r[0] < -2.5, "seed {seed}: {r:?}");
        }
    }

    /// The discriminator's checkpoint files hold its input statistics: a fresh discriminator
    /// loading them gets both normalisers back exactly; without the statistics file (a
    /// checkpoint of the format before it) the caller's `legacy` statistics are used, and
    /// with neither, or with statistics of other dimensions, loading fails with a message.
    #[test]
    fn checkpoint_files_restore_the_statistics_or_fall_back_to_the_state_files() {
        use crate::records::{FileEntry, fnv1a};
        let dev = Default::default();
        let dir = std::env::temp_dir().join(format!("sam-disc-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let make = || {
            Discriminator::<CpuAutodiff>::new(
                3,
                2,
                &[8],
                0.1,
                true,
                RewardKind::Saturating,
                true,
                &dev,
            )
            .with_action_normalization(true)
        };
        let mut d = make();
        d.obs_norm.update(&[1.0, 2.0, 3.0, -1.0, 0.5, 7.0]);
        d.act_norm
            .as_mut()
            .unwrap()
            .update(&[0.25, -0.5, 0.75, 1.0]);
        d.save_state(&StateWriter::new(&dir, "x-")).unwrap();
        let entry = |name: &str| {
            let bytes = std::fs::read(dir.join(name)).unwrap();
            FileEntry {
                name: name.into(),
                bytes: bytes.len() as u64,
                fnv1a: fnv1a(&bytes),
            }
        };
        let all: Vec<FileEntry> = ["x-disc.mpk", "x-disc_opt.mpk", "x-disc_norms.msgpack"]
            .iter()
            .map(|n| entry(n))
            .collect();
        let mut e = make();
        e.load_state(
            &DiscNorms::migrate(None, StateReader::new(&dir, "x-", &all)).unwrap(),
            &dev,
        )
        .unwrap();
        assert_eq!(e.obs_norm, d.obs_norm);
        assert_eq!(e.act_norm, d.act_norm);
        assert_eq!(e.obs_norm.stats.count(), 2.0);
        // The statistics file wins over legacy statistics when both exist.
        let mut other = ObsNormalizer::new(3);
        other.update(&[9.0, 9.0, 9.0]);
        let legacy = || DiscNorms {
            obs: other.clone(),
            act: None,
        };
        let mut e = make();
        e.load_state(
            &DiscNorms::migrate(Some(legacy()), StateReader::new(&dir, "x-", &all)).unwrap(),
            &dev,
        )
        .unwrap();
        assert_eq!(e.obs_norm, d.obs_norm);
        // An older checkpoint: no statistics file, the state file's statistics instead (no
        // action statistics in it: they start afresh).
        let old = &all[..2];
        let mut e = make();
        e.load_state(
            &DiscNorms::migrate(Some(legacy()), StateReader::new(&dir, "x-", old)).unwrap(),
            &dev,
        )
        .unwrap();
        assert_eq!(e.obs_norm, other);
        assert_eq!(e.act_norm, Some(ObsNormalizer::new(2)));
        let err = make()
            .load_state(
                &DiscNorms::migrate(None, StateReader::new(&dir, "x-", old)).unwrap(),
                &dev,
            )
            .unwrap_err();
        assert!(
            err.to_string().contains("neither in this file nor"),
            "{err}"
        );
        let wide = DiscNorms {
            obs: ObsNormalizer::new(4),
            act: None,
        };
        let err = make()
            .load_state(
                &DiscNorms::migrate(Some(wide), StateReader::new(&dir, "x-", old)).unwrap(),
                &dev,
            )
            .unwrap_err();
        assert!(
            err.to_string()
                .contains("of 4 observation dimensions, expected 3 and 2"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    /// With action normalisation the network sees each action as `(a - mean) / std` over the
    /// policy and expert actions of the steps so far, beside the normalised observation, and the
    /// scorer the same rows; without it the raw action. Hand-computed: observations {0, 2, 1,
    /// 1} (mean 1, variance 0.5), actions {1, -1, 0.2, 0.2} (mean 0.1, variance 0.51), so the
    /// row (2, 0.6) enters as (1 / sqrt(0.5), 0.5 / sqrt(0.51)).
    #[test]
    fn action_normalisation_feeds_standardised_actions_to_the_network_and_the_scorer() {
        let dev = Default::default();
        let training = DiscTraining {
            lr: 1e-3,
            label_smoothing: false,
            gp_coef: 10.0,
            entropy_coef: 0.0,
            input_noise: 0.0,
            gp_norm: GpNorm::PerSample,
            clip_norm: 5.0,
        };
        for on in [false, true] {
            let net = MlpConfig::new(2, vec![8], 1)
                .init_with_rng(&dev, &mut rand::rngs::StdRng::seed_from_u64(1));
            let mut d = Discriminator::<CpuAutodiff>::from_net(net, 1, 1, RewardKind::Logit, true)
                .with_action_normalization(on);
            let mut rng = rand::rngs::StdRng::seed_from_u64(0);
            let policy: (&[f32], &[f32]) = (&[0.0, 2.0], &[1.0, -1.0]);
            let expert: (&[f32], &[f32]) = (&[1.0, 1.0], &[0.2, 0.2]);
            step_one_part(&mut d, &training, 0, policy, expert, &mut rng);
            let x = d.inputs(&[2.0], &[0.6]);
            let want_act = if on {
                (0.5 / 0.51f64.sqrt()) as f32
            } else {
                0.6
            };
            assert!((x[0] - 0.5f32.sqrt().recip()).abs() < 1e-6, "{on}: {x:?}");
            assert!((x[1] - want_act).abs() < 1e-6, "{on}: {x:?}");
            if on {
                let stats = &d.act_norm.as_ref().unwrap().stats;
                assert_eq!(stats.count(), 4.0);
                assert!((stats.mean()[0] - 0.1).abs() < 1e-7);
                assert!((stats.var()[0] - 0.51).abs() < 1e-7);
            } else {
                assert!(d.act_norm.is_none());
            }
            let logit = values(d.net.valid().forward(tensor2(&x, 2, &dev)));
            assert_eq!(d.rewards(&[2.0], &[0.6], &dev), logit, "{on}");
        }
    }

    /// The logits at `s_a`, an expert-like row and a policy-like row after 1 500 steps.
    fn absorbing_logits(seed: u64) -> Vec<f32> {
        let dev = Default::default();
        let net = MlpConfig::new(4, vec![32, 32], 1)
            .with_activation(Activation::LeakyRelu(0.1))
            .with_layer_norm(true)
            .with_init(Init::HeNormal)
            .init_with_rng(&dev, &mut rand::rngs::StdRng::seed_from_u64(seed));
        let mut d = Discriminator::<CpuAutodiff>::from_net(net, 3, 1, RewardKind::Logit, true)
            .with_absorbing_states(true);
        let mut rng = rand::rngs::StdRng::seed_from_u64(0);
        let training = DiscTraining {
            lr: 1e-3,
            label_smoothing: true,
            gp_coef: 10.0,
            entropy_coef: 0.0,
            input_noise: 0.0,
            gp_norm: GpNorm::PerSample,
            clip_norm: 5.0,
        };
        let s_a = absorbing_state(2);
        for step in 0..1500 {
            // Expert near the origin with small actions; policy spread out, a quarter absorbing.
            let (mut po, mut pa, mut eo, mut ea) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for i in 0..32 {
                if i % 4 == 0 {
                    po.extend_from_slice(&s_a);
                    pa.push(0.0);
                } else {
                    po.extend(widen(
                        &[rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)],
                        2,
                    ));
                    pa.push(rng.random_range(-1.0..1.0));
                }
                eo.extend(widen(
                    &[rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1)],
                    2,
                ));
                ea.push(rng.random_range(-0.1..0.1));
            }
            step_one_part(&mut d, &training, step, (&po, &pa), (&eo, &ea), &mut rng);
        }
        d.rewards(
            &[s_a.clone(), widen(&[0.05, -0.05], 2), widen(&[0.9, 0.9], 2)].concat(),
            &[0.0, 0.0, 0.9],
            &dev,
        )
    }

    /// The loss and the bonus against the formulas written out in f64, the entropy from `D`
    /// itself (`-D ln D - (1 - D) ln(1 - D)`), not from the logit form the code uses.
    #[test]
    fn the_discriminator_loss_and_its_entropy_bonus_equal_the_formulas() {
        type B = burn::backend::NdArray<f32>;
        let dev = Default::default();
        let (le, lp, y) = ([0.0f32, 2.0], [-1.0f32, 1.5], [1.0f32, 0.8]);
        let sp = |x: f64| (1.0 + x.exp()).ln();
        let loss_e = le
            .iter()
            .zip(&y)
            .map(|(&l, &y)| {
                f64::from(y) * sp(-f64::from(l)) + (1.0 - f64::from(y)) * sp(f64::from(l))
            })
            .sum::<f64>()
            / 2.0;
        let loss_p = lp.iter().map(|&l| sp(f64::from(l))).sum::<f64>() / 2.0;
        let h = |l: f32| {
            let d = 1.0 / (1.0 + (-f64::from(l)).exp());
            -d * d.ln() - (1.0 - d) * (1.0 - d).ln()
        };
        let entropy = le.iter().chain(&lp).map(|&l| h(l)).sum::<f64>() / 4.0;
        let t = |v: &[f32]| tensor2::<B>(v, 1, &dev);
        let (loss, bonus) = discriminator_loss(t(&le), t(&lp), t(&y), 0.5);
        let (loss, bonus) = (values(loss)[0], values(bonus.unwrap())[0]);
        assert!((f64::from(loss) - (loss_e + loss_p)).abs() < 1e-6, "{loss}");
        assert!((f64::from(bonus) - 0.5 * entropy).abs() < 1e-6, "{bonus}");
        // H(0) = ln 2: at D = 1/2 the bonus is largest.
        assert!((h(0.0) - std::f64::consts::LN_2).abs() < 1e-12);
        let (_, none) = discriminator_loss(t(&le), t(&lp), t(&y), 0.0);
        assert!(none.is_none());
    }

    /// With the entropy bonus the discriminator stays less certain on two sets it can tell
    /// apart: the gap `D(expert) - D(policy)` after 400 updates shrinks as the weight grows
    /// (measured 0.998, 0.994, 0.806 for weights 0, 0.3, 1). On a row it tells apart, the
    /// loss `-ln D - c H(D)` is smallest at a logit `l = 1 / (c D)`: about 1.3 (`D = 0.78`) for
    /// `c = 1`, 3.4 (`D = 0.97`) for `c = 0.3`, which 400 updates do not reach yet.
    #[test]
    fn the_entropy_bonus_keeps_the_discriminator_from_certainty() {
        let gaps: Vec<f64> = [0.0, 0.3, 1.0]
            .iter()
            .map(|&c| separation(c, 0.0).0)
            .collect();
        assert!(gaps[0] > 0.99, "{gaps:?}");
        assert!(gaps[1] < gaps[0] && gaps[2] < gaps[1] - 0.1, "{gaps:?}");
        assert!(gaps[2] > 0.5, "{gaps:?}");
    }

    /// Instance noise blurs the two sets the discriminator trains on, so on the clean rows it
    /// is less certain: the gap `D(expert) - D(policy)` after 400 updates falls as the noise
    /// grows (the sets' centres are about 1.9 standard deviations apart in each of their 3
    /// columns; gaps measured 0.998, 0.986, 0.861 for `sd` 0, 1, 2), and the last update's
    /// statistics, taken on the noisy rows it trained on, show the overlap (0.50 for `sd = 2`).
    #[test]
    fn instance_noise_keeps_the_discriminator_from_certainty() {
        let gaps: Vec<(f64, f64)> = [0.0, 1.0, 2.0]
            .iter()
            .map(|&sd| separation(0.0, sd))
            .collect();
        assert!(gaps[0].0 > 0.99, "{gaps:?}");
        assert!(
            gaps[1].0 < gaps[0].0 && gaps[2].0 < gaps[1].0 - 0.1,
            "{gaps:?}"
        );
        assert!(gaps[2].0 > 0.5 && gaps[2].0 < 0.95, "{gaps:?}");
        // On the noisy rows the last update saw, the sets overlap more than on clean ones.
        assert!(gaps[2].1 < gaps[2].0 - 0.2, "{gaps:?}");
    }

    /// Instance noise leaves the absorbing indicator and absorbing rows as they are and adds
    /// `N(0, sd^2)` to every other entry.
    #[test]
    fn instance_noise_spares_the_absorbing_indicator_and_rows() {
        // Rows of 2 observation columns + indicator, then 1 action column; row 1 absorbing.
        let rows = 2_000;
        let mut x = Vec::new();
        for r in 0..rows {
            if r % 2 == 1 {
                x.extend([0.0, 0.0, 1.0, 0.0]);
            } else {
                x.extend([1.0, -1.0, 0.0, 0.5]);
            }
        }
        let clean = x.clone();
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        add_instance_noise(&mut x, 4, 3, true, 0.3, &mut rng);
        let mut sq = 0.0f64;
        for (r, (row, c)) in x.chunks_exact(4).zip(clean.chunks_exact(4)).enumerate() {
            if r % 2 == 1 {
                assert_eq!(row, c, "absorbing row {r}");
            } else {
                assert_eq!(row[2], 0.0, "indicator of row {r}");
                for k in [0, 1, 3] {
                    assert_ne!(row[k], c[k]);
                    sq += f64::from(row[k] - c[k]).powi(2);
                }
            }
        }
        let sd = (sq / (3.0 * rows as f64 / 2.0)).sqrt();
        assert!((sd - 0.3).abs() < 0.015, "{sd}");
        // Without absorbing states every entry is noised.
        let mut y = clean.clone();
        add_instance_noise(&mut y, 4, 3, false, 0.3, &mut rng);
        assert!(y.iter().zip(&clean).all(|(a, b)| a != b));
    }

    /// `(D(expert) - D(policy))` on clean rows after 400 updates on separable sets, and the
    /// same gap in the last update's statistics (on the rows it trained on).
    fn separation(entropy_coef: f64, input_noise: f64) -> (f64, f64) {
        let dev = Default::default();
        let net = MlpConfig::new(3, vec![32, 32], 1)
            .with_activation(Activation::LeakyRelu(0.2))
            .with_layer_norm(true)
            .init_with_rng(&dev, &mut rand::rngs::StdRng::seed_from_u64(3));
        let mut d = Discriminator::<CpuAutodiff>::from_net(net, 2, 1, RewardKind::Saturating, true);
        let mut rng = rand::rngs::StdRng::seed_from_u64(0);
        let training = DiscTraining {
            lr: 1e-3,
            label_smoothing: false,
            gp_coef: 0.0,
            entropy_coef,
            input_noise,
            gp_norm: GpNorm::PerSample,
            clip_norm: 5.0,
        };
        // 32 rows of 2 observation and 1 action columns, uniform within 0.5 of `centre`.
        let draw = |centre: f32, rng: &mut rand::rngs::StdRng| -> (Vec<f32>, Vec<f32>) {
            let (mut obs, mut act) = (Vec::new(), Vec::new());
            for _ in 0..32 {
                obs.extend((0..2).map(|_| centre + rng.random_range(-0.5..0.5)));
                act.push(centre + rng.random_range(-0.5..0.5));
            }
            (obs, act)
        };
        let mut last = DiscStats::default();
        for step in 0..400 {
            let (eo, ea) = draw(1.0, &mut rng);
            let (po, pa) = draw(-1.0, &mut rng);
            last = step_one_part(&mut d, &training, step, (&po, &pa), (&eo, &ea), &mut rng);
        }
        let (eo, ea) = draw(1.0, &mut rng);
        let (po, pa) = draw(-1.0, &mut rng);
        let scorer = d.scorer();
        let dev = Default::default();
        // The saturating reward is -ln(1 - D), so D = 1 - exp(-r).
        let d_of = |obs: &[f32], act: &[f32]| {
            let r = scorer.rewards(obs, act, &dev);
            mean(&r.iter().map(|&r| 1.0 - (-r).exp()).collect::<Vec<_>>())
        };
        (
            d_of(&eo, &ea) - d_of(&po, &pa),
            last.d_expert - last.d_policy,
        )
    }

    /// One [`Discriminator::step`] on a single part: policy rows `(obs, act)`, expert rows
    /// `(obs, act)`.
    fn step_one_part(
        d: &mut Discriminator<CpuAutodiff>,
        training: &DiscTraining,
        step: usize,
        policy: (&[f32], &[f32]),
        expert: (&[f32], &[f32]),
        rng: &mut rand::rngs::StdRng,
    ) -> DiscStats {
        let mut parts = [DiscPart {
            policy_obs: policy.0,
            policy_act: policy.1,
            expert_obs: expert.0,
            expert_act: expert.1,
            rng,
        }];
        d.step(
            &mut parts,
            training,
            &crate::parallel::Single,
            step,
            &Default::default(),
        )
        .unwrap()
    }
}
