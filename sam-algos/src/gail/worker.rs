//! A GAIL worker: its policy, value function and reward, rollouts, TRPO/PPO steps, value fit
//! and discriminator passes.

use super::config::{GailConfig, PolicyOptimizer};
use crate::AlgoError;
use crate::adversarial::{DiscStats, Discriminator, RewardLearner, RewardSource, StandardReward};
use crate::gail::trpo::{
    FisherPoint, LineSearch, backtracking_line_search, conjugate_gradient, trust_region_step,
};
use crate::nn::Activation;
use crate::nn::{GaussianPolicy, ValueNet};
use crate::nn::{tensor2, values};
use crate::normalize::ObsNormalizer;
use crate::optim::{FlatGrads, adam};
use crate::optim::{apply_averaged, flat_params, set_flat_params};
use crate::parallel::AllReduce;
use burn::module::AutodiffModule;
use burn::optim::{Adam, GradientsParams, adaptor::OptimizerAdaptor};
use burn::tensor::{Tensor, backend::AutodiffBackend};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng, rngs::StdRng};
use rand_distr::StandardNormal;
use sam_core::{BoxSpace, DiagGaussian, Env, EnvError, StochasticPolicy, ValueFunction};
use sam_data::{RolloutBuffer, RolloutStep};
use serde::{Deserialize, Serialize};

/// A GAIL worker's serde state in a checkpoint.
#[derive(Serialize, Deserialize)]
pub(crate) struct GailState {
    rank: usize,
    obs_norm: ObsNormalizer,
    /// The discriminator's observation statistics in format 1; `None` from format 2 on, where
    /// the discriminator writes its own `w{rank}-disc_norms.msgpack`.
    disc_obs_norm: Option<ObsNormalizer>,
    rng: crate::run::checkpoint::RngState,
    updates: usize,
    last: GailStats,
    /// The discriminator's action statistics in format 1 (`disc_normalize_actions`; absent in
    /// checkpoints written before the option); `None` from format 2 on.
    #[serde(default)]
    disc_act_norm: Option<ObsNormalizer>,
}

/// One sampled action.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledAction {
    /// The Gaussian sample (unclipped; its log-probability is `log_prob`).
    pub action: Vec<f32>,
    /// The sample clipped to the action space: what the env and the discriminator see.
    pub env_action: Vec<f32>,
    /// `log pi(action | s)`.
    pub log_prob: f32,
    /// `V(s)`.
    pub value: f32,
}

/// Statistics of the last policy, value and discriminator updates (worker 0's view).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct GailStats {
    /// Surrogate objective gain of the policy step (TRPO: line-search improvement; PPO: last
    /// epoch's mean clipped surrogate).
    pub surrogate: f64,
    /// Mean KL(old || new) after the policy step.
    pub kl: f64,
    /// TRPO: accepted step fraction (0 if rejected). PPO: epochs run.
    pub step_info: f64,
    /// PPO: fraction of ratios outside the clip range in the last epoch.
    pub clip_fraction: f64,
    /// Last value-function loss.
    pub value_loss: f64,
    /// Policy entropy (per sample).
    pub entropy: f64,
    /// Mean std of the policy.
    pub policy_std: f64,
    /// Mean reward of the last rollout (discriminator or env, whichever trains).
    pub reward_mean: f64,
    /// Last discriminator statistics.
    pub disc: DiscStats,
}

/// What GAIL asks of its value function: a [`ValueFunction`] on the autodiff backend (for its
/// fit) and on the inner one (for rollouts). Implemented for every such burn module;
/// [`ValueNet`] is the paper's.
pub trait GailValue<B: AutodiffBackend>:
    AutodiffModule<B, InnerModule: ValueFunction<B::InnerBackend>> + ValueFunction<B>
{
}

impl<B: AutodiffBackend, V> GailValue<B> for V
where
    V: AutodiffModule<B> + ValueFunction<B>,
    V::InnerModule: ValueFunction<B::InnerBackend>,
{
}

/// The pieces a [`GailWorker`] is made of: the Gaussian policy (TRPO's natural-gradient step
/// works on its parameterisation), any value function and any reward ([`GailParts::new`]: the
/// paper's).
#[derive(Debug, Clone)]
pub struct GailParts<B: AutodiffBackend, V, R> {
    /// The policy.
    pub policy: GaussianPolicy<B>,
    /// The value function (baseline).
    pub value: V,
    /// The reward.
    pub reward: R,
}

impl<B: AutodiffBackend> GailParts<B, ValueNet<B>, StandardReward<B>> {
    /// The paper's pieces for `cfg`, from a generator seeded by `cfg.seed` alone (so that every
    /// worker starts from identical values): policy, value network, and the discriminator with
    /// `reward_source = Discriminator` (else the environment's reward).
    pub fn new(cfg: &GailConfig, obs_dim: usize, space: &BoxSpace, device: &B::Device) -> Self {
        let act_dim = space.dim();
        let mut init_rng = StdRng::seed_from_u64(cfg.seed ^ 0x6a11_6a11);
        let policy = GaussianPolicy::<B>::with_rng(
            &GaussianPolicy::<B>::config(obs_dim, act_dim, &cfg.policy_hidden, cfg.activation),
            cfg.init_log_std,
            device,
            &mut init_rng,
        );
        let value = ValueNet::<B>::with_rng(
            &ValueNet::<B>::config(obs_dim, &cfg.value_hidden, cfg.activation),
            device,
            &mut init_rng,
        );
        let reward = match cfg.reward_source {
            RewardSource::Discriminator => {
                let width = obs_dim + usize::from(cfg.absorbing_states) + act_dim;
                let net = crate::nn::MlpConfig::new(width, cfg.disc_hidden.clone(), 1)
                    .with_activation(Activation::LeakyRelu(cfg.disc_leaky_slope))
                    .with_layer_norm(cfg.disc_layer_norm)
                    .with_init(crate::nn::Init::HeNormal)
                    .init_with_rng(device, &mut init_rng);
                StandardReward::Discriminator(Box::new(
                    Discriminator::from_net(
                        net,
                        obs_dim + usize::from(cfg.absorbing_states),
                        act_dim,
                        cfg.reward,
                        cfg.normalize_obs,
                    )
                    .with_absorbing_states(cfg.absorbing_states)
                    .with_action_normalization(cfg.disc_normalize_actions),
                ))
            }
            RewardSource::Environment => StandardReward::Environment,
        };
        Self {
            policy,
            value,
            reward,
        }
    }
}

/// A rollout of one generator step ([`GailWorker::generator_step`]).
#[derive(Debug, Clone)]
pub struct GailRollout {
    /// The stored steps with rewards, values and GAE advantages.
    pub buf: RolloutBuffer,
    /// The clipped actions the env (and the discriminator) saw.
    pub env_actions: Vec<f32>,
    /// The environment's rewards.
    pub env_rewards: Vec<f32>,
    /// Episodes that terminated in the rollout (with `absorbing_states`, the discriminator sees
    /// one absorbing row for each).
    pub terminations: usize,
}

/// One GAIL worker: replicas of the policy, value function and reward (identical across
/// workers through averaged gradients), its own generator and observation statistics merged
/// across workers. Generic over its value function `V` and reward `R` (the paper's by default).
pub struct GailWorker<
    B: AutodiffBackend,
    G: AllReduce,
    V: GailValue<B> = ValueNet<B>,
    R: RewardLearner<B> = StandardReward<B>,
> {
    cfg: GailConfig,
    group: G,
    device: B::Device,
    obs_dim: usize,
    space: BoxSpace,
    /// The policy.
    policy: GaussianPolicy<B>,
    acting: GaussianPolicy<B::InnerBackend>,
    value: V,
    value_acting: V::InnerModule,
    pi_opt: OptimizerAdaptor<Adam, GaussianPolicy<B>, B>,
    v_opt: OptimizerAdaptor<Adam, V, B>,
    reward: R,
    obs_norm: ObsNormalizer,
    expert: crate::adversarial::ExpertRows,
    /// The discriminator's expert rows in the absorbing layout (`absorbing_states`; `None`:
    /// `expert`'s).
    disc_expert: Option<crate::adversarial::ExpertRows>,
    rng: rand_chacha::ChaCha12Rng,
    updates: usize,
    /// The fraction of the interaction budget spent before the current rollout (learning-rate
    /// schedules).
    progress: f64,
    last: GailStats,
}

impl<B: AutodiffBackend, G: AllReduce> GailWorker<B, G> {
    /// A worker with the paper's pieces ([`GailParts::new`]). `expert` (flat observations and
    /// actions) is required with `reward_source = Discriminator` and used by behavioural
    /// cloning.
    ///
    /// # Errors
    /// [`AlgoError::Config`] for a bad config or a missing expert.
    pub fn new(
        cfg: GailConfig,
        obs_dim: usize,
        space: &BoxSpace,
        expert: Option<(Vec<f32>, Vec<f32>)>,
        group: G,
        device: &B::Device,
    ) -> Result<Self, AlgoError> {
        cfg.validate()?;
        let parts = GailParts::new(&cfg, obs_dim, space, device);
        Self::with_parts(parts, cfg, obs_dim, space, expert, group, device)
    }
}

impl<B, G, V, R> GailWorker<B, G, V, R>
where
    B: AutodiffBackend,
    G: AllReduce,
    V: GailValue<B>,
    R: RewardLearner<B>,
{
    /// A worker made of `parts` (identical in every worker). `expert` is required for a learned
    /// reward and used by behavioural cloning.
    ///
    /// # Errors
    /// [`AlgoError::Config`] for a bad config or a missing expert.
    pub fn with_parts(
        parts: GailParts<B, V, R>,
        cfg: GailConfig,
        obs_dim: usize,
        space: &BoxSpace,
        expert: Option<(Vec<f32>, Vec<f32>)>,
        group: G,
        device: &B::Device,
    ) -> Result<Self, AlgoError> {
        cfg.validate()?;
        // Every worker starts from rank 0's parameters.
        let mut parts = parts;
        parts.policy = crate::optim::broadcast_module(&group, parts.policy);
        parts.value = crate::optim::broadcast_module(&group, parts.value);
        parts.reward.broadcast(&group);
        let act_dim = space.dim();
        let (expert_obs, expert_act) = expert.unwrap_or_default();
        if parts.reward.is_learned() && expert_act.is_empty() {
            return Err(AlgoError::Config {
                field: "reward_source",
                value: "Discriminator".into(),
                expected: "expert demonstrations for a learned reward (or reward_source = Environment)",
            });
        }
        if expert_obs.len() / obs_dim.max(1) != expert_act.len() / act_dim.max(1) {
            return Err(AlgoError::Config {
                field: "demos",
                value: format!("{} obs / {} actions", expert_obs.len(), expert_act.len()),
                expected: "as many expert observations as actions",
            });
        }
        let rank = group.rank();
        Ok(Self {
            rng: rand_chacha::ChaCha12Rng::seed_from_u64(
                cfg.seed.wrapping_add(1_000_000 * rank as u64),
            ),
            acting: parts.policy.valid(),
            value_acting: parts.value.valid(),
            policy: parts.policy,
            value: parts.value,
            pi_opt: adam(),
            v_opt: adam(),
            reward: parts.reward,
            obs_norm: ObsNormalizer::new(obs_dim),
            disc_expert: cfg.absorbing_states.then(|| {
                crate::adversarial::ExpertRows::new(
                    crate::absorbing::widen(&expert_obs, obs_dim),
                    expert_act.clone(),
                    obs_dim + 1,
                    act_dim,
                )
            }),
            expert: crate::adversarial::ExpertRows::new(expert_obs, expert_act, obs_dim, act_dim),
            obs_dim,
            space: space.clone(),
            group,
            device: device.clone(),
            cfg,
            updates: 0,
            progress: 0.0,
            last: GailStats::default(),
        })
    }

    /// With `absorbing_states`: the discriminator's expert rows in the absorbing layout, e.g.
    /// [`crate::absorbing::expert_rows`] of the demonstrations, which adds the absorbing row
    /// after each terminating trajectory (`train_gail` does this). Until then they are the
    /// expert rows given at construction with the indicator 0, no absorbing rows.
    ///
    /// # Errors
    /// [`AlgoError::Config`] without `absorbing_states`, or for rows of the wrong width.
    pub fn set_discriminator_expert(
        &mut self,
        (obs, act): (Vec<f32>, Vec<f32>),
    ) -> Result<(), AlgoError> {
        let (w, a) = (self.obs_dim + 1, self.space.dim());
        if !self.cfg.absorbing_states {
            return Err(AlgoError::Config {
                field: "absorbing_states",
                value: "false".into(),
                expected: "true for expert rows in the absorbing layout",
            });
        }
        if obs.len() % w != 0 || act.len() % a.max(1) != 0 || obs.len() / w != act.len() / a.max(1)
        {
            return Err(AlgoError::Config {
                field: "demos",
                value: format!("{} obs / {} actions", obs.len(), act.len()),
                expected: "rows of obs_dim + 1 observation values (indicator last) and as many \
                           actions",
            });
        }
        self.disc_expert = Some(crate::adversarial::ExpertRows::new(obs, act, w, a));
        Ok(())
    }

    /// Sets the fraction of the interaction budget spent so far (`[0, 1]`), which learning-rate
    /// schedules read (`ppo_lr_schedule`). The run loop sets it before every generator step
    /// from its interaction count, so it needs no checkpoint.
    pub fn set_progress(&mut self, progress: f64) {
        self.progress = progress;
    }

    /// This worker's rank.
    pub fn rank(&self) -> usize {
        self.group.rank()
    }

    /// This worker's env seed: `seed + 1_000_000 * rank`.
    pub fn worker_seed(&self) -> u64 {
        self.cfg.seed.wrapping_add(1_000_000 * self.rank() as u64)
    }

    /// The last update statistics.
    pub fn stats(&self) -> GailStats {
        self.last
    }

    /// The policy (non-autodiff copy) and its observation normaliser.
    pub fn policy(&self) -> (&GaussianPolicy<B::InnerBackend>, &ObsNormalizer) {
        (&self.acting, &self.obs_norm)
    }

    fn norm(&self, obs: &[f32]) -> Vec<f32> {
        if self.cfg.normalize_obs {
            self.obs_norm.normalized(obs)
        } else {
            obs.to_vec()
        }
    }

    fn obs_tensor(&self, obs: &[f32]) -> Tensor<B::InnerBackend, 2> {
        tensor2(&self.norm(obs), self.obs_dim, &self.device)
    }

    /// Samples an action for one observation.
    pub fn sample(&mut self, obs: &[f32]) -> SampledAction {
        let x = self.obs_tensor(obs);
        let dist = self.acting.distribution(x.clone());
        let mean = values(dist.mean.clone());
        let std: Vec<f32> = values(dist.std());
        let action: Vec<f32> = mean
            .iter()
            .zip(&std)
            .map(|(m, s)| m + s * self.rng.sample::<f32, _>(StandardNormal))
            .collect();
        let a = tensor2(&action, action.len(), &self.device);
        let log_prob = values(dist.log_prob(a))[0];
        let value = values(self.value_acting.value(x))[0];
        let mut env_action = action.clone();
        self.space.clip(&mut env_action);
        SampledAction {
            action,
            env_action,
            log_prob,
            value,
        }
    }

    /// `V(s)` for one observation (for bootstrapping truncated episodes and the rollout's end).
    pub fn value(&self, obs: &[f32]) -> f32 {
        values(self.value_acting.value(self.obs_tensor(obs)))[0]
    }

    /// The noise-free action (the mean, clipped) for evaluation.
    pub fn act_eval(&self, obs: &[f32]) -> Vec<f32> {
        let mut a = values(self.acting.mean(self.obs_tensor(obs)));
        self.space.clip(&mut a);
        a
    }

    /// The training rewards of a rollout's transitions `(obs, env_actions, next_obs)` from the
    /// reward model (the discriminator's, or `env_rewards` for the environment's reward).
    ///
    /// # Errors
    /// [`AlgoError::Config`] if the reward model does not return one reward per transition.
    pub fn rewards(
        &self,
        obs: &[f32],
        env_actions: &[f32],
        next_obs: &[f32],
        env_rewards: &[f32],
    ) -> Result<Vec<f32>, AlgoError> {
        let widen = |o: &[f32]| crate::absorbing::widen(o, self.obs_dim);
        let (obs, next_obs) = if self.cfg.absorbing_states {
            (widen(obs).into(), widen(next_obs).into())
        } else {
            (
                std::borrow::Cow::Borrowed(obs),
                std::borrow::Cow::Borrowed(next_obs),
            )
        };
        crate::adversarial::score_rows(
            &self.reward.scorer(),
            (&obs, env_actions, &next_obs),
            env_rewards,
            &self.device,
        )
    }

    /// The absorbing state's value `r(s_a, 0) / (1 - gamma)` under the current reward
    /// (`absorbing_states`).
    fn absorbing_value(&self) -> Result<f32, AlgoError> {
        let r = crate::adversarial::absorbing_reward(
            &self.reward.scorer(),
            self.obs_dim,
            self.space.dim(),
            &self.device,
        )?;
        Ok(r / (1.0 - self.cfg.gamma))
    }

    /// Collects exactly `rollout_steps` stored steps from `env`, starting at `obs` (updated to
    /// the observation to act on next; a diverged simulation ends its episode and stores
    /// nothing of the failing step, so that every worker makes the same collective calls),
    /// scores them with the reward model, merges the observations into the shared statistics,
    /// computes GAE and takes the policy step and value fit ([`GailWorker::policy_step`]).
    ///
    /// # Errors
    /// Env failures, [`AlgoError::NonFinite`] on divergence.
    pub fn generator_step(
        &mut self,
        env: &mut dyn Env,
        obs: &mut Vec<f32>,
    ) -> Result<GailRollout, AlgoError> {
        let (obs_dim, act_dim) = (self.obs_dim, self.space.dim());
        let n = self.cfg.rollout_steps;
        let mut steps_obs = Vec::with_capacity(n * obs_dim);
        let mut next_obs = Vec::with_capacity(n * obs_dim);
        let mut acts = Vec::with_capacity(n * act_dim);
        let mut env_actions = Vec::with_capacity(n * act_dim);
        let mut env_rewards = Vec::with_capacity(n);
        let mut meta: Vec<(f32, f32, bool, bool, Option<f32>)> = Vec::with_capacity(n);
        while meta.len() < n {
            let s = self.sample(obs);
            let step = match env.step(&s.env_action) {
                Ok(step) => step,
                Err(EnvError::Unstable { .. }) => {
                    *obs = env.reset(None)?;
                    continue;
                }
                Err(e) => return Err(e.into()),
            };
            steps_obs.extend_from_slice(obs);
            next_obs.extend_from_slice(&step.obs);
            acts.extend_from_slice(&s.action);
            env_actions.extend_from_slice(&s.env_action);
            env_rewards.push(step.reward as f32);
            let final_value = (step.truncated && !step.terminated).then(|| self.value(&step.obs));
            meta.push((
                s.value,
                s.log_prob,
                step.terminated,
                step.truncated,
                final_value,
            ));
            *obs = if step.done() {
                env.reset(None)?
            } else {
                step.obs
            };
        }
        let rewards = self.rewards(&steps_obs, &env_actions, &next_obs, &env_rewards)?;
        let terminations = meta.iter().filter(|m| m.2).count();
        // With absorbing states a termination enters s_a: the step bootstraps from its value,
        // and a new episode follows (as after a time limit).
        let absorbing = if self.cfg.absorbing_states && terminations > 0 {
            Some(self.absorbing_value()?)
        } else {
            None
        };
        let mut buf = RolloutBuffer::new(obs_dim, act_dim)?;
        for (t, (value, log_prob, terminated, truncated, final_value)) in
            meta.into_iter().enumerate()
        {
            let (terminated, truncated, final_value) = match absorbing {
                Some(v) if terminated => (false, true, Some(v)),
                _ => (terminated, truncated, final_value),
            };
            buf.push(RolloutStep {
                obs: &steps_obs[t * obs_dim..(t + 1) * obs_dim],
                action: &acts[t * act_dim..(t + 1) * act_dim],
                reward: rewards[t],
                value,
                log_prob,
                terminated,
                truncated,
                final_value,
            })?;
        }
        self.update_obs_stats(buf.obs());
        let last_value = self.value(obs);
        buf.compute_gae(last_value, self.cfg.gamma, self.cfg.gae_lambda)?;
        self.policy_step(&buf)?;
        Ok(GailRollout {
            buf,
            env_actions,
            env_rewards,
            terminations,
        })
    }

    /// Merges every worker's new observations into the shared normaliser (rank order).
    pub fn update_obs_stats(&mut self, new_obs: &[f32]) {
        if !self.cfg.normalize_obs {
            return;
        }
        for rows in self.group.gather(new_obs) {
            self.obs_norm.stats.update(&rows);
        }
    }

    fn global_mean_std(&self, x: &[f32]) -> (f32, f32) {
        let n = x.len() as f64;
        let s: f64 = x.iter().map(|&v| f64::from(v)).sum();
        let ss: f64 = x.iter().map(|&v| f64::from(v) * f64::from(v)).sum();
        let mut v = vec![s as f32, ss as f32, n as f32];
        self.group.mean(&mut v);
        let (s, ss, n) = (f64::from(v[0]), f64::from(v[1]), f64::from(v[2]).max(1.0));
        let mean = s / n;
        let var = (ss / n - mean * mean).max(0.0);
        (mean as f32, var.sqrt() as f32)
    }

    /// One generator step on a rollout whose GAE has been computed: the policy update (TRPO or
    /// PPO) and the value-function fit. `sampled` holds the unclipped actions of the rollout
    /// (the buffer's actions).
    ///
    /// # Errors
    /// [`AlgoError::NonFinite`] if a loss diverges; [`AlgoError::Data`] for an empty rollout.
    pub fn policy_step(&mut self, buf: &RolloutBuffer) -> Result<(), AlgoError> {
        if buf.is_empty() {
            return Err(sam_data::DataError::Empty.into());
        }
        let n = buf.len();
        let obs = self.norm(buf.obs());
        let mut adv = buf.advantages().to_vec();
        if self.cfg.normalize_advantages {
            let (m, s) = self.global_mean_std(&adv);
            adv.iter_mut().for_each(|a| *a = (*a - m) / (s + 1e-8));
        }
        let x = tensor2::<B::InnerBackend>(&obs, self.obs_dim, &self.device);
        let acts = tensor2::<B::InnerBackend>(buf.actions(), self.space.dim(), &self.device);
        let old = self.acting.distribution(x.clone());
        let old_logp = old.log_prob(acts.clone());
        match self.cfg.optimizer {
            PolicyOptimizer::Trpo => self.trpo_step(x, acts, &old, old_logp, &adv)?,
            PolicyOptimizer::Ppo => self.ppo_step(&obs, buf.actions(), &old, old_logp, &adv, n)?,
        }
        self.acting = self.policy.valid();
        let new = self
            .acting
            .distribution(tensor2(&obs, self.obs_dim, &self.device));
        let mut kl_ent = vec![
            mean_f(&values(old.kl(&new))) as f32,
            mean_f(&values(new.entropy())) as f32,
            mean_f(&values(new.std())) as f32,
        ];
        self.group.mean(&mut kl_ent);
        self.last.kl = f64::from(kl_ent[0]);
        self.last.entropy = f64::from(kl_ent[1]);
        self.last.policy_std = f64::from(kl_ent[2]);
        self.fit_value(&obs, buf.returns())?;
        let mut r = vec![mean_f(buf.rewards()) as f32];
        self.group.mean(&mut r);
        self.last.reward_mean = f64::from(r[0]);
        self.updates += 1;
        Ok(())
    }

    fn trpo_step(
        &mut self,
        x: Tensor<B::InnerBackend, 2>,
        acts: Tensor<B::InnerBackend, 2>,
        old: &DiagGaussian<B::InnerBackend>,
        old_logp: Tensor<B::InnerBackend, 2>,
        adv: &[f32],
    ) -> Result<(), AlgoError> {
        let device = self.device.clone();
        let adv_t = tensor2::<B::InnerBackend>(adv, 1, &device);
        let ent = self.cfg.entropy_coef;
        // Surrogate L = mean(exp(logp - logp_old) * A) + c * entropy, its gradient at theta_old.
        let dist = self.policy.distribution(Tensor::from_inner(x.clone()));
        let ratio = (dist.log_prob(Tensor::from_inner(acts.clone()))
            - Tensor::from_inner(old_logp.clone()))
        .exp();
        let surr = (ratio * Tensor::from_inner(adv_t.clone())).mean() + dist.entropy().mean() * ent;
        let grads = GradientsParams::from_grads(surr.backward(), &self.policy);
        let mut g = FlatGrads::from_grads::<B, _>(&self.policy, &grads).values;
        self.group.mean(&mut g);
        check_finite("policy gradient", &g, self.updates)?;
        let damping = self.cfg.cg_damping;
        // Every product of this step is at the same parameters and observations.
        let fisher = FisherPoint::new(&self.policy, x.clone());
        let fvp = |v: &[f32]| {
            let mut fv = fisher.product(&self.policy, v, damping);
            self.group.mean(&mut fv);
            fv
        };
        let s = conjugate_gradient(fvp, &g, self.cfg.cg_iters, 1e-10);
        let mut fs = fisher.product(&self.policy, &s, damping);
        self.group.mean(&mut fs);
        let (step, _expected) = trust_region_step(&s, &fs, &g, self.cfg.max_kl);
        let theta = flat_params(&self.acting);
        let base = surrogate_and_kl(&self.acting, &x, &acts, old, &old_logp, &adv_t, ent).0;
        let candidate = |fraction: f64| -> Vec<f32> {
            theta
                .iter()
                .zip(&step)
                .map(|(t, s)| t + (fraction as f32) * s)
                .collect()
        };
        let search: LineSearch = backtracking_line_search(
            |fraction| {
                let p = set_flat_params(self.acting.clone(), &candidate(fraction));
                let (surr, kl) = surrogate_and_kl(&p, &x, &acts, old, &old_logp, &adv_t, ent);
                let mut v = vec![(surr - base) as f32, kl as f32];
                self.group.mean(&mut v);
                (f64::from(v[0]), f64::from(v[1]))
            },
            self.cfg.max_kl,
            self.cfg.kl_tolerance,
            self.cfg.line_search_steps,
            self.cfg.backtrack_ratio,
        );
        self.last.surrogate = search.improvement;
        self.last.step_info = search.accepted.unwrap_or(0.0);
        self.last.clip_fraction = 0.0;
        if let Some(fraction) = search.accepted {
            self.policy = set_flat_params(self.policy.clone(), &candidate(fraction));
        }
        Ok(())
    }

    #[allow(clippy::too_many_arguments)]
    fn ppo_step(
        &mut self,
        obs: &[f32],
        acts: &[f32],
        _old: &DiagGaussian<B::InnerBackend>,
        old_logp: Tensor<B::InnerBackend, 2>,
        adv: &[f32],
        n: usize,
    ) -> Result<(), AlgoError> {
        let old_logp = values(old_logp);
        let act_dim = self.space.dim();
        let clip = self.cfg.ppo_clip;
        let mut order: Vec<usize> = (0..n).collect();
        let mut epochs = 0;
        for _ in 0..self.cfg.ppo_epochs {
            order.shuffle(&mut self.rng);
            let (mut kl_sum, mut clip_sum, mut surr_sum, mut batches) = (0.0, 0.0, 0.0, 0usize);
            for mb in order.chunks(self.cfg.minibatch) {
                let xo = crate::nn::gather_rows(obs, self.obs_dim, mb);
                let xa = crate::nn::gather_rows(acts, act_dim, mb);
                let lp_old: Vec<f32> = mb.iter().map(|&i| old_logp[i]).collect();
                let a: Vec<f32> = mb.iter().map(|&i| adv[i]).collect();
                let dist = self
                    .policy
                    .distribution(tensor2::<B>(&xo, self.obs_dim, &self.device));
                let logp = dist.log_prob(tensor2::<B>(&xa, act_dim, &self.device));
                let log_ratio = logp - tensor2::<B>(&lp_old, 1, &self.device);
                let ratio = log_ratio.clone().exp();
                let a_t = tensor2::<B>(&a, 1, &self.device);
                let s1 = ratio.clone() * a_t.clone();
                let s2 = ratio.clone().clamp(1.0 - clip, 1.0 + clip) * a_t;
                let surr = s1.min_pair(s2).mean();
                let loss = -surr.clone() - dist.entropy().mean() * self.cfg.entropy_coef;
                let r = values(ratio.inner());
                let lr = values(log_ratio.inner());
                // Approximate KL (Schulman's k3 estimator): mean((r - 1) - log r).
                kl_sum += mean_f(
                    &r.iter()
                        .zip(&lr)
                        .map(|(r, l)| (r - 1.0) - l)
                        .collect::<Vec<_>>(),
                );
                clip_sum += r
                    .iter()
                    .filter(|&&r| (f64::from(r) - 1.0).abs() > clip)
                    .count() as f64
                    / r.len() as f64;
                let surr_v = f64::from(values(surr.inner().unsqueeze_dim::<2>(0))[0]);
                check_finite("PPO surrogate", &[surr_v as f32], self.updates)?;
                surr_sum += surr_v;
                batches += 1;
                let grads = GradientsParams::from_grads(loss.backward(), &self.policy);
                self.policy = apply_averaged(
                    &mut self.pi_opt,
                    self.cfg.ppo_lr * self.cfg.ppo_lr_schedule.factor(self.progress),
                    self.policy.clone(),
                    &grads,
                    self.cfg.ppo_max_grad_norm,
                    &self.group,
                    &self.device,
                );
            }
            epochs += 1;
            let mut v = vec![
                (kl_sum / batches as f64) as f32,
                (clip_sum / batches as f64) as f32,
                (surr_sum / batches as f64) as f32,
            ];
            self.group.mean(&mut v);
            self.last.clip_fraction = f64::from(v[1]);
            self.last.surrogate = f64::from(v[2]);
            if let Some(target) = self.cfg.ppo_target_kl
                && f64::from(v[0]) > 1.5 * target
            {
                break;
            }
        }
        self.last.step_info = epochs as f64;
        Ok(())
    }

    fn fit_value(&mut self, obs: &[f32], returns: &[f32]) -> Result<(), AlgoError> {
        let n = returns.len();
        let mut order: Vec<usize> = (0..n).collect();
        let mut loss_v = 0.0;
        for _ in 0..self.cfg.vf_epochs {
            order.shuffle(&mut self.rng);
            for mb in order.chunks(self.cfg.minibatch) {
                let xo = crate::nn::gather_rows(obs, self.obs_dim, mb);
                let y: Vec<f32> = mb.iter().map(|&i| returns[i]).collect();
                let v = self
                    .value
                    .value(tensor2::<B>(&xo, self.obs_dim, &self.device));
                let loss = (v - tensor2::<B>(&y, 1, &self.device))
                    .powi_scalar(2)
                    .mean();
                loss_v = f64::from(values(loss.clone().inner().unsqueeze_dim::<2>(0))[0]);
                check_finite("value loss", &[loss_v as f32], self.updates)?;
                let grads = GradientsParams::from_grads(loss.backward(), &self.value);
                self.value = apply_averaged(
                    &mut self.v_opt,
                    self.cfg.vf_lr,
                    self.value.clone(),
                    &grads,
                    f64::INFINITY,
                    &self.group,
                    &self.device,
                );
            }
        }
        self.value_acting = self.value.valid();
        self.last.value_loss = loss_v;
        Ok(())
    }

    /// `d_steps` passes of discriminator minibatch updates over a rollout's `(obs, env_actions)`
    /// (with `absorbing_states`, plus one `(s_a, 0)` row per terminated episode), each
    /// minibatch against as many expert rows drawn uniformly. No-op with the env reward.
    ///
    /// # Errors
    /// [`AlgoError::NonFinite`] if the discriminator loss diverges.
    pub fn disc_step(&mut self, rollout: &GailRollout) -> Result<(), AlgoError> {
        if !self.reward.is_learned() {
            return Ok(());
        }
        let act_dim = self.space.dim();
        let (obs, env_actions, obs_dim) = if self.cfg.absorbing_states {
            let mut obs = crate::absorbing::widen(rollout.buf.obs(), self.obs_dim);
            let mut act = rollout.env_actions.clone();
            for _ in 0..rollout.terminations {
                obs.extend(crate::absorbing::absorbing_state(self.obs_dim));
                act.extend(std::iter::repeat_n(0.0, act_dim));
            }
            (obs.into(), act.into(), self.obs_dim + 1)
        } else {
            (
                std::borrow::Cow::Borrowed(rollout.buf.obs()),
                std::borrow::Cow::Borrowed(rollout.env_actions.as_slice()),
                self.obs_dim,
            )
        };
        let (obs, env_actions): (&[f32], &[f32]) = (&obs, &env_actions);
        let n = env_actions.len() / act_dim;
        let training = self.cfg.disc_training();
        let mut order: Vec<usize> = (0..n).collect();
        let mut result = Ok(());
        'passes: for _ in 0..self.cfg.d_steps {
            order.shuffle(&mut self.rng);
            for mb in order.chunks(self.cfg.minibatch) {
                let po = crate::nn::gather_rows(obs, obs_dim, mb);
                let pa = crate::nn::gather_rows(env_actions, act_dim, mb);
                let expert = self.disc_expert.as_ref().unwrap_or(&self.expert);
                let (eo, ea) = expert.sample(mb.len(), &mut self.rng);
                let mut parts = [crate::adversarial::DiscPart {
                    policy_obs: &po,
                    policy_act: &pa,
                    expert_obs: &eo,
                    expert_act: &ea,
                    rng: &mut self.rng,
                }];
                match self.reward.train(
                    &mut parts,
                    &training,
                    &self.group,
                    self.updates,
                    &self.device,
                ) {
                    Ok(s) => self.last.disc = s,
                    Err(e) => {
                        result = Err(e);
                        break 'passes;
                    }
                }
            }
        }
        result
    }

    /// Behavioural cloning of the expert onto the policy mean: `bc_epochs` epochs of minibatch
    /// Adam on the mean squared error between the policy's mean and the expert action
    /// (log-std untouched, so that exploration is kept). The observation statistics first absorb
    /// the expert observations, so that the cloned policy sees normalised inputs. Returns each
    /// epoch's mean loss.
    ///
    /// # Errors
    /// [`AlgoError::Config`] without demonstrations; [`AlgoError::NonFinite`] on divergence.
    pub fn behavioural_cloning(&mut self, epochs: usize) -> Result<Vec<f64>, AlgoError> {
        let norm = self.cfg.normalize_obs.then_some(&mut self.obs_norm);
        if !crate::bc::prepare_pretraining(
            epochs,
            &self.expert.obs,
            &self.expert.act,
            norm,
            &self.group,
        )? {
            return Ok(Vec::new());
        }
        let obs = self.norm(&self.expert.obs.clone());
        let (policy, losses) = crate::bc::behavioural_cloning(
            self.policy.clone(),
            &obs,
            &self.expert.act,
            (self.obs_dim, self.space.dim()),
            epochs,
            self.cfg.bc_lr,
            self.cfg.minibatch,
            self.cfg.seed,
            &self.group,
            &self.device,
        )?;
        self.policy = policy;
        self.acting = self.policy.valid();
        Ok(losses)
    }
}

/// The run loop's view (checkpoints, saved policies) of a worker with the paper's pieces.
impl<B, G, V, R> crate::run::RunWorker for GailWorker<B, G, V, R>
where
    B: AutodiffBackend,
    G: AllReduce,
    V: GailValue<B>,
    R: RewardLearner<B>,
{
    type Group = G;

    fn save_policy(&self, run_dir: &std::path::Path, suffix: &str) -> Result<(), AlgoError> {
        crate::nn::save_policy(
            &self.acting,
            &run_dir.join(format!("policy{suffix}")),
            &self.cfg.policy_hidden,
            self.cfg.activation,
            &self.space,
        )?;
        crate::run::save_obs_norm(
            run_dir,
            suffix,
            self.cfg.normalize_obs.then_some(&self.obs_norm),
        )
    }

    fn act_eval(&self, obs: &[f32]) -> Vec<f32> {
        GailWorker::act_eval(self, obs)
    }

    fn group(&self) -> &G {
        &self.group
    }

    /// Writes this worker's complete state (policy, value function, discriminator, their Adam
    /// states, normalisers, generator position, counters) into a checkpoint directory.
    fn save_state(&self, dir: &std::path::Path) -> Result<(), AlgoError> {
        use crate::run::checkpoint::{module_bytes, optim_bytes, to_msgpack, write_file};
        let r = GailWorker::rank(self);
        let state = GailState {
            rank: r,
            obs_norm: self.obs_norm.clone(),
            disc_obs_norm: None,
            rng: crate::run::checkpoint::RngState::of(&self.rng),
            updates: self.updates,
            last: self.last,
            disc_act_norm: None,
        };
        write_file(dir, &format!("w{r}-state.msgpack"), &to_msgpack(&state)?)?;
        write_file(
            dir,
            &format!("w{r}-policy.mpk"),
            &module_bytes(&self.policy)?,
        )?;
        write_file(dir, &format!("w{r}-value.mpk"), &module_bytes(&self.value)?)?;
        write_file(
            dir,
            &format!("w{r}-policy_opt.mpk"),
            &optim_bytes::<B, GaussianPolicy<B>, _>(&self.pi_opt)?,
        )?;
        write_file(
            dir,
            &format!("w{r}-value_opt.mpk"),
            &optim_bytes::<B, V, _>(&self.v_opt)?,
        )?;
        let prefix = format!("w{r}-");
        self.reward
            .save_state(&crate::records::StateWriter::new(dir, &prefix))
    }

    /// Restores a state written by `save_state`, checking every file's checksum.
    fn load_state(
        &mut self,
        dir: &std::path::Path,
        files: &[crate::run::checkpoint::FileEntry],
    ) -> Result<(), AlgoError> {
        use crate::run::checkpoint::{
            from_msgpack, module_from_bytes, optim_from_bytes, read_file,
        };
        let r = GailWorker::rank(self);
        let d = self.device.clone();
        let file = |name: &str| -> Result<(Vec<u8>, std::path::PathBuf), AlgoError> {
            let n = format!("w{r}-{name}");
            Ok((read_file(dir, &n, files)?, dir.join(n)))
        };
        let (bytes, p) = file("state.msgpack")?;
        let state: GailState = from_msgpack(&bytes, &p)?;
        if state.rank != r || state.obs_norm.stats.dim() != self.obs_dim {
            return Err(AlgoError::Checkpoint {
                path: p.display().to_string(),
                detail: format!(
                    "worker {} with {} observation dimensions, expected worker {r} with {}",
                    state.rank,
                    state.obs_norm.stats.dim(),
                    self.obs_dim
                ),
            });
        }
        let (b, p) = file("policy.mpk")?;
        self.policy = module_from_bytes(self.policy.clone(), b, &p, &d)?;
        let (b, p) = file("value.mpk")?;
        self.value = module_from_bytes(self.value.clone(), b, &p, &d)?;
        let (b, p) = file("policy_opt.mpk")?;
        self.pi_opt = optim_from_bytes::<B, GaussianPolicy<B>, _>(self.pi_opt.clone(), b, &p, &d)?;
        let (b, p) = file("value_opt.mpk")?;
        self.v_opt = optim_from_bytes::<B, V, _>(self.v_opt.clone(), b, &p, &d)?;
        let legacy = state
            .disc_obs_norm
            .map(|obs| crate::adversarial::DiscNorms {
                obs,
                act: state.disc_act_norm,
            });
        let prefix = format!("w{r}-");
        let input = crate::records::StateReader::new(dir, &prefix, files);
        let input = crate::adversarial::DiscNorms::migrate(legacy, input)?;
        self.reward.load_state(&input, &d)?;
        self.acting = self.policy.valid();
        self.value_acting = self.value.valid();
        self.obs_norm = state.obs_norm;
        self.rng = state.rng.restore();
        self.updates = state.updates;
        self.last = state.last;
        Ok(())
    }
}

fn surrogate_and_kl<B: burn::tensor::backend::Backend>(
    policy: &GaussianPolicy<B>,
    x: &Tensor<B, 2>,
    acts: &Tensor<B, 2>,
    old: &DiagGaussian<B>,
    old_logp: &Tensor<B, 2>,
    adv: &Tensor<B, 2>,
    entropy_coef: f64,
) -> (f64, f64) {
    let dist = policy.distribution(x.clone());
    let ratio = (dist.log_prob(acts.clone()) - old_logp.clone()).exp();
    let surr =
        mean_f(&values(ratio * adv.clone())) + entropy_coef * mean_f(&values(dist.entropy()));
    let kl = mean_f(&values(old.kl(&dist)));
    (surr, kl)
}

fn mean_f(v: &[f32]) -> f64 {
    v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len().max(1) as f64
}

fn check_finite(what: &'static str, v: &[f32], update: usize) -> Result<(), AlgoError> {
    match v.iter().find(|x| !x.is_finite()) {
        Some(&x) => Err(AlgoError::NonFinite {
            what,
            value: f64::from(x),
            update,
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::CpuAutodiff;
    use crate::adversarial::RewardKind;
    use crate::parallel::Single;
    use sam_core::testing::Countdown;

    /// A checkpoint of format 1, where each worker's state file held its discriminator's
    /// statistics and no `w{rank}-disc_norms.msgpack` existed, resumes into the same run as an
    /// uninterrupted one.
    #[test]
    fn a_format_1_checkpoint_resumes_to_the_uninterrupted_run() {
        use crate::{resume_gail, train_gail};
        let demos = sam_data::Demonstrations::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../data/demos/InvertedPendulum-v5.npz"
        ))
        .unwrap();
        let cfg = GailConfig {
            workers: 2,
            seed: 3,
            rollout_steps: 128,
            g_steps: 2,
            interactions: 4 * 2 * 128 * 2, // 4 iterations
            eval_episodes: 2,
            checkpoint_every: 2,
            bc_epochs: 1,
            disc_normalize_actions: true,
            ..GailConfig::default()
        };
        let env = |_| -> Result<Box<dyn Env>, AlgoError> {
            Ok(Box::new(sam_envs::make("InvertedPendulum-v5").unwrap()))
        };
        let dev = Default::default();
        let tmp = |x: &str| {
            std::env::temp_dir().join(format!("sam-gail-format1-{x}-{}", std::process::id()))
        };
        let (a, b) = (tmp("a"), tmp("b"));
        for d in [&a, &b] {
            train_gail::<CpuAutodiff, _>(env, Some(&demos), cfg.clone(), d, &dev, &|_| {}).unwrap();
        }
        let ck = b.join("checkpoints");
        std::fs::remove_dir_all(ck.join("iter-000000004")).unwrap();
        crate::adversarial::downgrade_disc_norms(
            &ck.join("iter-000000002"),
            &[("w0-state.msgpack", "w0-"), ("w1-state.msgpack", "w1-")],
            1,
            |s: &mut GailState, n: crate::adversarial::DiscNorms| {
                assert!(n.act.is_some());
                s.disc_obs_norm = Some(n.obs);
                s.disc_act_norm = n.act;
            },
        );
        resume_gail::<CpuAutodiff, _>(env, Some(&demos), &b, None, &dev, &|_| {}).unwrap();
        let read = |d: &std::path::Path| std::fs::read(d.join("eval.csv")).unwrap();
        assert_eq!(read(&a), read(&b));
        let policy = |d: &std::path::Path| {
            let (p, _) = crate::nn::load_policy::<crate::Cpu>(&d.join("policy"), &dev).unwrap();
            crate::optim::flat_params(&p)
        };
        assert!(policy(&a) == policy(&b), "final policies identical");
        for d in [a, b] {
            std::fs::remove_dir_all(d).ok();
        }
    }

    /// `(terminations, returns, rewards, absorbing value)` of one rollout of 6 steps of
    /// 2-step episodes.
    fn rollout(absorbing: bool) -> (usize, Vec<f32>, Vec<f32>, f32, f32) {
        let dev = Default::default();
        let cfg = GailConfig {
            absorbing_states: absorbing,
            reward: RewardKind::Logit,
            rollout_steps: 6,
            minibatch: 6,
            ..GailConfig::default()
        };
        let mut env = Countdown::new(2);
        let space = env.action_space().clone();
        let expert = (vec![0.5; 2 * 4], vec![0.1; 4]);
        let mut w = GailWorker::<CpuAutodiff, Single>::new(
            cfg.clone(),
            2,
            &space,
            Some(expert),
            Single,
            &dev,
        )
        .unwrap();
        let mut obs = env.reset(None).unwrap();
        let v = if absorbing {
            w.absorbing_value().unwrap()
        } else {
            0.0
        };
        let r = w.generator_step(&mut env, &mut obs).unwrap();
        (
            r.terminations,
            r.buf.returns().to_vec(),
            r.buf.rewards().to_vec(),
            v,
            cfg.gamma,
        )
    }

    /// With absorbing states a terminating step bootstraps from the absorbing state's value
    /// `r(s_a, 0) / (1 - gamma)`; without, from nothing.
    #[test]
    fn a_termination_bootstraps_from_the_absorbing_value() {
        let (n, returns, rewards, v, gamma) = rollout(true);
        assert_eq!(n, 3);
        assert!(v != 0.0);
        for t in [1, 3, 5] {
            let want = rewards[t] + gamma * v;
            assert!(
                (returns[t] - want).abs() < 1e-3 * want.abs().max(1.0),
                "{t}: {returns:?}"
            );
        }
        let (n, returns, rewards, _, _) = rollout(false);
        assert_eq!(n, 3);
        for t in [1, 3, 5] {
            assert!((returns[t] - rewards[t]).abs() < 1e-5, "{t}: {returns:?}");
        }
    }
}
