//! SAM (Blondé & Kalousis, AISTATS 2019): off-policy adversarial imitation. A DDPG-style
//! actor-critic (layer norm, 1-step + n-step TD, Pop-Art, prioritised replay, parameter + OU
//! noise) learns from the reward of a discriminator trained to tell expert from policy
//! `(s, a)` pairs (gradient penalty, one-sided label smoothing).
//!
//! Every default is the paper's (seed supplementary, figure 3) or the original code's
//! (`sam-reference-defaults.md`); see [`SamConfig`].

use crate::modules::{DeterministicActor, QNetwork, tensor2, values};
use crate::{
    Activation, AdaptiveParamNoise, AlgoError, AllReduce, FlatGrads, GpNorm, Init, Mlp, MlpConfig,
    ObsNormalizer, OuNoise, PopArt, adam, gradient_penalty, polyak_update,
};
use burn::module::AutodiffModule;
use burn::optim::{Adam, GradientsParams, Optimizer, adaptor::OptimizerAdaptor};
use burn::tensor::{Tensor, activation, backend::AutodiffBackend};
use rand::{Rng, SeedableRng, rngs::StdRng};
use rand_chacha::ChaCha12Rng;
use sam_core::{BoxSpace, RewardModel};
use sam_data::{Demonstrations, NStep, PrioritizedReplay, Transition};
use serde::{Deserialize, Serialize};
use std::path::Path;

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
    /// Unsuitable for tasks that end early without DAC's absorbing states (not implemented):
    /// on Hopper-v5 the policy learned to fall within 7 steps (docs/RESULTS.md).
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

/// SAM hyperparameters. `Default` is the paper's setting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SamConfig {
    /// Parallel workers, each with its own env, seed, replay buffer and noise (4).
    pub workers: usize,
    /// Seed; worker `k` uses `seed + 1_000_000 * k`.
    pub seed: u64,
    /// Total environment interactions over all workers.
    pub interactions: usize,
    /// Expert trajectories used (the first N of the demonstration file).
    pub demos: usize,
    /// Env steps per worker per iteration (4).
    pub rollout_steps: usize,
    /// Training steps per iteration (20).
    pub train_steps: usize,
    /// Discriminator updates per training step (1).
    pub d_steps: usize,
    /// Actor-critic updates per training step (3).
    pub g_steps: usize,
    /// Actor hidden widths (64, 64).
    pub actor_hidden: Vec<usize>,
    /// Critic hidden widths (64, 64).
    pub critic_hidden: Vec<usize>,
    /// Discriminator hidden widths (64, 64).
    pub disc_hidden: Vec<usize>,
    /// Leaky ReLU slope of all three networks (0.2).
    pub leaky_slope: f64,
    /// Layer norm after hidden activations in all three networks (true).
    pub layer_norm: bool,
    /// Actor learning rate (1e-4).
    pub actor_lr: f64,
    /// Critic learning rate (1e-3).
    pub critic_lr: f64,
    /// Discriminator learning rate (3e-4).
    pub disc_lr: f64,
    /// Polyak rate of the target networks (0.01).
    pub tau: f64,
    /// Discount (0.99).
    pub gamma: f32,
    /// Minibatch size (32).
    pub batch_size: usize,
    /// Replay capacity per worker (100 000).
    pub buffer_size: usize,
    /// n-step lookahead (96).
    pub nstep: usize,
    /// Weight of the 1-step TD loss (1).
    pub td1_weight: f64,
    /// Weight of the n-step TD loss (1).
    pub tdn_weight: f64,
    /// L2 weight decay on the critic's hidden weights (1e-3).
    pub critic_weight_decay: f64,
    /// Global gradient-norm clip after averaging over workers (5).
    pub clip_norm: f64,
    /// Normalise returns: critic targets are standardised with running statistics (true).
    pub normalize_returns: bool,
    /// Pop-Art: rescale the critic's output layer when the statistics move (true).
    pub popart: bool,
    /// Normalise observations with running statistics shared across workers, clipped to +-5.
    pub normalize_obs: bool,
    /// Reward scaling factor (1).
    pub reward_scale: f32,
    /// Prioritised replay (true, as the original launcher).
    pub prioritized_replay: bool,
    /// Priority exponent (0.3).
    pub per_alpha: f64,
    /// Importance-sampling exponent (1.0).
    pub per_beta: f64,
    /// Added to `|td_1 + td_n|` to form priorities (1e-6).
    pub per_eps: f64,
    /// Target action-space std of adaptive parameter noise (0.2; 0 disables).
    pub param_noise_std: f64,
    /// Training steps between parameter-noise adaptations (40).
    pub param_noise_adapt_every: usize,
    /// Ornstein-Uhlenbeck sigma (0.2; 0 disables).
    pub ou_sigma: f64,
    /// Ornstein-Uhlenbeck theta (0.15).
    pub ou_theta: f64,
    /// Ornstein-Uhlenbeck dt (0.01).
    pub ou_dt: f64,
    /// Gradient penalty coefficient (10).
    pub gp_coef: f64,
    /// Gradient norm of the penalty (per sample; `Batch` reproduces the original).
    pub gp_norm: GpNorm,
    /// One-sided label smoothing: expert labels drawn from `U(0.7, 1.2)` (true).
    pub label_smoothing: bool,
    /// Reward variant: `Saturating` (the paper), `NonSaturating` or `Logit`.
    pub reward: RewardKind,
    /// Reward source: the discriminator (imitation, default) or the env (plain RL).
    pub reward_source: RewardSource,
    /// Treat time-limit truncations as terminal, like the original code (false: bootstrap).
    pub truncation_as_terminal: bool,
    /// Behavioural-cloning epochs of the actor over the demonstrations before training (0; the
    /// seed found no consistent benefit for SAM).
    pub bc_epochs: usize,
    /// Behavioural-cloning learning rate (1e-3).
    pub bc_lr: f64,
    /// Evaluate every this many iterations (100).
    pub eval_every: usize,
    /// Evaluation episodes of the noise-free actor (10).
    pub eval_episodes: usize,
    /// Write a checkpoint every this many iterations, and at the end (500 iterations = 8 000
    /// interactions with 4 workers, a few minutes of training; 0: only at the end).
    pub checkpoint_every: usize,
    /// Complete checkpoints kept; older ones are deleted (2).
    pub keep_checkpoints: usize,
    /// Include the replay memories in checkpoints (true; without them a resumed run refills
    /// its buffers and is no longer bit-identical to an uninterrupted one).
    pub checkpoint_replay: bool,
}

impl Default for SamConfig {
    fn default() -> Self {
        Self {
            workers: 4,
            seed: 0,
            interactions: 1_000_000,
            demos: 4,
            rollout_steps: 4,
            train_steps: 20,
            d_steps: 1,
            g_steps: 3,
            actor_hidden: vec![64, 64],
            critic_hidden: vec![64, 64],
            disc_hidden: vec![64, 64],
            leaky_slope: 0.2,
            layer_norm: true,
            actor_lr: 1e-4,
            critic_lr: 1e-3,
            disc_lr: 3e-4,
            tau: 0.01,
            gamma: 0.99,
            batch_size: 32,
            buffer_size: 100_000,
            nstep: 96,
            td1_weight: 1.0,
            tdn_weight: 1.0,
            critic_weight_decay: 1e-3,
            clip_norm: 5.0,
            normalize_returns: true,
            popart: true,
            normalize_obs: true,
            reward_scale: 1.0,
            prioritized_replay: true,
            per_alpha: 0.3,
            per_beta: 1.0,
            per_eps: 1e-6,
            param_noise_std: 0.2,
            param_noise_adapt_every: 40,
            ou_sigma: 0.2,
            ou_theta: 0.15,
            ou_dt: 0.01,
            gp_coef: 10.0,
            gp_norm: GpNorm::PerSample,
            label_smoothing: true,
            reward: RewardKind::Saturating,
            reward_source: RewardSource::Discriminator,
            truncation_as_terminal: false,
            bc_epochs: 0,
            bc_lr: 1e-3,
            eval_every: 100,
            eval_episodes: 10,
            checkpoint_every: 500,
            keep_checkpoints: 2,
            checkpoint_replay: true,
        }
    }
}

impl SamConfig {
    /// The discriminator's training settings from this config.
    pub fn disc_training(&self) -> DiscTraining {
        DiscTraining {
            lr: self.disc_lr,
            label_smoothing: self.label_smoothing,
            gp_coef: self.gp_coef,
            gp_norm: self.gp_norm,
            clip_norm: self.clip_norm,
        }
    }

    /// Checks every field; the error names the first bad one.
    ///
    /// # Errors
    /// [`AlgoError::Config`] naming the field.
    pub fn validate(&self) -> Result<(), AlgoError> {
        let bad = |field, value: String, expected| {
            Err(AlgoError::Config {
                field,
                value,
                expected,
            })
        };
        if !(self.bc_lr.is_finite() && self.bc_lr > 0.0) {
            return bad("bc_lr", self.bc_lr.to_string(), "a finite value > 0");
        }
        for (field, v) in [
            ("workers", self.workers),
            ("interactions", self.interactions),
            ("demos", self.demos),
            ("rollout_steps", self.rollout_steps),
            ("train_steps", self.train_steps),
            ("g_steps", self.g_steps),
            ("batch_size", self.batch_size),
            ("buffer_size", self.buffer_size),
            ("nstep", self.nstep),
            ("param_noise_adapt_every", self.param_noise_adapt_every),
            ("eval_every", self.eval_every),
            ("keep_checkpoints", self.keep_checkpoints),
            ("eval_episodes", self.eval_episodes),
        ] {
            if v == 0 {
                return bad(field, "0".into(), "at least 1");
            }
        }
        for (field, h) in [
            ("actor_hidden", &self.actor_hidden),
            ("critic_hidden", &self.critic_hidden),
            ("disc_hidden", &self.disc_hidden),
        ] {
            if h.is_empty() || h.contains(&0) {
                return bad(field, format!("{h:?}"), "non-empty, positive widths");
            }
        }
        for (field, v) in [
            ("actor_lr", self.actor_lr),
            ("critic_lr", self.critic_lr),
            ("disc_lr", self.disc_lr),
            ("clip_norm", self.clip_norm),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return bad(field, v.to_string(), "a positive, finite value");
            }
        }
        for (field, v) in [
            ("td1_weight", self.td1_weight),
            ("tdn_weight", self.tdn_weight),
            ("critic_weight_decay", self.critic_weight_decay),
            ("param_noise_std", self.param_noise_std),
            ("ou_sigma", self.ou_sigma),
            ("ou_theta", self.ou_theta),
            ("gp_coef", self.gp_coef),
            ("per_eps", self.per_eps),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(field, v.to_string(), "a non-negative, finite value");
            }
        }
        if !(self.leaky_slope >= 0.0 && self.leaky_slope < 1.0) {
            return bad(
                "leaky_slope",
                self.leaky_slope.to_string(),
                "a slope in [0, 1)",
            );
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return bad("tau", self.tau.to_string(), "a Polyak rate in (0, 1]");
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad("gamma", self.gamma.to_string(), "a discount in [0, 1]");
        }
        if !(0.0..=1.0).contains(&self.per_alpha) || !(0.0..=1.0).contains(&self.per_beta) {
            return bad(
                "per_alpha/per_beta",
                format!("{}/{}", self.per_alpha, self.per_beta),
                "exponents in [0, 1]",
            );
        }
        if !(self.ou_dt > 0.0 && self.ou_dt.is_finite()) {
            return bad("ou_dt", self.ou_dt.to_string(), "a positive time step");
        }
        if !(self.reward_scale.is_finite() && self.reward_scale > 0.0) {
            return bad(
                "reward_scale",
                self.reward_scale.to_string(),
                "a positive scale",
            );
        }
        if self.td1_weight == 0.0 && self.tdn_weight == 0.0 {
            return bad(
                "td1_weight",
                "0".into(),
                "at least one of td1_weight and tdn_weight > 0",
            );
        }
        Ok(())
    }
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
    /// Which gradient norm the penalty pulls towards 1.
    pub gp_norm: GpNorm,
    /// Global gradient-norm clip after averaging over workers.
    pub clip_norm: f64,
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
    opt: OptimizerAdaptor<Adam, Mlp<B>, B>,
    obs_dim: usize,
    act_dim: usize,
    kind: RewardKind,
    normalize_obs: bool,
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
            opt: adam(),
            obs_dim,
            act_dim,
            kind,
            normalize_obs,
        }
    }

    fn inputs(&self, obs: &[f32], act: &[f32]) -> Vec<f32> {
        let obs = if self.normalize_obs {
            self.obs_norm.normalized(obs)
        } else {
            obs.to_vec()
        };
        let mut x = Vec::with_capacity(obs.len() + act.len());
        for (o, a) in obs
            .chunks_exact(self.obs_dim)
            .zip(act.chunks_exact(self.act_dim))
        {
            x.extend_from_slice(o);
            x.extend_from_slice(a);
        }
        x
    }

    /// The Adam state (for checkpoints).
    pub(crate) fn optimizer(&self) -> &OptimizerAdaptor<Adam, Mlp<B>, B> {
        &self.opt
    }

    /// Replaces the Adam state (when restoring a checkpoint).
    pub(crate) fn set_optimizer(&mut self, opt: OptimizerAdaptor<Adam, Mlp<B>, B>) {
        self.opt = opt;
    }

    /// Rewards for flat `(obs, act)` rows, computed without autodiff.
    pub fn rewards(&self, obs: &[f32], act: &[f32], device: &B::Device) -> Vec<f32> {
        let x = self.inputs(obs, act);
        let net = self.net.valid();
        let logits = net.forward(tensor2(&x, self.obs_dim + self.act_dim, device));
        values(reward_from_logits(logits, self.kind))
    }

    /// One update from an expert and a policy batch (flat rows), with gradients averaged over
    /// `group` before clipping and Adam.
    pub fn update<G: AllReduce + ?Sized, R: Rng + ?Sized>(
        &mut self,
        expert: (&[f32], &[f32]),
        policy: (&[f32], &[f32]),
        cfg: &DiscTraining,
        group: &G,
        rng: &mut R,
        device: &B::Device,
    ) -> DiscStats {
        let w = self.obs_dim + self.act_dim;
        let xe = self.inputs(expert.0, expert.1);
        let xp = self.inputs(policy.0, policy.1);
        let n_e = xe.len() / w;
        let n_p = xp.len() / w;
        let le = self.net.forward(tensor2::<B>(&xe, w, device));
        let lp = self.net.forward(tensor2::<B>(&xp, w, device));
        let labels: Vec<f32> = (0..n_e)
            .map(|_| {
                if cfg.label_smoothing {
                    rng.random_range(0.7..1.2)
                } else {
                    1.0
                }
            })
            .collect();
        let y = tensor2::<B>(&labels, 1, device);
        // BCE with logits: y * softplus(-l) + (1 - y) * softplus(l).
        let loss_e = (y.clone() * activation::softplus(-le.clone(), 1.0)
            + (y.neg().add_scalar(1.0)) * activation::softplus(le.clone(), 1.0))
        .mean();
        let loss_p = activation::softplus(lp.clone(), 1.0).mean();
        let loss = loss_e + loss_p;
        let n = n_e.min(n_p);
        let eps: Vec<f32> = (0..n)
            .flat_map(|_| {
                let e: f32 = rng.random();
                std::iter::repeat_n(e, w)
            })
            .collect();
        let interp: Vec<f32> = (0..n * w)
            .map(|i| eps[i] * xe[i] + (1.0 - eps[i]) * xp[i])
            .collect();
        let penalty = gradient_penalty(
            &self.net,
            tensor2::<B>(&interp, w, device),
            cfg.gp_norm,
            cfg.gp_coef,
        );
        let stats = DiscStats {
            loss: f64::from(values(loss.clone().inner())[0]),
            penalty: f64::from(values(penalty.clone().inner().unsqueeze_dim::<2>(0))[0]),
            d_expert: mean(&values(activation::sigmoid(le).inner())),
            d_policy: mean(&values(activation::sigmoid(lp).inner())),
        };
        let total = loss + penalty.unsqueeze_dim::<2>(0).mean();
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

impl<B: AutodiffBackend> RewardModel<B::InnerBackend> for Discriminator<B> {
    fn reward(
        &self,
        obs: Tensor<B::InnerBackend, 2>,
        action: Tensor<B::InnerBackend, 2>,
    ) -> Tensor<B::InnerBackend, 2> {
        let device = obs.device();
        let r = self.rewards(&values(obs), &values(action), &device);
        tensor2(&r, 1, &device)
    }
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

/// Rows `idx` of a row-major `[rows, dim]` array, concatenated.
pub(crate) fn gather_rows(data: &[f32], dim: usize, idx: &[usize]) -> Vec<f32> {
    idx.iter()
        .flat_map(|&i| data[i * dim..(i + 1) * dim].iter().copied())
        .collect()
}

fn mean(v: &[f32]) -> f64 {
    v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len().max(1) as f64
}

/// Averages gradients over the group (fixed rank order), clips them to a global norm and
/// applies the optimiser: every worker ends with identical parameters.
pub fn apply_averaged<
    B: AutodiffBackend,
    M: AutodiffModule<B>,
    O: Optimizer<M, B>,
    G: AllReduce + ?Sized,
>(
    opt: &mut O,
    lr: f64,
    module: M,
    grads: &GradientsParams,
    clip: f64,
    group: &G,
    device: &B::Device,
) -> M {
    let mut flat = FlatGrads::from_grads::<B, M>(&module, grads);
    group.mean(&mut flat.values);
    flat.clip_global_norm(clip);
    opt.step(lr, module, flat.to_params::<B>(device))
}

/// Statistics of one iteration (worker 0's view; parameters are identical on all workers).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SamStats {
    /// Last critic loss.
    pub critic_loss: f64,
    /// Last actor loss.
    pub actor_loss: f64,
    /// Last discriminator statistics.
    pub disc: DiscStats,
    /// Mean (de-normalised) `Q(s, a)` on the last batch.
    pub q_mean: f64,
    /// Mean discriminator reward on the last batch.
    pub reward_mean: f64,
    /// Current parameter-noise std.
    pub param_noise_std: f64,
}

/// One SAM worker: its env interaction state, replay memory, noise, and a replica of the
/// networks (kept identical across workers by averaged gradients).
pub struct SamWorker<B: AutodiffBackend, G: AllReduce> {
    cfg: SamConfig,
    group: G,
    device: B::Device,
    obs_dim: usize,
    act_dim: usize,
    space: BoxSpace,
    actor: DeterministicActor<B>,
    actor_target: DeterministicActor<B::InnerBackend>,
    acting: DeterministicActor<B::InnerBackend>,
    perturbed: DeterministicActor<B::InnerBackend>,
    critic: QNetwork<B>,
    critic_target: QNetwork<B::InnerBackend>,
    actor_opt: OptimizerAdaptor<Adam, DeterministicActor<B>, B>,
    critic_opt: OptimizerAdaptor<Adam, QNetwork<B>, B>,
    disc: Discriminator<B>,
    obs_norm: ObsNormalizer,
    popart: PopArt,
    replay: PrioritizedReplay,
    param_noise: AdaptiveParamNoise,
    ou: OuNoise,
    // ChaCha12 is StdRng's algorithm (same stream from the same seed) with an exposed position,
    // so that checkpoints can save it.
    rng: ChaCha12Rng,
    expert_obs: Vec<f32>,
    expert_act: Vec<f32>,
    train_steps: usize,
    last: SamStats,
}

/// A worker's serde state in a checkpoint (networks and optimisers are burn records beside it).
#[derive(Serialize, Deserialize)]
struct WorkerState {
    rank: usize,
    obs_norm: ObsNormalizer,
    disc_obs_norm: ObsNormalizer,
    popart: PopArt,
    replay: Option<PrioritizedReplay>,
    param_noise: AdaptiveParamNoise,
    ou: OuNoise,
    rng: crate::checkpoint::RngState,
    train_steps: usize,
    last: SamStats,
}

/// Freshly initialised networks, built once and cloned into every worker so that all replicas
/// start identical.
#[derive(Debug, Clone)]
pub struct SamNetworks<B: AutodiffBackend> {
    /// Actor.
    pub actor: DeterministicActor<B>,
    /// Critic.
    pub critic: QNetwork<B>,
    /// Discriminator network.
    pub disc: Mlp<B>,
}

impl<B: AutodiffBackend> SamNetworks<B> {
    /// Initialises the three networks from `cfg.seed`.
    pub fn new(obs_dim: usize, space: &BoxSpace, cfg: &SamConfig, device: &B::Device) -> Self {
        // Our own generator, not burn's process-global backend seed: workers build their
        // replicas concurrently, and each must get exactly the same values.
        let mut rng = StdRng::seed_from_u64(cfg.seed ^ 0x5a5a_5a5a);
        let act = Activation::LeakyRelu(cfg.leaky_slope);
        let actor = DeterministicActor::with_rng(
            obs_dim,
            space,
            &cfg.actor_hidden,
            act,
            cfg.layer_norm,
            Init::HeNormal,
            device,
            &mut rng,
        );
        let critic = QNetwork::with_rng(
            obs_dim,
            space.dim(),
            &cfg.critic_hidden,
            act,
            cfg.layer_norm,
            Init::HeNormal,
            device,
            &mut rng,
        );
        let disc = MlpConfig::new(obs_dim + space.dim(), cfg.disc_hidden.clone(), 1)
            .with_activation(act)
            .with_layer_norm(cfg.layer_norm)
            .with_init(Init::HeNormal)
            .init_with_rng(device, &mut rng);
        Self {
            actor,
            critic,
            disc,
        }
    }
}

fn huber<B: burn::tensor::backend::Backend>(x: Tensor<B, 2>) -> Tensor<B, 2> {
    let a = x.abs();
    let q = a.clone().clamp_max(1.0);
    q.clone().powi_scalar(2) * 0.5 + a - q
}

impl<B: AutodiffBackend, G: AllReduce> SamWorker<B, G> {
    /// A worker of rank `group.rank()`, with its share of the expert data.
    ///
    /// # Errors
    /// [`AlgoError::Config`] for a bad config, [`AlgoError::Data`] for bad buffer sizes.
    pub fn new(
        nets: SamNetworks<B>,
        obs_dim: usize,
        space: &BoxSpace,
        expert: Option<&Demonstrations>,
        cfg: SamConfig,
        group: G,
        device: &B::Device,
    ) -> Result<Self, AlgoError> {
        cfg.validate()?;
        let act_dim = space.dim();
        let seed = cfg.seed.wrapping_add(1_000_000 * group.rank() as u64);
        let (expert_obs, expert_act) = match (expert, cfg.reward_source) {
            (Some(d), _) => d.flat_obs_actions(),
            (None, RewardSource::Environment) => (Vec::new(), Vec::new()),
            (None, RewardSource::Discriminator) => {
                return Err(AlgoError::Config {
                    field: "reward_source",
                    value: "Discriminator".into(),
                    expected: "expert demonstrations (or reward_source = Environment)",
                });
            }
        };
        let disc =
            Discriminator::from_net(nets.disc, obs_dim, act_dim, cfg.reward, cfg.normalize_obs);
        let acting = nets.actor.valid();
        Ok(Self {
            obs_dim,
            act_dim,
            space: space.clone(),
            actor_target: nets.actor.valid(),
            perturbed: acting.clone(),
            acting,
            critic_target: nets.critic.valid(),
            actor: nets.actor,
            critic: nets.critic,
            actor_opt: adam(),
            critic_opt: adam(),
            disc,
            obs_norm: ObsNormalizer::new(obs_dim),
            popart: PopArt::default(),
            replay: PrioritizedReplay::new(cfg.buffer_size, obs_dim, act_dim, cfg.per_alpha)?,
            param_noise: AdaptiveParamNoise::new(cfg.param_noise_std, cfg.param_noise_std),
            ou: OuNoise::new(act_dim, cfg.ou_sigma, cfg.ou_theta, cfg.ou_dt),
            rng: ChaCha12Rng::seed_from_u64(seed),
            expert_obs,
            expert_act,
            train_steps: 0,
            last: SamStats::default(),
            group,
            device: device.clone(),
            cfg,
        })
    }

    /// Rank of this worker.
    pub fn rank(&self) -> usize {
        self.group.rank()
    }

    /// Seed of this worker's environment and generator.
    pub fn worker_seed(&self) -> u64 {
        self.cfg
            .seed
            .wrapping_add(1_000_000 * self.group.rank() as u64)
    }

    /// Latest statistics.
    pub fn stats(&self) -> SamStats {
        SamStats {
            param_noise_std: self.param_noise.std,
            ..self.last
        }
    }

    /// The noise-free actor (acting copy) and the observation normaliser it expects.
    pub fn policy(&self) -> (&DeterministicActor<B::InnerBackend>, &ObsNormalizer) {
        (&self.acting, &self.obs_norm)
    }

    fn norm_obs(&self, obs: &[f32]) -> Vec<f32> {
        if self.cfg.normalize_obs {
            self.obs_norm.normalized(obs)
        } else {
            obs.to_vec()
        }
    }

    /// The noise-free action (evaluation).
    pub fn act_eval(&self, obs: &[f32]) -> Vec<f32> {
        let o = self.norm_obs(obs);
        values(self.acting.forward(tensor2(&o, self.obs_dim, &self.device)))
    }

    /// The exploring action: perturbed actor plus OU noise, clipped to the action box.
    pub fn act_explore(&mut self, obs: &[f32]) -> Vec<f32> {
        let o = self.norm_obs(obs);
        let net = if self.cfg.param_noise_std > 0.0 {
            &self.perturbed
        } else {
            &self.acting
        };
        let mut a = values(net.forward(tensor2(&o, self.obs_dim, &self.device)));
        if self.cfg.ou_sigma > 0.0 {
            self.ou.apply(&mut a, &mut self.rng);
        }
        self.space.clip(&mut a);
        a
    }

    /// Re-draws the parameter perturbation and resets the OU process (at episode starts).
    pub fn reset_noise(&mut self) {
        self.ou.reset();
        if self.cfg.param_noise_std > 0.0 {
            self.perturbed = self.perturb_acting();
        }
    }

    /// Stores a transition (the env reward is kept but SAM learns from the discriminator's).
    ///
    /// # Errors
    /// [`AlgoError::Data`].
    pub fn observe(&mut self, t: Transition<'_>) -> Result<(), AlgoError> {
        self.replay.push(t)?;
        Ok(())
    }

    /// Merges the observations every worker collected this iteration into the shared
    /// normaliser, in rank order.
    pub fn update_obs_stats(&mut self, new_obs: &[f32]) {
        if !self.cfg.normalize_obs {
            return;
        }
        for rows in self.group.gather(new_obs) {
            self.obs_norm.stats.update(&rows);
        }
    }

    /// Behavioural cloning of the actor onto the expert actions (`bc_epochs` epochs of
    /// minibatch Adam on the squared error, batch 128), after the observation statistics absorb
    /// the expert observations. The actor's target and acting copies are reset to the result.
    /// Returns each epoch's mean loss.
    ///
    /// # Errors
    /// [`AlgoError::Config`] without demonstrations; [`AlgoError::NonFinite`] on divergence.
    pub fn behavioural_cloning(&mut self, epochs: usize) -> Result<Vec<f64>, AlgoError> {
        let norm = self.cfg.normalize_obs.then_some(&mut self.obs_norm);
        if !crate::bc::prepare_pretraining(
            epochs,
            &self.expert_obs,
            &self.expert_act,
            norm,
            &self.group,
        )? {
            return Ok(Vec::new());
        }
        let obs = self.norm_obs(&self.expert_obs.clone());
        let (actor, losses) = crate::bc::behavioural_cloning(
            self.actor.clone(),
            |a: &DeterministicActor<B>, o| a.forward(o),
            &obs,
            &self.expert_act,
            (self.obs_dim, self.act_dim),
            epochs,
            self.cfg.bc_lr,
            128,
            self.cfg.seed,
            &self.group,
            &self.device,
        )?;
        self.actor = actor;
        self.acting = self.actor.valid();
        self.actor_target = self.actor.valid();
        self.perturbed = self.actor.valid();
        Ok(losses)
    }

    /// One training step: `d_steps` discriminator updates, then `g_steps` actor-critic updates
    /// (each followed by the target updates), and parameter-noise adaptation every
    /// `param_noise_adapt_every` steps.
    ///
    /// # Errors
    /// [`AlgoError::Data`] when the buffer is empty, [`AlgoError::NonFinite`] on divergence.
    pub fn train_step(&mut self) -> Result<(), AlgoError> {
        if self.cfg.reward_source == RewardSource::Discriminator {
            for _ in 0..self.cfg.d_steps {
                self.disc_update()?;
            }
        }
        for _ in 0..self.cfg.g_steps {
            self.ac_update()?;
        }
        self.train_steps += 1;
        if self.cfg.param_noise_std > 0.0
            && self
                .train_steps
                .is_multiple_of(self.cfg.param_noise_adapt_every)
        {
            self.adapt_param_noise()?;
        }
        Ok(())
    }

    fn disc_update(&mut self) -> Result<(), AlgoError> {
        let n = self.cfg.batch_size;
        let batch = self.replay.buffer().sample(n, None, &mut self.rng)?;
        let rows = self.expert_act.len() / self.act_dim;
        let idx: Vec<usize> = (0..n).map(|_| self.rng.random_range(0..rows)).collect();
        let eo = gather_rows(&self.expert_obs, self.obs_dim, &idx);
        let ea = gather_rows(&self.expert_act, self.act_dim, &idx);
        if self.cfg.normalize_obs {
            let mut both = batch.obs.clone();
            both.extend_from_slice(&eo);
            for rows in self.group.gather(&both) {
                self.disc.obs_norm.stats.update(&rows);
            }
        }
        let training = self.cfg.disc_training();
        self.last.disc = self.disc.update(
            (&eo, &ea),
            (&batch.obs, &batch.actions),
            &training,
            &self.group,
            &mut self.rng,
            &self.device,
        );
        if !(self.last.disc.loss.is_finite() && self.last.disc.penalty.is_finite()) {
            return Err(AlgoError::NonFinite {
                what: "discriminator loss",
                value: self.last.disc.loss,
                update: self.train_steps,
            });
        }
        Ok(())
    }

    fn value_of(&self, q: Tensor<B::InnerBackend, 2>) -> Vec<f32> {
        let v = values(q);
        if self.cfg.normalize_returns {
            self.popart.denormalize(&v)
        } else {
            v
        }
    }

    fn ac_update(&mut self) -> Result<(), AlgoError> {
        let cfg = self.cfg.clone();
        let dev = self.device.clone();
        let (od, ad) = (self.obs_dim, self.act_dim);
        let n = cfg.batch_size;
        let batch = if cfg.prioritized_replay {
            self.replay.sample(n, cfg.per_beta, None, &mut self.rng)?
        } else {
            self.replay.buffer().sample(n, None, &mut self.rng)?
        };
        let buf = self.replay.buffer();
        let windows = buf.nstep_windows(&batch.indices, NStep::new(cfg.nstep, cfg.gamma)?)?;
        let members = buf.gather(&windows.members, None)?;
        let raw = match cfg.reward_source {
            RewardSource::Discriminator => self.disc.rewards(&members.obs, &members.actions, &dev),
            RewardSource::Environment => members.rewards.clone(),
        };
        let r_members: Vec<f32> = raw.iter().map(|r| r * cfg.reward_scale).collect();
        let r1: Vec<f32> = windows.offsets[..n].iter().map(|&o| r_members[o]).collect();
        let rn = windows.discounted_sums(&r_members);
        let lasts = buf.gather(&windows.last, None)?;
        let cont1: Vec<f32> = batch
            .terminated
            .iter()
            .zip(&batch.truncated)
            .map(|(&te, &tr)| {
                if te || (cfg.truncation_as_terminal && tr) {
                    0.0
                } else {
                    1.0
                }
            })
            .collect();
        let disc_n: Vec<f32> = windows
            .discounts
            .iter()
            .zip(&lasts.truncated)
            .map(|(&d, &tr)| {
                if cfg.truncation_as_terminal && tr {
                    0.0
                } else {
                    d
                }
            })
            .collect();
        // Bootstrap values from the target networks (inner backend, no autodiff).
        let next1 = tensor2::<B::InnerBackend>(&self.norm_obs(&batch.next_obs), od, &dev);
        let nextn = tensor2::<B::InnerBackend>(&self.norm_obs(&lasts.next_obs), od, &dev);
        let q1 = self.value_of(
            self.critic_target
                .forward(next1.clone(), self.actor_target.forward(next1)),
        );
        let qn = self.value_of(
            self.critic_target
                .forward(nextn.clone(), self.actor_target.forward(nextn)),
        );
        let y1: Vec<f32> = (0..n)
            .map(|i| r1[i] + cfg.gamma * cont1[i] * q1[i])
            .collect();
        let yn: Vec<f32> = (0..n).map(|i| rn[i] + disc_n[i] * qn[i]).collect();
        if cfg.normalize_returns {
            let mut both = y1.clone();
            both.extend_from_slice(&yn);
            let old = self.popart.mean_std();
            for rows in self.group.gather(&both) {
                self.popart.stats.update(&rows);
            }
            let new = self.popart.mean_std();
            if cfg.popart && old != new {
                let mut critic = self.critic.clone();
                critic.net = PopArt::rescale(critic.net, old, new);
                self.critic = critic;
                let mut target = self.critic_target.clone();
                target.net = PopArt::rescale(target.net, old, new);
                self.critic_target = target;
            }
        }
        let (t1, tn) = if cfg.normalize_returns {
            (self.popart.normalize(&y1), self.popart.normalize(&yn))
        } else {
            (y1, yn)
        };
        let obs = tensor2::<B>(&self.norm_obs(&batch.obs), od, &dev);
        let act = tensor2::<B>(&batch.actions, ad, &dev);
        let pred = self.critic.forward(obs.clone(), act);
        let d1 = pred.clone() - tensor2::<B>(&t1, 1, &dev);
        let dn = pred.clone() - tensor2::<B>(&tn, 1, &dev);
        let w = tensor2::<B>(&batch.weights, 1, &dev);
        let td_loss =
            (w * (huber(d1.clone()) * cfg.td1_weight + huber(dn.clone()) * cfg.tdn_weight)).mean();
        let loss = td_loss
            + self
                .critic
                .net
                .hidden_weight_l2()
                .unsqueeze_dim::<2>(0)
                .mean()
                * cfg.critic_weight_decay;
        let critic_loss = f64::from(values(loss.clone().inner())[0]);
        if !critic_loss.is_finite() {
            return Err(AlgoError::NonFinite {
                what: "critic loss",
                value: critic_loss,
                update: self.train_steps,
            });
        }
        let pred_v = values(pred.inner());
        self.last.q_mean = mean(&self.value_of(tensor2(&pred_v, 1, &dev)));
        self.last.reward_mean = mean(&r1);
        self.last.critic_loss = critic_loss;
        if cfg.prioritized_replay {
            let (a, b) = (values(d1.inner()), values(dn.inner()));
            let pr: Vec<f64> = a
                .iter()
                .zip(&b)
                .map(|(x, y)| f64::from((x + y).abs()) + cfg.per_eps)
                .collect();
            self.replay.update_priorities(&batch.indices, &pr)?;
        }
        let grads = GradientsParams::from_grads(loss.backward(), &self.critic);
        self.critic = apply_averaged(
            &mut self.critic_opt,
            cfg.critic_lr,
            self.critic.clone(),
            &grads,
            cfg.clip_norm,
            &self.group,
            &dev,
        );

        let a = self.actor.forward(obs.clone());
        let actor_loss = -self.critic.forward(obs, a).mean();
        self.last.actor_loss = f64::from(values(actor_loss.clone().inner())[0]);
        let grads = GradientsParams::from_grads(actor_loss.backward(), &self.actor);
        self.actor = apply_averaged(
            &mut self.actor_opt,
            cfg.actor_lr,
            self.actor.clone(),
            &grads,
            cfg.clip_norm,
            &self.group,
            &dev,
        );
        self.actor_target = polyak_update::<B, _>(self.actor_target.clone(), &self.actor, cfg.tau);
        self.critic_target =
            polyak_update::<B, _>(self.critic_target.clone(), &self.critic, cfg.tau);
        self.acting = self.actor.valid();
        Ok(())
    }

    fn perturb_acting(&mut self) -> DeterministicActor<B::InnerBackend> {
        let mut p = self.acting.clone();
        p.net = self.param_noise.perturb(&self.acting.net, &mut self.rng);
        p
    }

    fn adapt_param_noise(&mut self) -> Result<(), AlgoError> {
        let batch = self
            .replay
            .buffer()
            .sample(self.cfg.batch_size, None, &mut self.rng)?;
        let o = tensor2::<B::InnerBackend>(&self.norm_obs(&batch.obs), self.obs_dim, &self.device);
        let probe = self.perturb_acting();
        let a = values(self.acting.forward(o.clone()));
        let b = values(probe.forward(o));
        let mut d = [AdaptiveParamNoise::distance(&a, &b) as f32];
        self.group.mean(&mut d);
        self.param_noise.adapt(f64::from(d[0]));
        Ok(())
    }
}

impl<B: AutodiffBackend, G: AllReduce> crate::run_loop::RunWorker for SamWorker<B, G> {
    type Group = G;

    fn save_policy(&self, run_dir: &Path, suffix: &str) -> Result<(), AlgoError> {
        let actor = &self.acting;
        let bounds = |sign: f32| -> Vec<f32> {
            actor
                .mid
                .iter()
                .zip(&actor.half_range)
                .map(|(m, h)| m + sign * h)
                .collect()
        };
        let spec = crate::ActorSpec {
            obs_dim: self.obs_dim,
            action_low: bounds(-1.0),
            action_high: bounds(1.0),
            hidden: self.cfg.actor_hidden.clone(),
            activation: crate::Activation::LeakyRelu(self.cfg.leaky_slope),
            layer_norm: self.cfg.layer_norm,
        };
        crate::save_actor(actor, &run_dir.join(format!("actor{suffix}")), &spec)?;
        crate::files::save_obs_norm(
            run_dir,
            suffix,
            self.cfg.normalize_obs.then_some(&self.obs_norm),
        )
    }

    fn act_eval(&self, obs: &[f32]) -> Vec<f32> {
        SamWorker::act_eval(self, obs)
    }

    fn group(&self) -> &G {
        &self.group
    }

    /// Writes this worker's complete state into a checkpoint directory: every network (online,
    /// target, acting, perturbed, discriminator), the three Adam states, normalisers, Pop-Art
    /// statistics, noise states, the generator's exact position, counters and (with
    /// `checkpoint_replay`) the replay memory.
    ///
    /// # Errors
    /// [`AlgoError::Io`] / [`AlgoError::Checkpoint`].
    fn save_state(&self, dir: &Path) -> Result<(), AlgoError> {
        use crate::checkpoint::{module_bytes, optim_bytes, to_msgpack, write_file};
        let with_replay = self.cfg.checkpoint_replay;
        let r = SamWorker::rank(self);
        let state = WorkerState {
            rank: r,
            obs_norm: self.obs_norm.clone(),
            disc_obs_norm: self.disc.obs_norm.clone(),
            popart: self.popart.clone(),
            replay: with_replay.then(|| self.replay.clone()),
            param_noise: self.param_noise.clone(),
            ou: self.ou.clone(),
            rng: crate::checkpoint::RngState::of(&self.rng),
            train_steps: self.train_steps,
            last: self.last,
        };
        write_file(dir, &format!("w{r}-state.msgpack"), &to_msgpack(&state)?)?;
        write_file(dir, &format!("w{r}-actor.mpk"), &module_bytes(&self.actor)?)?;
        write_file(
            dir,
            &format!("w{r}-critic.mpk"),
            &module_bytes(&self.critic)?,
        )?;
        write_file(
            dir,
            &format!("w{r}-actor_target.mpk"),
            &module_bytes(&self.actor_target)?,
        )?;
        write_file(
            dir,
            &format!("w{r}-critic_target.mpk"),
            &module_bytes(&self.critic_target)?,
        )?;
        write_file(
            dir,
            &format!("w{r}-acting.mpk"),
            &module_bytes(&self.acting)?,
        )?;
        write_file(
            dir,
            &format!("w{r}-perturbed.mpk"),
            &module_bytes(&self.perturbed)?,
        )?;
        write_file(
            dir,
            &format!("w{r}-disc.mpk"),
            &module_bytes(&self.disc.net)?,
        )?;
        write_file(
            dir,
            &format!("w{r}-actor_opt.mpk"),
            &optim_bytes::<B, DeterministicActor<B>, _>(&self.actor_opt)?,
        )?;
        write_file(
            dir,
            &format!("w{r}-critic_opt.mpk"),
            &optim_bytes::<B, QNetwork<B>, _>(&self.critic_opt)?,
        )?;
        write_file(
            dir,
            &format!("w{r}-disc_opt.mpk"),
            &optim_bytes::<B, Mlp<B>, _>(&self.disc.opt)?,
        )?;
        Ok(())
    }

    /// Restores a state written by `save_state` (this worker's rank), checking every file
    /// against its checksum.
    ///
    /// # Errors
    /// [`AlgoError::Checkpoint`] for damaged or mismatched files.
    fn load_state(
        &mut self,
        dir: &Path,
        files: &[crate::checkpoint::FileEntry],
    ) -> Result<(), AlgoError> {
        use crate::checkpoint::{from_msgpack, module_from_bytes, optim_from_bytes, read_file};
        let r = SamWorker::rank(self);
        let d = &self.device;
        let file = |name: &str| -> Result<(Vec<u8>, std::path::PathBuf), AlgoError> {
            let n = format!("w{r}-{name}");
            Ok((read_file(dir, &n, files)?, dir.join(n)))
        };
        let (bytes, p) = file("state.msgpack")?;
        let state: WorkerState = from_msgpack(&bytes, &p)?;
        let mismatch = |detail: String| AlgoError::Checkpoint {
            path: p.display().to_string(),
            detail,
        };
        if state.rank != r || state.obs_norm.stats.dim() != self.obs_dim {
            return Err(mismatch(format!(
                "worker {} with {} observation dimensions, expected worker {r} with {}",
                state.rank,
                state.obs_norm.stats.dim(),
                self.obs_dim
            )));
        }
        let (b, p) = file("actor.mpk")?;
        self.actor = module_from_bytes(self.actor.clone(), b, &p, d)?;
        let (b, p) = file("critic.mpk")?;
        self.critic = module_from_bytes(self.critic.clone(), b, &p, d)?;
        let (b, p) = file("actor_target.mpk")?;
        self.actor_target = module_from_bytes(self.actor_target.clone(), b, &p, d)?;
        let (b, p) = file("critic_target.mpk")?;
        self.critic_target = module_from_bytes(self.critic_target.clone(), b, &p, d)?;
        let (b, p) = file("acting.mpk")?;
        self.acting = module_from_bytes(self.acting.clone(), b, &p, d)?;
        let (b, p) = file("perturbed.mpk")?;
        self.perturbed = module_from_bytes(self.perturbed.clone(), b, &p, d)?;
        let (b, p) = file("disc.mpk")?;
        self.disc.net = module_from_bytes(self.disc.net.clone(), b, &p, d)?;
        let (b, p) = file("actor_opt.mpk")?;
        self.actor_opt =
            optim_from_bytes::<B, DeterministicActor<B>, _>(self.actor_opt.clone(), b, &p, d)?;
        let (b, p) = file("critic_opt.mpk")?;
        self.critic_opt = optim_from_bytes::<B, QNetwork<B>, _>(self.critic_opt.clone(), b, &p, d)?;
        let (b, p) = file("disc_opt.mpk")?;
        self.disc.opt = optim_from_bytes::<B, Mlp<B>, _>(self.disc.opt.clone(), b, &p, d)?;
        if let Some(replay) = state.replay {
            replay.validate()?;
            if replay.buffer().capacity() != self.cfg.buffer_size {
                return Err(mismatch(format!(
                    "replay capacity {} but the config says {}",
                    replay.buffer().capacity(),
                    self.cfg.buffer_size
                )));
            }
            self.replay = replay;
        }
        self.obs_norm = state.obs_norm;
        self.disc.obs_norm = state.disc_obs_norm;
        self.popart = state.popart;
        self.param_noise = state.param_noise;
        self.ou = state.ou;
        self.rng = state.rng.restore();
        self.train_steps = state.train_steps;
        self.last = state.last;
        Ok(())
    }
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
