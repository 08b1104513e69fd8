//! SAM's learner: one actor, critic and discriminator (with their targets and Adam states) that
//! update once per step on the stacked sub-batches of all its collectors.
//!
//! W workers whose gradients are averaged are one learner over W sub-batches: every loss here is
//! a mean over equal-sized per-sample terms, so the gradient of the mean over the stacked
//! `W x batch_size` rows equals the mean of the W per-worker gradients (the gradient penalty's
//! batch-level norm is taken per sub-batch). What stays per worker is what the paper keeps per
//! worker: its replay memory and priorities, importance weights, noise and random draws (each
//! collector's own generator). Across learner threads or processes (the `group`), gradients are
//! averaged and statistics gathered in collector order, so a run depends on the total number of
//! collectors and the seed, not on how they are split.

use super::collector::{Collector, STORED_REWARD};
use super::{DiscWindowRows, SamConfig};
use crate::AlgoError;
use crate::absorbing::is_absorbing;
use crate::adversarial::{
    DiscPart, DiscTraining, Discriminator, ExpertRows, RewardLearner, RewardSource, StandardReward,
    score_rows,
};
use crate::nn::{Activation, Init, Mlp, MlpConfig};
use crate::nn::{DeterministicActor, QNetwork, TwinQ, tensor2, values};
use crate::noise::AdaptiveParamNoise;
use crate::normalize::{ObsNormalizer, PopArt};
use crate::optim::{FlatGrads, adam, apply_flat_averaged, polyak_update};
use crate::parallel::{AllReduce, Single, gather_parts};
use burn::module::AutodiffModule;
use burn::optim::{Adam, GradientsParams, adaptor::OptimizerAdaptor};
use burn::tensor::{Tensor, TensorData, backend::AutodiffBackend};
use rand::{Rng, SeedableRng, rngs::StdRng};
use rand_chacha::ChaCha12Rng;
use sam_core::{BoxSpace, Critic, PerturbablePolicy, Policy, RewardModel};
use sam_data::{Batch, Demonstrations, NStep, NStepWindows};
use serde::{Deserialize, Serialize};

/// What SAM asks of its actor: a deterministic [`Policy`] on the autodiff backend whose inner
/// (acting, target) copy is a [`PerturbablePolicy`]. Implemented for every such burn module;
/// [`DeterministicActor`] is the paper's.
pub trait SamActor<B: AutodiffBackend>:
    AutodiffModule<B, InnerModule: PerturbablePolicy<B::InnerBackend> + Sync> + Policy<B>
{
}

impl<B: AutodiffBackend, A> SamActor<B> for A
where
    A: AutodiffModule<B> + Policy<B>,
    A::InnerModule: PerturbablePolicy<B::InnerBackend> + Sync,
{
}

/// What SAM asks of its critic: a [`Critic`] on the autodiff backend and on the inner one (the
/// target copy). Implemented for every such burn module; [`QNetwork`] is the paper's.
pub trait SamCritic<B: AutodiffBackend>:
    AutodiffModule<B, InnerModule: Critic<B::InnerBackend> + Sync> + Critic<B>
{
}

impl<B: AutodiffBackend, C> SamCritic<B> for C
where
    C: AutodiffModule<B> + Critic<B>,
    C::InnerModule: Critic<B::InnerBackend> + Sync,
{
}

/// The three pieces a [`SamLearner`] is made of: any actor, critic and reward that fit the
/// seams ([`SamActor`], [`SamCritic`], [`RewardLearner`]). [`SamNetworks::into_parts`] gives
/// the paper's.
#[derive(Debug, Clone)]
pub struct SamParts<A, C, R> {
    /// The actor.
    pub actor: A,
    /// The critic.
    pub critic: C,
    /// The reward.
    pub reward: R,
}

/// Statistics of the latest training step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SamStats {
    /// Last critic loss.
    pub critic_loss: f64,
    /// Last actor loss.
    pub actor_loss: f64,
    /// Last discriminator statistics.
    pub disc: crate::adversarial::DiscStats,
    /// Mean (de-normalised) `Q(s, a)` on the last batch.
    pub q_mean: f64,
    /// Mean discriminator reward on the last batch.
    pub reward_mean: f64,
    /// Current parameter-noise std.
    pub param_noise_std: f64,
    /// Pop-Art's running mean of the targets (0 without `normalize_returns`).
    #[serde(default)]
    pub popart_mean: f64,
    /// Pop-Art's running standard deviation of the targets (1 without `normalize_returns`).
    #[serde(default)]
    pub popart_std: f64,
    /// The actor's last behavioural-cloning error (`actor_bc_alpha`; 0 without it): the mean
    /// squared difference of its actions from the expert's on the drawn expert rows.
    #[serde(default)]
    pub bc_loss: f64,
}

/// Freshly initialised networks (from `cfg.seed`, with our own generator, so that every learner
/// thread or process starts from the same values).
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
    /// Initialises the three networks from `cfg.seed` for a task of `obs_dim` observation
    /// dimensions (their input is [`SamConfig::net_obs_dim`] wide).
    pub fn new(obs_dim: usize, space: &BoxSpace, cfg: &SamConfig, device: &B::Device) -> Self {
        let obs_dim = cfg.net_obs_dim(obs_dim);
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

    /// The paper's pieces: these networks, and the reward `cfg.reward_source` names (the
    /// discriminator around `disc`, with `cfg`'s reward kind and observation normalisation, or
    /// the environment's reward). `obs_dim` is the task's.
    pub fn into_parts(
        self,
        obs_dim: usize,
        act_dim: usize,
        cfg: &SamConfig,
    ) -> SamParts<DeterministicActor<B>, QNetwork<B>, StandardReward<B>> {
        let reward = match cfg.reward_source {
            RewardSource::Discriminator => StandardReward::Discriminator(Box::new(
                Discriminator::from_net(
                    self.disc,
                    cfg.net_obs_dim(obs_dim),
                    act_dim,
                    cfg.reward,
                    cfg.normalize_obs,
                )
                .with_absorbing_states(cfg.absorbing_states)
                .with_action_normalization(cfg.disc_normalize_actions),
            )),
            RewardSource::Environment => StandardReward::Environment,
        };
        SamParts {
            actor: self.actor,
            critic: self.critic,
            reward,
        }
    }

    /// The paper's pieces with a twin critic (`twin_critic`, TD3): this critic as the first
    /// head and a second one initialised from its own generator of `cfg.seed` (so that the
    /// other networks are the same as without it).
    pub fn into_twin_parts(
        self,
        obs_dim: usize,
        space: &BoxSpace,
        cfg: &SamConfig,
        device: &B::Device,
    ) -> SamParts<DeterministicActor<B>, TwinQ<B>, StandardReward<B>> {
        let mut rng = StdRng::seed_from_u64(cfg.seed ^ 0x7a1e_7a1e);
        let q2 = QNetwork::with_rng(
            cfg.net_obs_dim(obs_dim),
            space.dim(),
            &cfg.critic_hidden,
            Activation::LeakyRelu(cfg.leaky_slope),
            cfg.layer_norm,
            Init::HeNormal,
            device,
            &mut rng,
        );
        let parts = self.into_parts(obs_dim, space.dim(), cfg);
        SamParts {
            actor: parts.actor,
            critic: TwinQ {
                q1: parts.critic,
                q2,
            },
            reward: parts.reward,
        }
    }
}

/// The sampled sub-batch of one collector with its n-step windows.
struct SubBatch {
    batch: Batch,
    windows: NStepWindows,
    lasts: Batch,
    /// Target policy smoothing (`target_noise > 0`): standard normal draws for the target
    /// actions at the 1-step then the n-step bootstrap observations (`2 * size * act_dim`).
    target_noise: Vec<f32>,
    /// `actor_bc_alpha > 0`: the expert rows of the actor's behavioural-cloning term (raw
    /// observations, actions; `batch_size` rows), else empty.
    expert_obs: Vec<f32>,
    expert_act: Vec<f32>,
}

/// Critic targets of the stacked sub-batches (see [`SamLearner::td_targets`]).
struct Targets {
    /// 1-step targets `r_t + gamma * (1 - d) * Q'(s', mu'(s'))`.
    y1: Vec<f32>,
    /// n-step targets `sum_i gamma^i r_{t+i} + gamma^n (1 - d) * Q'(s_n, mu'(s_n))`.
    yn: Vec<f32>,
    /// The 1-step rewards (for statistics).
    r1: Vec<f32>,
}

/// The actor-critic half of a [`SamLearner`]: the networks, their target and acting copies,
/// their Adam states and Pop-Art's statistics.
pub(crate) struct ActorCritic<B: AutodiffBackend, A: SamActor<B>, C: SamCritic<B>> {
    pub(crate) actor: A,
    pub(crate) actor_target: A::InnerModule,
    pub(crate) acting: A::InnerModule,
    /// The slow average of the actor that is evaluated and saved (`policy_average > 0`).
    pub(crate) average: Option<A::InnerModule>,
    pub(crate) critic: C,
    pub(crate) critic_target: C::InnerModule,
    pub(crate) actor_opt: OptimizerAdaptor<Adam, A, B>,
    pub(crate) critic_opt: OptimizerAdaptor<Adam, C, B>,
    pub(crate) popart: PopArt,
}

/// SAM's learner (see the module docs), generic over its actor `A`, critic `C` and reward `R`
/// (the paper's by default).
pub struct SamLearner<
    B: AutodiffBackend,
    G: AllReduce,
    A: SamActor<B> = DeterministicActor<B>,
    C: SamCritic<B> = QNetwork<B>,
    R: RewardLearner<B> = StandardReward<B>,
> {
    pub(crate) cfg: SamConfig,
    nstep: NStep,
    pub(crate) group: G,
    device: B::Device,
    obs_dim: usize,
    act_dim: usize,
    /// The action box `(low, high)` (target policy smoothing clips to it).
    bounds: (Vec<f32>, Vec<f32>),
    pub(crate) ac: ActorCritic<B, A, C>,
    pub(crate) reward: R,
    pub(crate) obs_norm: ObsNormalizer,
    pub(crate) param_noise: AdaptiveParamNoise,
    expert: ExpertRows,
    pub(crate) train_steps: usize,
    /// The fraction of the interaction budget spent ([`SamLearner::set_progress`]).
    progress: f64,
    pub(crate) last: SamStats,
    /// Incremented by every reward update (the reward cache's validity stamp).
    reward_version: u64,
    /// Whether the reward updates run alongside the actor-critic updates (stored rewards on
    /// one learner; see [`SamLearner::train_step`]).
    overlap: bool,
}

fn huber<B: burn::tensor::backend::Backend>(x: Tensor<B, 2>) -> Tensor<B, 2> {
    let a = x.abs();
    let q = a.clone().clamp_max(1.0);
    q.clone().powi_scalar(2) * 0.5 + a - q
}

fn mean(v: &[f32]) -> f64 {
    v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len().max(1) as f64
}

impl<B: AutodiffBackend, G: AllReduce> SamLearner<B, G> {
    /// A learner with the paper's pieces around networks `nets` ([`SamNetworks::into_parts`]),
    /// averaging with `group`.
    ///
    /// # Errors
    /// As [`SamLearner::with_parts`].
    pub fn new(
        nets: SamNetworks<B>,
        obs_dim: usize,
        space: &BoxSpace,
        expert: Option<&Demonstrations>,
        cfg: SamConfig,
        group: G,
        device: &B::Device,
    ) -> Result<Self, AlgoError> {
        let parts = nets.into_parts(obs_dim, space.dim(), &cfg);
        Self::with_parts(parts, obs_dim, space, expert, cfg, group, device)
    }
}

impl<B, G, A, C, R> SamLearner<B, G, A, C, R>
where
    B: AutodiffBackend,
    G: AllReduce,
    A: SamActor<B>,
    C: SamCritic<B>,
    R: RewardLearner<B>,
{
    /// A learner made of `parts`, averaging with `group`, for a task of `obs_dim` observation
    /// dimensions (the parts' networks take [`SamConfig::net_obs_dim`] inputs). Every learner
    /// thread or process must start from the same parameters.
    ///
    /// # Errors
    /// [`AlgoError::Config`] for a bad config, or for a learned reward without demonstrations.
    pub fn with_parts(
        parts: SamParts<A, C, R>,
        obs_dim: usize,
        space: &BoxSpace,
        expert: Option<&Demonstrations>,
        cfg: SamConfig,
        group: G,
        device: &B::Device,
    ) -> Result<Self, AlgoError> {
        cfg.validate()?;
        // Every learner thread or process starts from rank 0's parameters.
        let mut parts = parts;
        parts.actor = crate::optim::broadcast_module(&group, parts.actor);
        parts.critic = crate::optim::broadcast_module(&group, parts.critic);
        parts.reward.broadcast(&group);
        let act_dim = space.dim();
        let (expert_obs, expert_act) = match (expert, parts.reward.is_learned()) {
            (Some(d), _) if cfg.absorbing_states => crate::absorbing::expert_rows(d),
            (Some(d), _) => d.flat_obs_actions(),
            (None, false) => (Vec::new(), Vec::new()),
            (None, true) => {
                return Err(AlgoError::Config {
                    field: "reward_source",
                    value: "a learned reward (the discriminator)".into(),
                    expected: "expert demonstrations (or a fixed reward: reward_source = Environment)",
                });
            }
        };
        if cfg.actor_bc_alpha > 0.0 && expert_obs.is_empty() {
            return Err(AlgoError::Config {
                field: "actor_bc_alpha",
                value: cfg.actor_bc_alpha.to_string(),
                expected: "demonstrations to clone (or 0: no behavioural-cloning term)",
            });
        }
        let net_obs_dim = cfg.net_obs_dim(obs_dim);
        let mut obs_norm = ObsNormalizer::with_absorbing(obs_dim, cfg.absorbing_states);
        if cfg.obs_stats_from_demos {
            // Fixed from the start: every process holds the same demonstrations.
            if expert_obs.is_empty() {
                return Err(AlgoError::Config {
                    field: "obs_stats_from_demos",
                    value: "true".into(),
                    expected: "demonstrations to take the statistics from (or false)",
                });
            }
            obs_norm.update(&expert_obs);
        }
        Ok(Self {
            nstep: NStep::new(cfg.nstep, cfg.gamma)?,
            obs_dim: net_obs_dim,
            act_dim,
            bounds: (space.low().to_vec(), space.high().to_vec()),
            ac: ActorCritic {
                actor_target: parts.actor.valid(),
                acting: parts.actor.valid(),
                average: (cfg.policy_average > 0.0).then(|| parts.actor.valid()),
                critic_target: parts.critic.valid(),
                actor: parts.actor,
                critic: parts.critic,
                actor_opt: adam(),
                critic_opt: adam(),
                popart: PopArt::default(),
            },
            reward: parts.reward,
            obs_norm,
            param_noise: AdaptiveParamNoise::new(cfg.param_noise_std, cfg.param_noise_std),
            expert: ExpertRows::new(expert_obs, expert_act, net_obs_dim, act_dim),
            train_steps: 0,
            progress: 0.0,
            last: SamStats::default(),
            reward_version: 1,
            overlap: !cfg.rescore_rewards && group.size() == 1,
            group,
            device: device.clone(),
            cfg,
        })
    }

    /// Sets the fraction of the interaction budget spent so far, which `lr_schedule` reads.
    /// The run loop sets it before every iteration's training steps from its interaction
    /// count, so it needs no checkpoint.
    pub fn set_progress(&mut self, progress: f64) {
        self.progress = progress;
    }

    /// The config.
    pub fn config(&self) -> &SamConfig {
        &self.cfg
    }

    /// The group it averages with.
    pub fn group(&self) -> &G {
        &self.group
    }

    /// Latest statistics.
    pub fn stats(&self) -> SamStats {
        let (popart_mean, popart_std) = if self.cfg.normalize_returns {
            self.ac.popart.mean_std()
        } else {
            (0.0, 1.0)
        };
        SamStats {
            param_noise_std: self.param_noise.std,
            popart_mean,
            popart_std,
            ..self.last
        }
    }

    /// The noise-free actor (acting copy) and the observation normaliser it expects.
    pub fn policy(&self) -> (&A::InnerModule, &ObsNormalizer) {
        (&self.ac.acting, &self.obs_norm)
    }

    /// The policy that is evaluated and saved: the slow average of the actor with
    /// `policy_average > 0`, the noise-free online actor (the acting copy) otherwise.
    pub fn evaluated_policy(&self) -> &A::InnerModule {
        self.ac.average.as_ref().unwrap_or(&self.ac.acting)
    }

    /// The online actor.
    pub fn actor(&self) -> &A {
        &self.ac.actor
    }

    /// The online critic.
    pub fn critic(&self) -> &C {
        &self.ac.critic
    }

    /// The reward piece.
    pub fn reward(&self) -> &R {
        &self.reward
    }

    /// The adaptive parameter noise collectors perturb the actor with.
    pub fn param_noise(&self) -> &AdaptiveParamNoise {
        &self.param_noise
    }

    /// The normaliser collectors apply before acting (`None` without `normalize_obs`).
    pub fn acting_norm(&self) -> Option<&ObsNormalizer> {
        self.cfg.normalize_obs.then_some(&self.obs_norm)
    }

    fn norm_obs(&self, obs: &[f32]) -> Vec<f32> {
        norm_obs(&self.cfg, &self.obs_norm, obs)
    }

    /// The noise-free action of the evaluated policy ([`SamLearner::evaluated_policy`]) at a
    /// task observation.
    pub fn act_eval(&self, obs: &[f32]) -> Vec<f32> {
        self.act_with(self.evaluated_policy(), obs)
    }

    /// The noise-free action of the online actor at a task observation (what
    /// [`SamLearner::act_eval`] gives without `policy_average`).
    pub fn act_online(&self, obs: &[f32]) -> Vec<f32> {
        self.act_with(&self.ac.acting, obs)
    }

    fn act_with(&self, policy: &A::InnerModule, obs: &[f32]) -> Vec<f32> {
        let o = if self.cfg.absorbing_states {
            self.norm_obs(&crate::absorbing::widen(obs, obs.len()))
        } else {
            self.norm_obs(obs)
        };
        values(policy.act(tensor2(&o, self.obs_dim, &self.device)))
    }

    /// One iteration's interaction: every collector makes its `rollout_steps` env steps, then
    /// the observations they acted on are merged into the shared normaliser in collector order.
    ///
    /// # Errors
    /// Env and buffer failures.
    pub fn collect(
        &mut self,
        collectors: &mut [Collector<B::InnerBackend, A::InnerModule>],
    ) -> Result<(), AlgoError> {
        let norm = self.cfg.normalize_obs.then_some(&self.obs_norm);
        let noise_scale = self.cfg.noise_schedule.factor(self.progress);
        for c in collectors.iter_mut() {
            c.noise_scale = noise_scale;
            c.rollout(&self.ac.acting, norm, &self.param_noise, &self.cfg)?;
        }
        if !self.cfg.rescore_rewards && self.reward.is_learned() {
            // The authors' timing: each new transition is scored now, by the discriminator of
            // its collection, and keeps that reward.
            self.store_fresh_rewards(collectors)?;
        }
        let new_obs: Vec<Vec<f32>> = collectors.iter_mut().map(|c| c.take_new_obs()).collect();
        if self.cfg.running_obs_stats() {
            for rows in gather_parts(&self.group, &new_obs) {
                self.obs_norm.stats.update(&rows);
            }
        }
        Ok(())
    }

    /// Scores the transitions the collectors' rollouts just stored, in one forward over all of
    /// them, and stores the rewards (`rescore_rewards = false`).
    fn store_fresh_rewards(
        &self,
        collectors: &mut [Collector<B::InnerBackend, A::InnerModule>],
    ) -> Result<(), AlgoError> {
        let fresh: Vec<Vec<usize>> = collectors
            .iter_mut()
            .map(|c| {
                c.ensure_reward_cache();
                c.take_fresh()
            })
            .collect();
        let scorer = self.reward.scorer();
        score_slots(
            &scorer,
            collectors,
            &fresh,
            (STORED_REWARD, self.cfg.reward_scale),
            &self.device,
        )
    }

    /// Starts every collector's first episode.
    ///
    /// # Errors
    /// Env failures.
    pub fn start(
        &self,
        collectors: &mut [Collector<B::InnerBackend, A::InnerModule>],
    ) -> Result<(), AlgoError> {
        for c in collectors {
            c.start(&self.ac.acting, &self.param_noise, &self.cfg)?;
        }
        Ok(())
    }

    /// Behavioural cloning of the actor onto the expert actions (`bc_epochs` epochs of
    /// minibatch Adam on the squared error, batch 128), after the observation statistics absorb
    /// the expert observations. The actor's target, acting and average copies are reset to the
    /// result.
    /// Returns each epoch's mean loss.
    ///
    /// # Errors
    /// [`AlgoError::Config`] without demonstrations; [`AlgoError::NonFinite`] on divergence.
    pub fn behavioural_cloning(&mut self, epochs: usize) -> Result<Vec<f64>, AlgoError> {
        // With `obs_stats_from_demos` the statistics already are the demonstrations'.
        let norm = self.cfg.running_obs_stats().then_some(&mut self.obs_norm);
        if !crate::bc::prepare_pretraining(
            epochs,
            &self.expert.obs,
            &self.expert.act,
            norm,
            &self.group,
        )? {
            return Ok(Vec::new());
        }
        let obs = self.norm_obs(&self.expert.obs.clone());
        let (actor, losses) = crate::bc::behavioural_cloning(
            self.ac.actor.clone(),
            &obs,
            &self.expert.act,
            (self.obs_dim, self.act_dim),
            epochs,
            self.cfg.bc_lr,
            128,
            self.cfg.seed,
            &self.group,
            &self.device,
        )?;
        self.ac.actor = actor;
        self.ac.acting = self.ac.actor.valid();
        self.ac.actor_target = self.ac.actor.valid();
        if self.ac.average.is_some() {
            self.ac.average = Some(self.ac.actor.valid());
        }
        Ok(losses)
    }

    /// One training step (seed figure 3): `d_steps` discriminator updates, then `g_steps`
    /// actor-critic updates (each followed by the target updates), and parameter-noise
    /// adaptation every `param_noise_adapt_every` steps.
    ///
    /// # Errors
    /// [`AlgoError::Data`] when a buffer is empty, [`AlgoError::NonFinite`] on divergence.
    pub fn train_step(
        &mut self,
        collectors: &mut [Collector<B::InnerBackend, A::InnerModule>],
    ) -> Result<(), AlgoError> {
        let learned = self.reward.is_learned();
        // With rewards stored at collection the actor-critic updates read no discriminator
        // but one for rows stored outside rollouts (rarely any): the one before this step's
        // reward updates. Re-scoring reads the one after them.
        let before = (!self.cfg.rescore_rewards).then(|| self.reward.scorer());
        // The reward updates' batches, from each collector's discriminator generator.
        let mut drawn = Vec::new();
        if learned {
            for window in reward_update_windows(&self.cfg) {
                drawn.push(self.draw_disc_batches(collectors, window)?);
            }
        }
        let mut rngs: Vec<ChaCha12Rng> = collectors
            .iter_mut()
            .map(|c| std::mem::replace(&mut c.disc_rng, ChaCha12Rng::seed_from_u64(0)))
            .collect();
        let training = self.cfg.disc_training();
        let steps = self.train_steps;
        self.reward_version += drawn.len() as u64;
        let overlap = self.overlap;
        let (reward, group, device) = (&mut self.reward, &self.group, &self.device);
        let mut step = AcStep {
            ac: &mut self.ac,
            cfg: &self.cfg,
            nstep: self.nstep,
            group,
            device,
            obs_norm: &self.obs_norm,
            obs_dim: self.obs_dim,
            act_dim: self.act_dim,
            bounds: &self.bounds,
            expert: &self.expert,
            train_steps: steps,
            lr_factor: self.cfg.lr_schedule.factor(self.progress),
            reward_version: self.reward_version,
            last: &mut self.last,
        };
        let disc = if let Some(scorer) = before.as_ref().filter(|_| overlap) {
            // Nothing of the actor-critic updates depends on the reward updates: on one
            // learner (no collective calls to keep in order) they run at the same time, the
            // discriminator's as a task the update pool's idle thread takes.
            let device = device.clone();
            let mut disc = None;
            let ac = rayon::in_place_scope(|s| {
                s.spawn(|_| {
                    disc = Some(train_reward(
                        reward, &drawn, &mut rngs, &training, &Single, steps, &device,
                    ));
                });
                step.updates(scorer, collectors)
            });
            ac?;
            disc
        } else {
            let disc = learned
                .then(|| train_reward(reward, &drawn, &mut rngs, &training, group, steps, device));
            let after;
            let scorer = match &before {
                Some(s) => s,
                None => {
                    after = reward.scorer();
                    &after
                }
            };
            step.updates(scorer, collectors)?;
            disc
        };
        for (c, r) in collectors.iter_mut().zip(rngs) {
            c.disc_rng = r;
        }
        if let Some(d) = disc {
            self.last.disc = d?;
        }
        self.train_steps += 1;
        if self.cfg.param_noise_std > 0.0
            && self
                .train_steps
                .is_multiple_of(self.cfg.param_noise_adapt_every)
        {
            self.adapt_param_noise(collectors)?;
        }
        Ok(())
    }

    /// One reward update's batches: each collector's uniform policy batch from its replay (its
    /// `window` newest transitions; 0: all of them) and as many uniformly drawn expert rows,
    /// from its discriminator generator.
    fn draw_disc_batches(
        &self,
        collectors: &mut [Collector<B::InnerBackend, A::InnerModule>],
        window: usize,
    ) -> Result<Vec<DiscBatch>, AlgoError> {
        let n = self.cfg.batch_size;
        collectors
            .iter_mut()
            .map(|c| {
                let replay = c.replay.buffer();
                let rows = replay.sample_recent_indices(n, window, &mut c.disc_rng)?;
                let batch = replay.gather(&rows, None)?;
                let (expert_obs, expert_act) = self.expert.sample(n, &mut c.disc_rng);
                Ok(DiscBatch {
                    batch,
                    expert_obs,
                    expert_act,
                })
            })
            .collect()
    }

    /// Adaptive parameter noise (Plappert et al. 2018): each collector measures the action
    /// distance of a fresh perturbation on a batch of its replay; the std adapts to the mean.
    fn adapt_param_noise(
        &mut self,
        collectors: &mut [Collector<B::InnerBackend, A::InnerModule>],
    ) -> Result<(), AlgoError> {
        let mut distances = Vec::with_capacity(collectors.len());
        for c in collectors.iter_mut() {
            let batch = c
                .replay
                .buffer()
                .sample(self.cfg.batch_size, None, &mut c.rng)?;
            let o =
                tensor2::<B::InnerBackend>(&self.norm_obs(&batch.obs), self.obs_dim, &self.device);
            let probe = self.ac.acting.perturbed(self.param_noise.std, &mut c.rng);
            let a = values(self.ac.acting.act(o.clone()));
            let b = values(probe.act(o));
            distances.push(vec![AdaptiveParamNoise::distance(&a, &b) as f32]);
        }
        let all = gather_parts(&self.group, &distances);
        let sum = all.iter().fold(0.0f32, |s, d| s + d[0]);
        self.param_noise
            .adapt(f64::from(sum / all.len().max(1) as f32));
        Ok(())
    }
}

/// The policy-row window of each reward update of one training step, in order (0: the whole
/// replay): `d_steps` updates on `disc_policy_window` (`Replace`), or each of them preceded by
/// one on the window (`Extra`, the authors' `--window`).
fn reward_update_windows(cfg: &SamConfig) -> Vec<usize> {
    let window = cfg.disc_policy_window;
    match cfg.disc_window_rows {
        DiscWindowRows::Replace => vec![window; cfg.d_steps],
        DiscWindowRows::Extra if window > 0 => [window, 0].repeat(cfg.d_steps),
        DiscWindowRows::Extra => vec![0; cfg.d_steps],
    }
}

/// `obs` normalised with `norm` when `cfg.normalize_obs`, else as they are.
fn norm_obs(cfg: &SamConfig, norm: &ObsNormalizer, obs: &[f32]) -> Vec<f32> {
    if cfg.normalize_obs {
        norm.normalized(obs)
    } else {
        obs.to_vec()
    }
}

/// One collector's rows of a reward update.
struct DiscBatch {
    batch: Batch,
    expert_obs: Vec<f32>,
    expert_act: Vec<f32>,
}

/// The reward updates of one training step (seed figure 3: the discriminator's), one per
/// element of `drawn`, each one shared step on all collectors' parts; `rngs[k]` is collector
/// `k`'s discriminator generator. Returns the last update's statistics.
fn train_reward<B: AutodiffBackend, R: RewardLearner<B>, G: AllReduce + ?Sized>(
    reward: &mut R,
    drawn: &[Vec<DiscBatch>],
    rngs: &mut [ChaCha12Rng],
    training: &DiscTraining,
    group: &G,
    update_index: usize,
    device: &B::Device,
) -> Result<crate::adversarial::DiscStats, AlgoError> {
    let mut stats = crate::adversarial::DiscStats::default();
    for batches in drawn {
        let mut parts: Vec<DiscPart<'_, _>> = batches
            .iter()
            .zip(rngs.iter_mut())
            .map(|(b, rng)| DiscPart {
                policy_obs: &b.batch.obs,
                policy_act: &b.batch.actions,
                expert_obs: &b.expert_obs,
                expert_act: &b.expert_act,
                rng,
            })
            .collect();
        stats = reward.train(&mut parts, training, group, update_index, device)?;
    }
    Ok(stats)
}

/// What one actor-critic update borrows: the actor-critic half mutably and the rest of the
/// learner's state shared, so that the discriminator (which it does not borrow) can train at
/// the same time ([`SamLearner::train_step`]).
struct AcStep<'a, B: AutodiffBackend, G, A: SamActor<B>, C: SamCritic<B>> {
    ac: &'a mut ActorCritic<B, A, C>,
    cfg: &'a SamConfig,
    nstep: NStep,
    group: &'a G,
    device: &'a B::Device,
    obs_norm: &'a ObsNormalizer,
    obs_dim: usize,
    act_dim: usize,
    bounds: &'a (Vec<f32>, Vec<f32>),
    /// The demonstrations' rows (`actor_bc_alpha`'s term draws from them).
    expert: &'a ExpertRows,
    train_steps: usize,
    /// The learning-rate schedule's factor for this training step (`lr_schedule`).
    lr_factor: f64,
    reward_version: u64,
    last: &'a mut SamStats,
}

impl<B, G, A, C> AcStep<'_, B, G, A, C>
where
    B: AutodiffBackend,
    G: AllReduce,
    A: SamActor<B>,
    C: SamCritic<B>,
{
    fn norm_obs(&self, obs: &[f32]) -> Vec<f32> {
        norm_obs(self.cfg, self.obs_norm, obs)
    }

    /// The `g_steps` actor-critic updates of a training step, the actor's every
    /// `actor_delay`-th once `actor_warmup` updates have passed.
    fn updates<S: RewardModel<B::InnerBackend> + Sync>(
        &mut self,
        scorer: &S,
        collectors: &mut [Collector<B::InnerBackend, A::InnerModule>],
    ) -> Result<(), AlgoError> {
        let (g_steps, delay) = (self.cfg.g_steps, self.cfg.actor_delay);
        for g in 0..g_steps {
            let index = self.train_steps * g_steps + g;
            let due = index.is_multiple_of(delay);
            self.ac_update(scorer, collectors, due, index >= self.cfg.actor_warmup)?;
        }
        Ok(())
    }

    /// One actor-critic update, the steps of the paper's figure 3 on the stacked sub-batches;
    /// `actor_due`: whether the target networks update too (every `actor_delay`-th update;
    /// always in the paper), and with `actor_on` (after `actor_warmup`) the actor.
    fn ac_update<S: RewardModel<B::InnerBackend> + Sync>(
        &mut self,
        scorer: &S,
        collectors: &mut [Collector<B::InnerBackend, A::InnerModule>],
        actor_due: bool,
        actor_on: bool,
    ) -> Result<(), AlgoError> {
        // Each collector samples its batch (prioritised, with importance weights) and the
        // n-step windows that start at its rows.
        let subs = self.sample_windows(collectors)?;
        let rows = self.stack_rows(&subs);
        // The actor's gradient `-grad mean Q(s, mu(s))` needs only the observations and the
        // critic as it stands before this update (in return units, so Pop-Art's rescaling of
        // the critic's output layer does not change it), as in the original code, which
        // computes both gradients before applying either: it runs on the update pool's second
        // thread (`update_threads`) while the rest of the update computes the critic's.
        let actor_job = ActorGradient {
            actor: self.ac.actor.clone(),
            critic: C::from_inner(self.ac.critic.valid()),
            q_scale: if self.cfg.normalize_returns {
                self.ac.popart.mean_std().1 as f32
            } else {
                1.0
            },
            device: self.device.clone(),
            // Stacked and normalised only for an update that moves the actor.
            bc: (actor_due && actor_on)
                .then(|| self.bc_rows(&subs))
                .flatten(),
        };
        let obs_dim = self.obs_dim;
        // DAC: absorbing states do not enter the actor's loss (nothing to choose there).
        let actor_obs: std::borrow::Cow<'_, [f32]> = if self.cfg.absorbing_states {
            rows.obs
                .chunks_exact(obs_dim)
                .filter(|r| !is_absorbing(r))
                .flatten()
                .copied()
                .collect::<Vec<f32>>()
                .into()
        } else {
            rows.obs.as_slice().into()
        };
        let actor_step = actor_due && actor_on && !actor_obs.is_empty();
        let mut actor_grads = None;
        let critic = rayon::in_place_scope(|s| {
            if actor_step {
                let obs = &actor_obs;
                s.spawn(|_| actor_grads = Some(actor_job.run(obs, obs_dim)));
            }
            self.critic_gradient(scorer, collectors, &subs, &rows)
        });
        let (critic, r1) = critic?;
        // Critic: weighted Huber loss on both targets plus weight decay; new priorities.
        if !critic.loss.is_finite() {
            return Err(AlgoError::NonFinite {
                what: "critic loss",
                value: critic.loss,
                update: self.train_steps,
            });
        }
        self.last.q_mean = mean(&self.popart_values(critic.pred));
        self.last.critic_loss = critic.loss;
        self.last.reward_mean = mean(&r1);
        self.ac.critic = apply_flat_averaged(
            &mut self.ac.critic_opt,
            self.cfg.critic_lr * self.lr_factor,
            self.ac.critic.clone(),
            critic.grads,
            self.cfg.clip_norm,
            self.group,
            self.device,
        );
        self.update_priorities(collectors, &subs, &(critic.td_err_1, critic.td_err_n))?;
        let Some(actor_grads) = actor_grads else {
            // A delayed update (`actor_delay`, TD3) or one within `actor_warmup`: the critic
            // only; a due update whose rows are all absorbing, or within the warm-up, still
            // moves the targets (as DAC).
            if actor_due {
                self.update_targets();
            }
            return Ok(());
        };
        // Actor: ascend Q(s, mu(s)) (with `actor_bc_alpha`, stay near the expert's actions).
        self.last.actor_loss = actor_grads.1;
        self.last.bc_loss = actor_grads.2;
        self.ac.actor = apply_flat_averaged(
            &mut self.ac.actor_opt,
            self.cfg.actor_lr * self.lr_factor,
            self.ac.actor.clone(),
            actor_grads.0,
            self.cfg.clip_norm,
            self.group,
            self.device,
        );
        // Polyak averaging of the targets and of the evaluated average; the acting copy
        // follows the actor.
        self.update_targets();
        self.update_average();
        Ok(())
    }

    /// The critic's side of an actor-critic update: rewards, bootstrap values, targets, Pop-Art
    /// and the critic's gradient. Returns the gradient and the 1-step rewards.
    fn critic_gradient<S: RewardModel<B::InnerBackend> + Sync>(
        &mut self,
        scorer: &S,
        collectors: &mut [Collector<B::InnerBackend, A::InnerModule>],
        subs: &[SubBatch],
        rows: &StackedRows,
    ) -> Result<(CriticGrads, Vec<f32>), AlgoError> {
        // The current discriminator re-scores every member of every window, in one forward
        // over all sub-batches (`rescore_rewards`; otherwise the rewards stored at collection
        // are read, and only rows stored outside rollouts are scored, once). Concurrently, the
        // target networks' values at the bootstrap observations.
        let version = if self.cfg.rescore_rewards {
            self.reward_version
        } else {
            STORED_REWARD
        };
        let (scale, device) = (self.cfg.reward_scale, self.device);
        let targets_nets = TargetNets {
            actor: &self.ac.actor_target,
            critic: &self.ac.critic_target,
            obs_norm: self.cfg.normalize_obs.then_some(self.obs_norm),
            popart: self.cfg.normalize_returns.then_some(&self.ac.popart),
            obs_dim: self.obs_dim,
            smoothing: (self.cfg.target_noise > 0.0).then_some(TargetSmoothing {
                std: self.cfg.target_noise as f32,
                clip: self.cfg.target_noise_clip as f32,
                bounds: self.bounds,
            }),
        };
        let (rewards, q) = rayon::join(
            || Self::rescore(scorer, version, scale, collectors, subs, device),
            || targets_nets.bootstrap_values::<B::InnerBackend>(subs, device),
        );
        let rewards = rewards?;
        let q = if self.cfg.absorbing_states {
            absorbing_bootstrap(
                scorer,
                subs,
                q,
                self.cfg,
                (self.obs_dim, self.act_dim),
                device,
            )?
        } else {
            q
        };
        // 1-step and n-step TD targets.
        let targets = self.td_targets(subs, &rewards, &q);
        // Pop-Art: update the return statistics, rescale the critic's output layer, normalise.
        let (t1, tn) = self.popart_targets(subs, &targets);
        // The critic's gradient through the (rescaled) critic.
        let loss = CriticLoss {
            td1_weight: self.cfg.td1_weight,
            tdn_weight: self.cfg.tdn_weight,
            weight_decay: self.cfg.critic_weight_decay,
        };
        let grads = critic_gradients(
            self.ac.critic.clone(),
            rows,
            (self.obs_dim, self.act_dim),
            &t1,
            &tn,
            loss,
            self.device,
        );
        Ok((grads, targets.r1))
    }

    /// `actor_bc_alpha > 0`: the sub-batches' expert rows for the actor's behavioural-cloning
    /// term, stacked, absorbing rows left out, observations normalised as the actor's inputs.
    fn bc_rows(&self, subs: &[SubBatch]) -> Option<BcRows> {
        if self.cfg.actor_bc_alpha <= 0.0 {
            return None;
        }
        let (mut obs, mut act) = (Vec::new(), Vec::new());
        for s in subs {
            let rows = s.expert_obs.chunks_exact(self.obs_dim);
            for (o, a) in rows.zip(s.expert_act.chunks_exact(self.act_dim)) {
                if !(self.cfg.absorbing_states && is_absorbing(o)) {
                    obs.extend_from_slice(o);
                    act.extend_from_slice(a);
                }
            }
        }
        (!act.is_empty()).then(|| BcRows {
            obs: self.norm_obs(&obs),
            act,
            act_dim: self.act_dim,
            alpha: self.cfg.actor_bc_alpha,
        })
    }

    fn sample_windows(
        &self,
        collectors: &mut [Collector<B::InnerBackend, A::InnerModule>],
    ) -> Result<Vec<SubBatch>, AlgoError> {
        let n = self.cfg.batch_size;
        let mut subs = Vec::with_capacity(collectors.len());
        for c in collectors.iter_mut() {
            let batch = if self.cfg.prioritized_replay {
                c.replay.sample(n, self.cfg.per_beta, None, &mut c.rng)?
            } else {
                c.replay.buffer().sample(n, None, &mut c.rng)?
            };
            let buf = c.replay.buffer();
            let windows = buf.nstep_windows(&batch.indices, self.nstep)?;
            let lasts = buf.gather(&windows.last, None)?;
            let target_noise = if self.cfg.target_noise > 0.0 {
                (0..2 * batch.size * self.act_dim)
                    .map(|_| c.rng.sample::<f32, _>(rand_distr::StandardNormal))
                    .collect()
            } else {
                Vec::new()
            };
            let (expert_obs, expert_act) = if self.cfg.actor_bc_alpha > 0.0 {
                self.expert.sample(n, &mut c.rng)
            } else {
                (Vec::new(), Vec::new())
            };
            subs.push(SubBatch {
                batch,
                windows,
                lasts,
                target_noise,
                expert_obs,
                expert_act,
            });
        }
        Ok(subs)
    }

    /// Rewards (times `reward_scale`) of every window member, sub-batch after sub-batch.
    ///
    /// The reward only changes in its own update, so a transition's reward is scored once per
    /// reward version: members scored since the last reward update (by an earlier actor-critic
    /// update of this training step, or by an overlapping window) are read from their
    /// collector's cache; the rest of all sub-batches are scored in one forward (original
    /// code: rewards are recomputed at sample time). With rewards stored at collection
    /// (`version == STORED_REWARD`) nothing is left to score but rows stored outside
    /// rollouts, and usually nothing is.
    fn rescore<S: RewardModel<B::InnerBackend> + Sync>(
        scorer: &S,
        version: u64,
        scale: f32,
        collectors: &mut [Collector<B::InnerBackend, A::InnerModule>],
        subs: &[SubBatch],
        device: &B::Device,
    ) -> Result<Vec<f32>, AlgoError> {
        let mut needed = Vec::with_capacity(collectors.len());
        for (c, s) in collectors.iter_mut().zip(subs) {
            c.ensure_reward_cache();
            let mut need = Vec::new();
            for &i in &s.windows.members {
                if c.reward_stamp[i] != version {
                    // Stamped now, so a member twice in the windows is scored once.
                    c.reward_stamp[i] = version;
                    need.push(i);
                }
            }
            needed.push(need);
        }
        if needed.iter().any(|n| !n.is_empty()) {
            score_slots(scorer, collectors, &needed, (version, scale), device)?;
        }
        let mut out = Vec::with_capacity(subs.iter().map(|s| s.windows.members.len()).sum());
        for (c, s) in collectors.iter().zip(subs) {
            out.extend(s.windows.members.iter().map(|&i| c.reward_cache[i]));
        }
        Ok(out)
    }

    fn td_targets(&self, subs: &[SubBatch], rewards: &[f32], q: &[f32]) -> Targets {
        let cfg = &self.cfg;
        let cut = |truncated: bool| cfg.truncation_as_terminal && truncated;
        let rows: usize = subs.iter().map(|s| s.batch.size).sum();
        let (q1, qn) = q.split_at(rows);
        let (mut y1, mut yn, mut r1) = (
            Vec::with_capacity(rows),
            Vec::with_capacity(rows),
            Vec::with_capacity(rows),
        );
        let mut at = 0;
        for s in subs {
            let m = s.windows.members.len();
            let r_members = &rewards[at..at + m];
            at += m;
            let rn = s.windows.discounted_sums(r_members);
            let base = y1.len();
            for i in 0..s.batch.size {
                let r = r_members[s.windows.offsets[i]];
                let cont1 = if s.batch.terminated[i] || cut(s.batch.truncated[i]) {
                    0.0
                } else {
                    1.0
                };
                let nstep_discount = if cut(s.lasts.truncated[i]) {
                    0.0
                } else {
                    s.windows.discounts[i]
                };
                r1.push(r);
                y1.push(r + cfg.gamma * cont1 * q1[base + i]);
                yn.push(rn[i] + nstep_discount * qn[base + i]);
            }
        }
        Targets { y1, yn, r1 }
    }

    /// With `normalize_returns`: merges each sub-batch's targets into the return statistics (in
    /// collector order), rescales the critic and its target when they moved (`popart`), and
    /// returns the normalised targets.
    fn popart_targets(&mut self, subs: &[SubBatch], t: &Targets) -> (Vec<f32>, Vec<f32>) {
        if !self.cfg.normalize_returns {
            return (t.y1.clone(), t.yn.clone());
        }
        let mut parts = Vec::with_capacity(subs.len());
        let mut at = 0;
        for s in subs {
            let k = s.batch.size;
            parts.push([&t.y1[at..at + k], &t.yn[at..at + k]].concat());
            at += k;
        }
        let old = self.ac.popart.mean_std();
        for rows in gather_parts(self.group, &parts) {
            self.ac.popart.stats.update(&rows);
        }
        let new = self.ac.popart.mean_std();
        if self.cfg.popart && old != new {
            self.ac.critic = self.ac.critic.clone().rescale_output(old, new);
            self.ac.critic_target = self.ac.critic_target.clone().rescale_output(old, new);
        }
        (
            self.ac.popart.normalize(&t.y1),
            self.ac.popart.normalize(&t.yn),
        )
    }

    /// The stacked (normalised) observations, actions and importance weights of all sub-batches.
    fn stack_rows(&self, subs: &[SubBatch]) -> StackedRows {
        let obs: Vec<f32> = subs
            .iter()
            .flat_map(|s| s.batch.obs.iter().copied())
            .collect();
        StackedRows {
            obs: self.norm_obs(&obs),
            act: subs
                .iter()
                .flat_map(|s| s.batch.actions.iter().copied())
                .collect(),
            weights: subs
                .iter()
                .flat_map(|s| s.batch.weights.iter().copied())
                .collect(),
        }
    }

    /// Prioritised replay: each collector's rows get `|td_err_1 + td_err_n| + eps`.
    fn update_priorities(
        &self,
        collectors: &mut [Collector<B::InnerBackend, A::InnerModule>],
        subs: &[SubBatch],
        (td_err_1, td_err_n): &(Vec<f32>, Vec<f32>),
    ) -> Result<(), AlgoError> {
        if !self.cfg.prioritized_replay {
            return Ok(());
        }
        let mut at = 0;
        for (c, s) in collectors.iter_mut().zip(subs) {
            let k = s.batch.size;
            let pr: Vec<f64> = td_err_1[at..at + k]
                .iter()
                .zip(&td_err_n[at..at + k])
                .map(|(x, y)| f64::from((x + y).abs()) + self.cfg.per_eps)
                .collect();
            c.replay.update_priorities(&s.batch.indices, &pr)?;
            at += k;
        }
        Ok(())
    }

    fn update_targets(&mut self) {
        let tau = self.cfg.tau;
        self.ac.actor_target =
            polyak_update::<B, A>(self.ac.actor_target.clone(), &self.ac.actor, tau);
        self.ac.critic_target =
            polyak_update::<B, C>(self.ac.critic_target.clone(), &self.ac.critic, tau);
        self.ac.acting = self.ac.actor.valid();
    }

    /// Moves the slow average of the actor (`policy_average > 0`) towards the actor just
    /// updated.
    fn update_average(&mut self) {
        if let Some(avg) = self.ac.average.take() {
            self.ac.average = Some(polyak_update::<B, A>(
                avg,
                &self.ac.actor,
                self.cfg.policy_average,
            ));
        }
    }

    /// Critic outputs in return units.
    fn popart_values(&self, v: Vec<f32>) -> Vec<f32> {
        if self.cfg.normalize_returns {
            self.ac.popart.denormalize(&v)
        } else {
            v
        }
    }
}

/// Scores replay slots `slots[k]` of each collector `k` in one forward and caches the rewards
/// (times `scale`) with `stamp`.
fn score_slots<Bi: burn::tensor::backend::Backend, P, S: RewardModel<Bi> + Sync>(
    scorer: &S,
    collectors: &mut [Collector<Bi, P>],
    slots: &[Vec<usize>],
    (stamp, scale): (u64, f32),
    device: &Bi::Device,
) -> Result<(), AlgoError> {
    let (mut obs, mut act, mut next_obs, mut env_reward) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (c, slots) in collectors.iter().zip(slots) {
        if !slots.is_empty() {
            let rows = c.replay.buffer().gather(slots, None)?;
            obs.extend_from_slice(&rows.obs);
            act.extend_from_slice(&rows.actions);
            next_obs.extend_from_slice(&rows.next_obs);
            env_reward.extend_from_slice(&rows.rewards);
        }
    }
    let scored = score_rows(scorer, (&obs, &act, &next_obs), &env_reward, device)?;
    let mut at = 0;
    for (c, slots) in collectors.iter_mut().zip(slots) {
        for &i in slots {
            c.reward_cache[i] = scored[at] * scale;
            c.reward_stamp[i] = stamp;
            at += 1;
        }
    }
    Ok(())
}

/// DAC's absorbing state `s_a` loops on itself with the reward `r_a = r(s_a, 0)` (times
/// `reward_scale`), so its value is `r_a / (1 - gamma)` exactly: the bootstrap values `q` (1-step
/// rows then n-step rows, as [`TargetNets::bootstrap_values`] returns them) at `s_a` are
/// replaced with it, `r_a` from the current reward. (DAC learns that value by bootstrapping
/// `Q(s_a)` from itself through the target network, which takes about `1 / (1 - gamma)` of the
/// target's time constants, `1 / tau` updates each: 100 000 updates with SAM's `tau = 0.001`.)
fn absorbing_bootstrap<Bi: burn::tensor::backend::Backend, S: RewardModel<Bi> + Sync>(
    scorer: &S,
    subs: &[SubBatch],
    mut q: Vec<f32>,
    cfg: &SamConfig,
    (obs_dim, act_dim): (usize, usize),
    device: &Bi::Device,
) -> Result<Vec<f32>, AlgoError> {
    let boots = subs
        .iter()
        .flat_map(|s| s.batch.next_obs.chunks_exact(obs_dim))
        .chain(
            subs.iter()
                .flat_map(|s| s.lasts.next_obs.chunks_exact(obs_dim)),
        );
    let hits: Vec<usize> = boots
        .enumerate()
        .filter(|(_, row)| is_absorbing(row))
        .map(|(i, _)| i)
        .collect();
    if hits.is_empty() {
        return Ok(q);
    }
    let r_a = crate::adversarial::absorbing_reward(scorer, obs_dim - 1, act_dim, device)?;
    let value = r_a * cfg.reward_scale / (1.0 - cfg.gamma);
    for i in hits {
        q[i] = value;
    }
    Ok(q)
}

/// What the bootstrap values need: the target networks and the statistics they see.
struct TargetNets<'a, P, Q> {
    actor: &'a P,
    critic: &'a Q,
    obs_norm: Option<&'a ObsNormalizer>,
    popart: Option<&'a PopArt>,
    obs_dim: usize,
    smoothing: Option<TargetSmoothing<'a>>,
}

/// TD3's target policy smoothing: the target action is `mu'(s) + clip(std * h * z, -clip * h,
/// clip * h)` clipped to the box, `z` standard normal, `h` each dimension's half-range (so that
/// `std` and `clip` are fractions of the action range, 0.2 and 0.5 in TD3 with unit boxes).
struct TargetSmoothing<'a> {
    std: f32,
    clip: f32,
    bounds: &'a (Vec<f32>, Vec<f32>),
}

impl TargetSmoothing<'_> {
    /// Adds the clipped noise `z` (row-major, like `actions`) and clips to the box.
    fn apply(&self, actions: &mut [f32], z: &[f32]) {
        let (low, high) = self.bounds;
        let d = low.len().max(1);
        for (i, (a, z)) in actions.iter_mut().zip(z).enumerate() {
            let (lo, hi) = (low[i % d], high[i % d]);
            let h = 0.5 * (hi - lo);
            let eps = (self.std * h * z).clamp(-self.clip * h, self.clip * h);
            *a = (*a + eps).clamp(lo, hi);
        }
    }
}

impl<P, Q> TargetNets<'_, P, Q> {
    /// `Q'(s', mu'(s'))` in return units at the bootstrap observations of both targets, 1-step
    /// rows (every sub-batch's `next_obs`) then n-step rows (each window's last `next_obs`), in
    /// one forward.
    fn bootstrap_values<B: burn::tensor::backend::Backend>(
        &self,
        subs: &[SubBatch],
        device: &B::Device,
    ) -> Vec<f32>
    where
        P: Policy<B>,
        Q: Critic<B>,
    {
        let mut boot = Vec::new();
        for s in subs {
            boot.extend_from_slice(&s.batch.next_obs);
        }
        for s in subs {
            boot.extend_from_slice(&s.lasts.next_obs);
        }
        if let Some(n) = self.obs_norm {
            n.normalize(&mut boot);
        }
        let o = tensor2::<B>(&boot, self.obs_dim, device);
        let a = self.actor.act(o.clone());
        let a = match &self.smoothing {
            None => a,
            Some(smoothing) => {
                let dims = a.dims();
                let mut acts = values(a);
                let mut z = Vec::with_capacity(acts.len());
                let half = |s: &SubBatch| s.target_noise.len() / 2;
                z.extend(
                    subs.iter()
                        .flat_map(|s| s.target_noise[..half(s)].iter().copied()),
                );
                z.extend(
                    subs.iter()
                        .flat_map(|s| s.target_noise[half(s)..].iter().copied()),
                );
                smoothing.apply(&mut acts, &z);
                Tensor::from_data(TensorData::new(acts, dims), device)
            }
        };
        let q = values(self.critic.q_value(o, a));
        match self.popart {
            Some(p) => p.denormalize(&q),
            None => q,
        }
    }
}

/// The rows of one actor-critic update, all sub-batches stacked.
struct StackedRows {
    obs: Vec<f32>,
    act: Vec<f32>,
    weights: Vec<f32>,
}

/// The critic loss's weights.
#[derive(Clone, Copy)]
struct CriticLoss {
    td1_weight: f64,
    tdn_weight: f64,
    weight_decay: f64,
}

/// The critic's gradient with what the update reports and the priorities need.
struct CriticGrads {
    grads: FlatGrads,
    loss: f64,
    /// Critic outputs before the update (normalised units).
    pred: Vec<f32>,
    td_err_1: Vec<f32>,
    td_err_n: Vec<f32>,
}

/// DDPG's actor gradient, to be taken on another thread: the actor, a constant copy of the
/// critic (only the actor's parameters get gradients) and the factor that turns the critic's
/// (Pop-Art-normalised) output into return units.
struct ActorGradient<B: AutodiffBackend, A, C> {
    actor: A,
    critic: C,
    q_scale: f32,
    device: B::Device,
    /// `actor_bc_alpha`'s behavioural-cloning term, when on.
    bc: Option<BcRows>,
}

/// The expert rows of the actor's behavioural-cloning term (`actor_bc_alpha`): normalised
/// observations, actions.
struct BcRows {
    obs: Vec<f32>,
    act: Vec<f32>,
    act_dim: usize,
    alpha: f64,
}

impl<B: AutodiffBackend, A: AutodiffModule<B> + Policy<B>, C: Critic<B>> ActorGradient<B, A, C> {
    /// The gradient of `-mean Q(s, mu(s))` (in return units) at the normalised observations
    /// `obs`, flattened, the loss and 0; with a behavioural-cloning term (TD3+BC's form), of
    /// `-lambda * mean Q(s, mu(s)) + mean (mu(s_E) - a_E)^2` with `lambda = alpha / mean |Q|`
    /// held constant, that loss and the squared error.
    fn run(self, obs: &[f32], obs_dim: usize) -> (FlatGrads, f64, f64) {
        let o = tensor2::<B>(obs, obs_dim, &self.device);
        let q = self.critic.actor_value(o.clone(), self.actor.act(o));
        let (actor_loss, bc_loss) = match &self.bc {
            None => (-q.mean() * self.q_scale, 0.0),
            Some(bc) => {
                let q = q * self.q_scale;
                let q_abs = f64::from(values(q.clone().abs().mean().inner())[0]);
                let lambda = (bc.alpha / q_abs.max(f64::from(f32::MIN_POSITIVE))) as f32;
                let pred = self.actor.act(tensor2::<B>(&bc.obs, obs_dim, &self.device));
                let err = (pred - tensor2::<B>(&bc.act, bc.act_dim, &self.device))
                    .powi_scalar(2)
                    .mean();
                let bc_loss = f64::from(values(err.clone().inner())[0]);
                (-q.mean() * lambda + err, bc_loss)
            }
        };
        let loss = f64::from(values(actor_loss.clone().inner())[0]);
        let grads = GradientsParams::from_grads(actor_loss.backward(), &self.actor);
        (
            FlatGrads::from_grads::<B, _>(&self.actor, &grads),
            loss,
            bc_loss,
        )
    }
}

/// The critic's gradient: importance-weighted Huber losses towards the 1-step and n-step
/// targets plus L2 weight decay on its hidden weights.
fn critic_gradients<B: AutodiffBackend, C: AutodiffModule<B> + Critic<B>>(
    critic: C,
    rows: &StackedRows,
    (obs_dim, act_dim): (usize, usize),
    t1: &[f32],
    tn: &[f32],
    w: CriticLoss,
    device: &B::Device,
) -> CriticGrads {
    let (o, a) = (
        tensor2::<B>(&rows.obs, obs_dim, device),
        tensor2::<B>(&rows.act, act_dim, device),
    );
    let mut heads = critic.q_heads(o.clone(), a.clone()).into_iter();
    let pred = heads.next().unwrap_or_else(|| critic.q_value(o, a));
    let (y1, yn) = (tensor2::<B>(t1, 1, device), tensor2::<B>(tn, 1, device));
    let weights = tensor2::<B>(&rows.weights, 1, device);
    let head_loss = |e1: Tensor<B, 2>, en: Tensor<B, 2>| {
        (weights.clone() * (huber(e1) * w.td1_weight + huber(en) * w.tdn_weight)).mean()
    };
    // Every head towards the same targets; the first head's errors set the priorities.
    let td_err_1 = pred.clone() - y1.clone();
    let td_err_n = pred.clone() - yn.clone();
    let mut td_loss = head_loss(td_err_1.clone(), td_err_n.clone());
    for q in heads {
        td_loss = td_loss + head_loss(q.clone() - y1.clone(), q - yn.clone());
    }
    let loss = match critic.weight_penalty() {
        Some(p) => td_loss + p.unsqueeze_dim::<2>(0).mean() * w.weight_decay,
        None => td_loss,
    };
    let loss_value = f64::from(values(loss.clone().inner())[0]);
    let out = (
        values(pred.inner()),
        values(td_err_1.inner()),
        values(td_err_n.inner()),
    );
    let grads = GradientsParams::from_grads(loss.backward(), &critic);
    CriticGrads {
        grads: FlatGrads::from_grads::<B, _>(&critic, &grads),
        loss: loss_value,
        pred: out.0,
        td_err_1: out.1,
        td_err_n: out.2,
    }
}

#[cfg(test)]
mod tests;
