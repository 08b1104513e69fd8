//! TD3 (Fujimoto et al. 2018), the expert trainer: twin critics, target policy smoothing,
//! delayed policy updates. Built from the same [`Mlp`](crate::nn::Mlp), [`ReplayBuffer`] and
//! [`polyak_update`] pieces as SAM.
//!
//! TD3 rather than SAC: it is deterministic (the experts record deterministic demonstrations, as
//! the paper's), has no entropy temperature to tune, reaches Hopper ~3300 and Walker2d ~4000+ in
//! 1M steps with the published defaults, and shares SAM's deterministic-actor machinery.

use crate::AlgoError;
use crate::files::{create_csv, write_atomic};
use crate::nn::{Activation, Init};
use crate::nn::{ActorSpec, save_actor};
use crate::nn::{DeterministicActor, QNetwork, TwinQ, tensor2, values};
use crate::optim::{FlatGrads, adam, polyak_update};
use crate::run::evaluate;
use burn::module::AutodiffModule;
use burn::optim::{Adam, GradientsParams, Optimizer, adaptor::OptimizerAdaptor};
use burn::tensor::{Tensor, backend::AutodiffBackend};
use rand::{Rng, SeedableRng, rngs::StdRng};
use rand_distr::StandardNormal;
use sam_core::{BoxSpace, Env};
use sam_data::{ReplayBuffer, Transition};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// TD3 hyperparameters; `Default` gives the published values (Fujimoto et al. 2018, with the
/// author's updated 256-256 networks and 3e-4 learning rates).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Td3Config {
    /// Hidden widths of actor and critics.
    pub hidden: Vec<usize>,
    /// Actor learning rate.
    pub actor_lr: f64,
    /// Critic learning rate.
    pub critic_lr: f64,
    /// Discount.
    pub gamma: f32,
    /// Polyak rate.
    pub tau: f64,
    /// Minibatch size.
    pub batch_size: usize,
    /// Replay capacity.
    pub buffer_size: usize,
    /// Uniformly random actions for the first `start_steps` steps (updates begin as soon as a
    /// batch is available, unlike the reference code, which waits for `start_steps`).
    pub start_steps: usize,
    /// Std of the Gaussian exploration noise, relative to the action half-range.
    pub expl_noise: f64,
    /// Std of the target policy smoothing noise, relative to the half-range.
    pub policy_noise: f64,
    /// Clip of the smoothing noise, relative to the half-range.
    pub noise_clip: f64,
    /// Critic updates per actor update.
    pub policy_delay: usize,
    /// Evaluate every this many env steps.
    pub eval_every: usize,
    /// Episodes per evaluation (deterministic actor).
    pub eval_episodes: usize,
    /// Total env steps.
    pub total_steps: usize,
    /// Seed of everything.
    pub seed: u64,
    /// Write TensorBoard event files into `<run_dir>/tb/` (true; step = env steps).
    pub tensorboard: bool,
}

impl Default for Td3Config {
    fn default() -> Self {
        Self {
            hidden: vec![256, 256],
            actor_lr: 3e-4,
            critic_lr: 3e-4,
            gamma: 0.99,
            tau: 0.005,
            batch_size: 256,
            buffer_size: 1_000_000,
            start_steps: 25_000,
            expl_noise: 0.1,
            policy_noise: 0.2,
            noise_clip: 0.5,
            policy_delay: 2,
            eval_every: 5_000,
            eval_episodes: 10,
            total_steps: 1_000_000,
            seed: 0,
            tensorboard: true,
        }
    }
}

impl Td3Config {
    /// Checks every field.
    ///
    /// # Errors
    /// [`AlgoError::Config`] naming the first bad field.
    pub fn validate(&self) -> Result<(), AlgoError> {
        let bad = |field, value: String, expected| {
            Err(AlgoError::Config {
                field,
                value,
                expected,
            })
        };
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return bad(
                "hidden",
                format!("{:?}", self.hidden),
                "non-empty, positive widths",
            );
        }
        for (field, v) in [("actor_lr", self.actor_lr), ("critic_lr", self.critic_lr)] {
            if !(v > 0.0 && v.is_finite()) {
                return bad(field, v.to_string(), "a positive learning rate");
            }
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad("gamma", self.gamma.to_string(), "a discount in [0, 1]");
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return bad("tau", self.tau.to_string(), "a Polyak rate in (0, 1]");
        }
        for (field, v) in [
            ("batch_size", self.batch_size),
            ("buffer_size", self.buffer_size),
            ("policy_delay", self.policy_delay),
            ("eval_every", self.eval_every),
            ("eval_episodes", self.eval_episodes),
            ("total_steps", self.total_steps),
        ] {
            if v == 0 {
                return bad(field, "0".into(), "at least 1");
            }
        }
        for (field, v) in [
            ("expl_noise", self.expl_noise),
            ("policy_noise", self.policy_noise),
            ("noise_clip", self.noise_clip),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(field, v.to_string(), "a non-negative, finite value");
            }
        }
        Ok(())
    }
}

/// Losses of one update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Td3Stats {
    /// Critic loss (sum of both MSEs).
    pub critic_loss: f64,
    /// Actor loss `-mean Q1(s, mu(s))`, when the actor was updated.
    pub actor_loss: Option<f64>,
    /// Mean of `Q1` on the batch.
    pub q_mean: f64,
}

/// The TD3 learner: online and target networks, optimisers, replay buffer.
pub struct Td3<B: AutodiffBackend> {
    cfg: Td3Config,
    device: B::Device,
    actor: DeterministicActor<B>,
    actor_target: DeterministicActor<B::InnerBackend>,
    acting: DeterministicActor<B::InnerBackend>,
    critic: TwinQ<B>,
    critic_target: TwinQ<B::InnerBackend>,
    actor_opt: OptimizerAdaptor<Adam, DeterministicActor<B>, B>,
    critic_opt: OptimizerAdaptor<Adam, TwinQ<B>, B>,
    buffer: ReplayBuffer,
    rng: StdRng,
    updates: usize,
    obs_dim: usize,
    act_dim: usize,
    half_range: Vec<f32>,
}

impl<B: AutodiffBackend> Td3<B> {
    /// A fresh learner for an environment with these spaces.
    ///
    /// # Errors
    /// [`AlgoError::Config`] for a bad config or an unbounded action space.
    pub fn new(
        obs_dim: usize,
        action_space: &BoxSpace,
        cfg: Td3Config,
        device: &B::Device,
    ) -> Result<Self, AlgoError> {
        cfg.validate()?;
        if !action_space.is_bounded() {
            return Err(AlgoError::Config {
                field: "action_space",
                value: format!("{:?}..{:?}", action_space.low(), action_space.high()),
                expected: "a bounded action space",
            });
        }
        B::seed(device, cfg.seed);
        let act_dim = action_space.dim();
        let hidden = cfg.hidden.clone();
        let actor = DeterministicActor::new(
            obs_dim,
            action_space,
            &hidden,
            Activation::Relu,
            false,
            Init::Default,
            device,
        );
        let q = |d: &B::Device| {
            QNetwork::new(
                obs_dim,
                act_dim,
                &hidden,
                Activation::Relu,
                false,
                Init::Default,
                d,
            )
        };
        let critic = TwinQ {
            q1: q(device),
            q2: q(device),
        };
        Ok(Self {
            actor_target: actor.valid(),
            acting: actor.valid(),
            critic_target: critic.valid(),
            actor,
            critic,
            actor_opt: adam(),
            critic_opt: adam(),
            buffer: ReplayBuffer::new(cfg.buffer_size, obs_dim, act_dim)?,
            rng: StdRng::seed_from_u64(cfg.seed.wrapping_add(1)),
            updates: 0,
            obs_dim,
            act_dim,
            half_range: action_space
                .low()
                .iter()
                .zip(action_space.high())
                .map(|(l, h)| (h - l) / 2.0)
                .collect(),
            device: device.clone(),
            cfg,
        })
    }

    /// The deterministic action (no autodiff, no noise).
    pub fn act(&self, obs: &[f32]) -> Vec<f32> {
        values(
            self.acting
                .forward(tensor2(obs, self.obs_dim, &self.device)),
        )
    }

    /// The acting copy of the actor.
    pub fn actor(&self) -> &DeterministicActor<B::InnerBackend> {
        &self.acting
    }

    /// Stores a transition.
    ///
    /// # Errors
    /// [`AlgoError::Data`] for bad dimensions or values.
    pub fn observe(&mut self, t: Transition<'_>) -> Result<(), AlgoError> {
        self.buffer.push(t)?;
        Ok(())
    }

    /// Updates performed.
    pub fn updates(&self) -> usize {
        self.updates
    }

    /// One TD3 update from a uniform replay batch.
    ///
    /// # Errors
    /// [`AlgoError::Data`] for an empty buffer, [`AlgoError::NonFinite`] if a loss diverges.
    pub fn update(&mut self) -> Result<Td3Stats, AlgoError> {
        let cfg = &self.cfg;
        let batch = self.buffer.sample(cfg.batch_size, None, &mut self.rng)?;
        let n = batch.size;
        let dev = &self.device;
        // Targets on the inner backend.
        let next_obs = tensor2::<B::InnerBackend>(&batch.next_obs, self.obs_dim, dev);
        let noise: Vec<f32> = (0..n * self.act_dim)
            .map(|i| {
                let e: f64 = self.rng.sample(StandardNormal);
                let h = f64::from(self.half_range[i % self.act_dim]);
                (e * cfg.policy_noise * h).clamp(-cfg.noise_clip * h, cfg.noise_clip * h) as f32
            })
            .collect();
        let (low, high) = self.actor_target.bounds(dev);
        let next_a = (self.actor_target.forward(next_obs.clone())
            + tensor2(&noise, self.act_dim, dev))
        .max_pair(low.repeat_dim(0, n))
        .min_pair(high.repeat_dim(0, n));
        let q1t = self
            .critic_target
            .q1
            .forward(next_obs.clone(), next_a.clone());
        let q2t = self.critic_target.q2.forward(next_obs, next_a);
        let not_done: Vec<f32> = batch
            .terminated
            .iter()
            .map(|&t| if t { 0.0 } else { 1.0 })
            .collect();
        let y = tensor2::<B::InnerBackend>(&batch.rewards, 1, dev)
            + q1t.min_pair(q2t) * tensor2(&not_done, 1, dev) * f64::from(cfg.gamma);
        let y = Tensor::<B, 2>::from_inner(y);

        let obs = tensor2::<B>(&batch.obs, self.obs_dim, dev);
        let act = tensor2::<B>(&batch.actions, self.act_dim, dev);
        let q1 = self.critic.q1.forward(obs.clone(), act.clone());
        let q2 = self.critic.q2.forward(obs.clone(), act);
        let q_mean = f64::from(values(q1.clone().mean().inner())[0]);
        let loss = (q1 - y.clone()).powi_scalar(2).mean() + (q2 - y).powi_scalar(2).mean();
        let critic_loss = f64::from(values(loss.clone().inner())[0]);
        if !critic_loss.is_finite() {
            return Err(AlgoError::NonFinite {
                what: "critic loss",
                value: critic_loss,
                update: self.updates,
            });
        }
        let grads = GradientsParams::from_grads(loss.backward(), &self.critic);
        self.critic = self
            .critic_opt
            .step(cfg.critic_lr, self.critic.clone(), grads);
        self.updates += 1;

        let mut actor_loss = None;
        if self.updates.is_multiple_of(cfg.policy_delay) {
            let a = self.actor.forward(obs.clone());
            let loss = -self.critic.q1.forward(obs, a).mean();
            actor_loss = Some(f64::from(values(loss.clone().inner())[0]));
            let grads = GradientsParams::from_grads(loss.backward(), &self.actor);
            self.actor = self.actor_opt.step(cfg.actor_lr, self.actor.clone(), grads);
            self.actor_target =
                polyak_update::<B, _>(self.actor_target.clone(), &self.actor, cfg.tau);
            self.critic_target =
                polyak_update::<B, _>(self.critic_target.clone(), &self.critic, cfg.tau);
            self.acting = self.actor.valid();
        }
        Ok(Td3Stats {
            critic_loss,
            actor_loss,
            q_mean,
        })
    }

    /// Saves the actor: `<stem>.mpk` (burn record) and `<stem>.json` (architecture), each
    /// through a temporary name and a rename.
    ///
    /// # Errors
    /// [`AlgoError::Io`].
    pub fn save_actor(&self, stem: &Path, action_space: &BoxSpace) -> Result<(), AlgoError> {
        save_actor(
            &self.acting,
            stem,
            &ActorSpec {
                obs_dim: self.obs_dim,
                absorbing: false,
                action_low: action_space.low().to_vec(),
                action_high: action_space.high().to_vec(),
                hidden: self.cfg.hidden.clone(),
                activation: Activation::Relu,
                layer_norm: false,
            },
        )
    }

    /// The flat gradient helper is shared with SAM; exposed for tests of gradient plumbing.
    #[doc(hidden)]
    pub fn critic_flat_grads(&self, grads: &GradientsParams) -> FlatGrads {
        FlatGrads::from_grads::<B, _>(&self.critic, grads)
    }
}

/// What [`train_td3`] produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Td3Report {
    /// `(env steps, mean eval return, std)` per evaluation.
    pub evaluations: Vec<(usize, f64, f64)>,
    /// Best mean evaluation return.
    pub best_return: f64,
    /// Where the best actor was saved (`<stem>.mpk`/`.json`).
    pub best_actor: PathBuf,
    /// Where the final actor was saved.
    pub final_actor: PathBuf,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// Trains TD3 on `env` (evaluating on `eval_env`), writing into `run_dir`:
/// `config.json`, `run.json` ([`crate::run::RunInfo`], algorithm `td3`), `metrics.csv` (per
/// evaluation: steps, updates, losses, wall time),
/// `eval.csv` (every evaluation episode), `actor_best.{mpk,json}`, `actor_final.{mpk,json}`.
/// Progress lines go to `log`.
///
/// # Errors
/// [`AlgoError`] from the env, the learner or the file system; [`AlgoError::RunExists`] and
/// [`AlgoError::RunDirInUse`] as for [`crate::train_sam`].
pub fn train_td3<B: AutodiffBackend, E: Env + ?Sized, F: Env + ?Sized>(
    env: &mut E,
    eval_env: &mut F,
    cfg: Td3Config,
    run_dir: &Path,
    device: &B::Device,
    log: &mut dyn FnMut(&str),
) -> Result<Td3Report, AlgoError> {
    // One run per directory, nothing overwritten (`run::remove_run` replaces a run).
    let _lock = crate::run::RunLock::acquire(run_dir)?;
    crate::run::ensure_no_run(run_dir)?;
    let space = env.action_space().clone();
    let obs_dim = env.observation_space().dim();
    let mut agent = Td3::<B>::new(obs_dim, &space, cfg.clone(), device)?;
    write_atomic(
        &run_dir.join("config.json"),
        serde_json::to_string_pretty(&cfg)
            .unwrap_or_default()
            .as_bytes(),
    )?;
    // run.json as every trainer writes it (no demonstrations: TD3 learns from the env reward).
    crate::run::RunInfo::new("td3", &env.spec().id, cfg.seed, 1, cfg.total_steps, None)?
        .with_random_return(env.spec().random_return)
        .with_parallelism(1, 1)
        .save(run_dir)?;
    let open = |name: &str, header: &str| create_csv(run_dir, name, header);
    const HEADER: &str = "steps,updates,episodes,critic_loss,actor_loss,q_mean,eval_return_mean,eval_return_std,wall_seconds,steps_per_second";
    let mut metrics = open("metrics.csv", HEADER)?;
    let mut tb =
        crate::run::tensorboard::TbLog::create_if(cfg.tensorboard, run_dir, HEADER, "steps")?;
    let mut eval_csv = open("eval.csv", crate::files::EVAL_HEADER)?;
    let mut rng = StdRng::seed_from_u64(cfg.seed.wrapping_add(2));
    let start = Instant::now();
    let mut obs = env.reset(Some(cfg.seed))?;
    let mut episodes = 0usize;
    let mut last = Td3Stats::default();
    let mut report = Td3Report {
        evaluations: Vec::new(),
        best_return: f64::NEG_INFINITY,
        best_actor: run_dir.join("actor_best"),
        final_actor: run_dir.join("actor_final"),
        seconds: 0.0,
    };
    for step in 1..=cfg.total_steps {
        let mut action = if step <= cfg.start_steps {
            space.sample(&mut rng)
        } else {
            let mut a = agent.act(&obs);
            for (i, x) in a.iter_mut().enumerate() {
                let h = (space.high()[i] - space.low()[i]) as f64 / 2.0;
                *x += (cfg.expl_noise * h * rng.sample::<f64, _>(StandardNormal)) as f32;
            }
            a
        };
        space.clip(&mut action);
        let s = env.step(&action)?;
        agent.observe(Transition {
            obs: &obs,
            action: &action,
            reward: s.reward as f32,
            next_obs: &s.obs,
            terminated: s.terminated,
            truncated: s.truncated,
        })?;
        obs = if s.done() {
            episodes += 1;
            env.reset(None)?
        } else {
            s.obs
        };
        if step > cfg.batch_size {
            last = agent.update()?;
        }
        if step.is_multiple_of(cfg.eval_every) || step == cfg.total_steps {
            let mut pol = |o: &[f32]| agent.act(o);
            let res = evaluate(
                eval_env,
                &mut pol,
                cfg.eval_episodes,
                cfg.seed.wrapping_add(100 + step as u64),
            )?;
            let rets: Vec<f64> = res.iter().map(|r| r.0).collect();
            let mean = rets.iter().sum::<f64>() / rets.len() as f64;
            let std =
                (rets.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / rets.len() as f64).sqrt();
            for (k, (ret, len)) in res.iter().enumerate() {
                eval_csv.row(format_args!("{},{step},{k},{ret},{len}", cfg.seed))?;
            }
            let secs = start.elapsed().as_secs_f64();
            let row = format!(
                "{step},{},{episodes},{},{},{},{mean},{std},{secs:.3},{:.1}",
                agent.updates(),
                last.critic_loss,
                last.actor_loss.map_or(String::new(), |v| v.to_string()),
                last.q_mean,
                step as f64 / secs
            );
            metrics.row(format_args!("{row}"))?;
            if let Some(tb) = tb.as_mut() {
                tb.metrics_row(&row)?;
                let eps: Vec<(f64, f64)> = res.iter().map(|e| (e.0, e.1 as f64)).collect();
                tb.evaluation(step, &eps)?;
                tb.flush()?;
            }
            metrics.flush()?;
            eval_csv.flush()?;
            report.evaluations.push((step, mean, std));
            if mean > report.best_return {
                report.best_return = mean;
                agent.save_actor(&report.best_actor, &space)?;
            }
            log(&format!(
                "steps {step:>8}/{}  eval return {mean:9.2} +- {std:7.2}  best {:9.2}  {:.0} steps/s",
                cfg.total_steps,
                report.best_return,
                step as f64 / secs
            ));
        }
    }
    agent.save_actor(&report.final_actor, &space)?;
    report.seconds = start.elapsed().as_secs_f64();
    Ok(report)
}
