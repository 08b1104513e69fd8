//! A SAM worker's interaction side: its env, seed, replay memory (with its own priorities and
//! importance weights), parameter-noise copy of the actor and OU process.
//!
//! The paper's W workers differ only in what they collect: their networks are identical at all
//! times. So a collector holds no networks of its own but the perturbed acting copy; the
//! [`super::SamLearner`] owns the one set of networks and updates it on the collectors' stacked
//! sub-batches.

use super::SamConfig;
use crate::AlgoError;
use crate::absorbing::{absorbing_state, widen};
use crate::nn::{DeterministicActor, tensor2, values};
use crate::noise::{AdaptiveParamNoise, OuNoise};
use crate::normalize::ObsNormalizer;
use burn::tensor::backend::Backend;
use rand::SeedableRng;
use rand_chacha::ChaCha12Rng;
use sam_core::PerturbablePolicy;
use sam_core::{BoxSpace, Env, EnvError};
use sam_data::{PrioritizedReplay, Transition};

/// One worker's env interaction state (see the module docs), acting with a perturbed copy of
/// an actor of type `P` (the paper's by default).
pub struct Collector<B: Backend, P = DeterministicActor<B>> {
    rank: usize,
    seed: u64,
    env: Box<dyn Env>,
    obs: Vec<f32>,
    pub(crate) replay: PrioritizedReplay,
    pub(crate) ou: OuNoise,
    pub(crate) perturbed: P,
    // ChaCha12 is StdRng's algorithm (same stream from the same seed) with an exposed position,
    // so that checkpoints can save it.
    pub(crate) rng: ChaCha12Rng,
    /// The discriminator's draws (its batches, label smoothing, penalty interpolates): stream
    /// 1 of the same seed, apart from `rng`'s stream 0 so that the discriminator can train
    /// while the actor-critic samples (`SamLearner::train_step`).
    pub(crate) disc_rng: ChaCha12Rng,
    new_obs: Vec<f32>,
    device: B::Device,
    /// Discriminator rewards of stored transitions, valid where `reward_stamp` equals the
    /// learner's current discriminator version (0: never valid).
    pub(crate) reward_cache: Vec<f32>,
    pub(crate) reward_stamp: Vec<u64>,
    /// Replay slots its rollouts filled since the learner last took them
    /// ([`Collector::take_fresh`]): the rows to score at collection time when rewards are
    /// stored rather than re-scored.
    fresh: Vec<usize>,
    /// Return and length of the exploration episode under way (env rewards).
    pub(crate) episode: (f64, usize),
    /// The noise schedule's factor on both exploration noises (`noise_schedule`; 1 at the
    /// paper's constant schedule), set by the learner before each rollout.
    pub(crate) noise_scale: f64,
    /// `(return, length)` of the exploration episodes finished since the last
    /// [`Collector::take_episodes`].
    finished: Vec<(f64, usize)>,
}

/// The reward-cache stamp of a reward stored at collection time (`rescore_rewards = false`):
/// valid whatever the discriminator's version.
pub(crate) const STORED_REWARD: u64 = u64::MAX;

impl<B: Backend, P: PerturbablePolicy<B> + Clone> Collector<B, P> {
    /// Collector `rank` (global over all threads and processes) on `env`, seeded
    /// `cfg.seed + 1_000_000 * rank`, acting with `acting` until its first perturbation. The
    /// env is not reset yet ([`Collector::start`]).
    ///
    /// # Errors
    /// [`AlgoError::Data`] for a bad buffer size.
    pub fn new(
        rank: usize,
        env: Box<dyn Env>,
        acting: &P,
        cfg: &SamConfig,
        device: &B::Device,
    ) -> Result<Self, AlgoError> {
        let obs_dim = env.observation_space().dim();
        let act_dim = env.action_space().dim();
        let seed = cfg.seed.wrapping_add(1_000_000 * rank as u64);
        Ok(Self {
            rank,
            seed,
            env,
            obs: Vec::new(),
            replay: PrioritizedReplay::new(
                cfg.buffer_size,
                cfg.net_obs_dim(obs_dim),
                act_dim,
                cfg.per_alpha,
            )?,
            ou: OuNoise::new(act_dim, cfg.ou_sigma, cfg.ou_theta, cfg.ou_dt),
            perturbed: acting.clone(),
            rng: ChaCha12Rng::seed_from_u64(seed),
            disc_rng: {
                let mut r = ChaCha12Rng::seed_from_u64(seed);
                r.set_stream(1);
                r
            },
            new_obs: Vec::new(),
            device: device.clone(),
            reward_cache: Vec::new(),
            reward_stamp: Vec::new(),
            episode: (0.0, 0),
            finished: Vec::new(),
            fresh: Vec::new(),
            noise_scale: 1.0,
        })
    }

    /// This collector's global rank.
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// The seed of its env's first reset and of its generator.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Its env.
    pub fn env(&self) -> &dyn Env {
        self.env.as_ref()
    }

    /// The observation it acts on next.
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }

    /// Its replay memory.
    pub fn replay(&self) -> &PrioritizedReplay {
        &self.replay
    }

    /// Stores a transition collected elsewhere (e.g. to pre-fill the replay memory); rollouts
    /// store their own. Its observations are as wide as the networks' input
    /// ([`SamConfig::net_obs_dim`]: with `absorbing_states`, indicator included).
    ///
    /// # Errors
    /// [`AlgoError::Data`] for wrong dimensions.
    pub fn store(&mut self, t: Transition<'_>) -> Result<(), AlgoError> {
        self.push(t).map(|_| ())
    }

    fn push(&mut self, t: Transition<'_>) -> Result<usize, AlgoError> {
        let i = self.replay.push(t)?;
        // A new transition in slot `i`: its cached reward (if any) was another's.
        if let Some(stamp) = self.reward_stamp.get_mut(i) {
            *stamp = 0;
        }
        Ok(i)
    }

    /// Starts the first episode (reset seeded with [`Collector::seed`]) and draws the first
    /// perturbation.
    ///
    /// # Errors
    /// Env failures.
    pub fn start(
        &mut self,
        acting: &P,
        noise: &AdaptiveParamNoise,
        cfg: &SamConfig,
    ) -> Result<(), AlgoError> {
        self.obs = self.env.reset(Some(self.seed))?;
        self.reset_noise(acting, noise, cfg);
        Ok(())
    }

    /// Restores the env and the observation to act on (from a checkpoint).
    pub(crate) fn restore_env(
        &mut self,
        snapshot: &sam_core::EnvSnapshot,
        obs: Vec<f32>,
    ) -> Result<(), AlgoError> {
        self.env.restore(snapshot)?;
        self.obs = obs;
        Ok(())
    }

    /// Re-draws the parameter perturbation of `acting` and resets the OU process (at episode
    /// starts). The perturbation's std is the adapted one times the noise schedule's factor.
    pub fn reset_noise(&mut self, acting: &P, noise: &AdaptiveParamNoise, cfg: &SamConfig) {
        self.ou.reset();
        if cfg.param_noise_std > 0.0 {
            self.perturbed = acting.perturbed(noise.std * self.noise_scale, &mut self.rng);
        }
    }

    /// The exploring action: perturbed actor plus OU noise, clipped to the action box.
    fn act_explore(
        &mut self,
        acting: &P,
        obs_norm: Option<&ObsNormalizer>,
        space: &BoxSpace,
        cfg: &SamConfig,
    ) -> Vec<f32> {
        let o = if cfg.absorbing_states {
            widen(&self.obs, self.obs.len())
        } else {
            self.obs.clone()
        };
        let width = o.len();
        let o = match obs_norm {
            Some(n) => n.normalized(&o),
            None => o,
        };
        let net = if cfg.param_noise_std > 0.0 {
            &self.perturbed
        } else {
            acting
        };
        let mut a = values(net.act(tensor2(&o, width, &self.device)));
        if cfg.ou_sigma > 0.0 {
            self.ou
                .apply_scaled(&mut a, self.noise_scale, &mut self.rng);
        }
        space.clip(&mut a);
        a
    }

    /// `cfg.rollout_steps` env steps with the exploring actor, each stored in the replay memory;
    /// the observations acted on are kept for the shared statistics ([`Collector::take_new_obs`]).
    /// A diverged simulation ends its episode and stores nothing of the failing step. With
    /// `absorbing_states` a terminating step stores the absorbing state as its next observation,
    /// not terminal, and then the absorbing transition `(s_a, 0, s_a)` (reward 0, ending the
    /// stored episode like a time limit; it is not an interaction).
    ///
    /// # Errors
    /// Env and buffer failures.
    pub fn rollout(
        &mut self,
        acting: &P,
        obs_norm: Option<&ObsNormalizer>,
        noise: &AdaptiveParamNoise,
        cfg: &SamConfig,
    ) -> Result<(), AlgoError> {
        let space = self.env.action_space().clone();
        for _ in 0..cfg.rollout_steps {
            let action = self.act_explore(acting, obs_norm, &space, cfg);
            let step = match self.env.step(&action) {
                Ok(s) => s,
                Err(EnvError::Unstable { .. }) => {
                    self.obs = self.env.reset(None)?;
                    self.episode = (0.0, 0);
                    self.reset_noise(acting, noise, cfg);
                    continue;
                }
                Err(e) => return Err(e.into()),
            };
            let obs = std::mem::take(&mut self.obs);
            if cfg.absorbing_states {
                self.push_absorbing(&obs, &action, &step)?;
            } else {
                let slot = self.push(Transition {
                    obs: &obs,
                    action: &action,
                    reward: step.reward as f32,
                    next_obs: &step.obs,
                    terminated: step.terminated,
                    truncated: step.truncated,
                })?;
                self.fresh.push(slot);
            }
            self.episode.0 += step.reward;
            self.episode.1 += 1;
            self.obs = obs;
            self.new_obs.extend_from_slice(&self.obs);
            self.obs = if step.done() {
                self.finished.push(std::mem::take(&mut self.episode));
                self.reset_noise(acting, noise, cfg);
                self.env.reset(None)?
            } else {
                step.obs
            };
        }
        Ok(())
    }

    /// Stores one env step in the absorbing layout (see [`Collector::rollout`]).
    fn push_absorbing(
        &mut self,
        obs: &[f32],
        action: &[f32],
        step: &sam_core::Step,
    ) -> Result<(), AlgoError> {
        let d = obs.len();
        let o = widen(obs, d);
        let (next, truncated) = if step.terminated {
            (absorbing_state(d), false)
        } else {
            (widen(&step.obs, d), step.truncated)
        };
        let slot = self.push(Transition {
            obs: &o,
            action,
            reward: step.reward as f32,
            next_obs: &next,
            terminated: false,
            truncated,
        })?;
        self.fresh.push(slot);
        if step.terminated {
            let slot = self.push(Transition {
                obs: &next,
                action: &vec![0.0; action.len()],
                reward: 0.0,
                next_obs: &next,
                terminated: false,
                truncated: true,
            })?;
            self.fresh.push(slot);
        }
        Ok(())
    }

    /// `(return, length)` of the exploration episodes (noisy actor, env reward) finished since
    /// the last call; an episode ended by a diverged simulation is not counted.
    pub fn take_episodes(&mut self) -> Vec<(f64, usize)> {
        std::mem::take(&mut self.finished)
    }

    /// Forgets every cached reward (after its replay memory was replaced).
    pub(crate) fn clear_reward_cache(&mut self) {
        self.reward_stamp.iter_mut().for_each(|s| *s = 0);
    }

    /// Sizes the reward cache to the replay memory's capacity (all entries invalid) if it is not.
    pub(crate) fn ensure_reward_cache(&mut self) {
        // One entry per stored row (slots are always below the replay's length), grown with the
        // replay rather than sized to its capacity.
        let n = self.replay.len();
        if self.reward_stamp.len() < n {
            self.reward_stamp.resize(n, 0);
            self.reward_cache.resize(n, 0.0);
        }
    }

    /// The replay slots filled by rollouts since the last call, oldest first (a slot filled
    /// twice appears twice).
    pub(crate) fn take_fresh(&mut self) -> Vec<usize> {
        std::mem::take(&mut self.fresh)
    }

    /// The stored reward of each filled replay slot (`NaN` where none is stored), for
    /// checkpoints when rewards are stored rather than re-scored.
    pub(crate) fn stored_rewards(&self) -> Vec<f32> {
        (0..self.replay.buffer().len())
            .map(|i| match self.reward_stamp.get(i) {
                Some(&STORED_REWARD) => self.reward_cache[i],
                _ => f32::NAN,
            })
            .collect()
    }

    /// Restores [`Collector::stored_rewards`] (after the replay memory they belong to).
    pub(crate) fn restore_stored_rewards(&mut self, rewards: &[f32]) {
        self.ensure_reward_cache();
        for (i, &r) in rewards.iter().enumerate().take(self.reward_cache.len()) {
            if r.is_finite() {
                self.reward_cache[i] = r;
                self.reward_stamp[i] = STORED_REWARD;
            }
        }
    }

    /// The observations acted on since the last call.
    pub fn take_new_obs(&mut self) -> Vec<f32> {
        std::mem::take(&mut self.new_obs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::{Activation, Init};
    use sam_core::Policy;
    use sam_core::TimeLimit;
    use sam_core::testing::Countdown;

    type B = crate::Cpu;

    /// The replay slots a collector fills in `steps` env steps of `env`, as
    /// `(obs, action == 0, reward, next_obs, terminated, truncated)`.
    #[allow(clippy::type_complexity)]
    fn stored(
        env: Box<dyn Env>,
        absorbing: bool,
        steps: usize,
    ) -> Vec<(Vec<f32>, bool, f32, Vec<f32>, bool, bool)> {
        let dev = Default::default();
        let cfg = SamConfig {
            absorbing_states: absorbing,
            rollout_steps: steps,
            buffer_size: 64,
            ..SamConfig::default()
        };
        let space = env.action_space().clone();
        let actor = DeterministicActor::<B>::new(
            cfg.net_obs_dim(2),
            &space,
            &[8],
            Activation::Relu,
            false,
            Init::Default,
            &dev,
        );
        let noise = AdaptiveParamNoise::new(0.2, 0.2);
        let mut c = Collector::new(0, env, &actor, &cfg, &dev).unwrap();
        c.start(&actor, &noise, &cfg).unwrap();
        c.rollout(&actor, None, &noise, &cfg).unwrap();
        assert_eq!(
            c.take_new_obs().len(),
            2 * steps,
            "statistics see env rows only"
        );
        let buf = c.replay().buffer();
        (0..buf.len())
            .map(|i| {
                let t = buf.get(i).unwrap();
                let zero = t.action.iter().all(|&a| a == 0.0);
                let (o, n) = (t.obs.to_vec(), t.next_obs.to_vec());
                (o, zero, t.reward, n, t.terminated, t.truncated)
            })
            .collect()
    }

    /// The noise schedule's factor scales both exploration noises: at 0 the stored actions are
    /// exactly the actor's own (clipped), at 1 (the paper's constant schedule) they are not; at
    /// 0.5 the random stream is the same as at 1 (the same episode ends, the same draws).
    #[test]
    fn the_noise_scale_scales_both_exploration_noises() {
        let dev = Default::default();
        let cfg = SamConfig {
            rollout_steps: 12,
            buffer_size: 64,
            ..SamConfig::default()
        };
        let env = || -> Box<dyn Env> { Box::new(TimeLimit::new(Countdown::new(100), 5)) };
        let space = env().action_space().clone();
        // Weights drawn now (`with_rng`): `new`'s lazily initialised parameters would be drawn
        // anew in each perturbed copy.
        let actor = DeterministicActor::<B>::with_rng(
            cfg.net_obs_dim(2),
            &space,
            &[8],
            Activation::Tanh,
            false,
            Init::HeNormal,
            &dev,
            &mut rand::rngs::StdRng::seed_from_u64(5),
        );
        let noise = AdaptiveParamNoise::new(0.2, 0.2);
        let run = |cfg: &SamConfig, scale: f64| {
            let mut c = Collector::new(0, env(), &actor, cfg, &dev).unwrap();
            c.noise_scale = scale;
            c.start(&actor, &noise, cfg).unwrap();
            c.rollout(&actor, None, &noise, cfg).unwrap();
            let buf = c.replay().buffer();
            let rows: Vec<(Vec<f32>, Vec<f32>)> = (0..buf.len())
                .map(|i| {
                    let t = buf.get(i).unwrap();
                    (t.obs.to_vec(), t.action.to_vec())
                })
                .collect();
            (rows, c.rng.clone())
        };
        let own = |obs: &[f32]| {
            let mut a = values(actor.act(tensor2(obs, obs.len(), &dev)));
            space.clip(&mut a);
            a
        };
        let (quiet, _) = run(&cfg, 0.0);
        assert_eq!(quiet.len(), 12);
        for (obs, act) in &quiet {
            assert_eq!(act, &own(obs), "no noise at scale 0");
        }
        let (full, rng_full) = run(&cfg, 1.0);
        let (_, rng_half) = run(&cfg, 0.5);
        assert!(full.iter().all(|(o, a)| a != &own(o)), "noise at scale 1");
        assert_eq!(rng_full, rng_half, "the same draws whatever the scale");
        // OU noise alone: at half the scale, exactly half the offset from the actor's action.
        let ou_only = SamConfig {
            param_noise_std: 0.0,
            ..cfg.clone()
        };
        let ((full, _), (half, _)) = (run(&ou_only, 1.0), run(&ou_only, 0.5));
        let mut compared = 0;
        for ((o, a), (_, b)) in full.iter().zip(&half) {
            let m = own(o);
            for k in 0..m.len() {
                let unclipped = |x: f32| x.abs() < 1.0 - 1e-3;
                if unclipped(a[k]) && unclipped(b[k]) && unclipped(m[k]) {
                    assert!(
                        (b[k] - m[k] - 0.5 * (a[k] - m[k])).abs() < 1e-5,
                        "{a:?} {b:?} {m:?}"
                    );
                    compared += 1;
                }
            }
        }
        assert!(compared > 6, "most actions are inside the box");
    }

    #[test]
    fn a_terminating_step_enters_the_absorbing_state_and_loops_once() {
        let s = stored(Box::new(Countdown::new(2)), true, 3);
        assert_eq!(s.len(), 4, "3 env steps and 1 absorbing transition");
        assert_eq!(s[0].0, vec![0.0, 0.0, 0.0]);
        assert_eq!((s[0].2, s[0].3.clone()), (1.0, vec![1.0, -1.0, 0.0]));
        assert!(!s[0].4 && !s[0].5);
        // The terminating step: next observation absorbing, not terminal.
        assert_eq!(s[1].0, vec![1.0, -1.0, 0.0]);
        assert_eq!((s[1].2, s[1].3.clone()), (2.0, vec![0.0, 0.0, 1.0]));
        assert!(!s[1].4 && !s[1].5);
        // The absorbing transition: zero action, reward 0, ends the stored episode.
        assert_eq!(
            s[2],
            (
                vec![0.0, 0.0, 1.0],
                true,
                0.0,
                vec![0.0, 0.0, 1.0],
                false,
                true
            )
        );
        // The next episode starts over.
        assert_eq!(s[3].0, vec![0.0, 0.0, 0.0]);

        // Without absorbing states the terminating step is terminal.
        let s = stored(Box::new(Countdown::new(2)), false, 3);
        assert_eq!(s.len(), 3);
        assert_eq!(s[1].3, vec![2.0, -2.0]);
        assert!(s[1].4 && !s[1].5);
    }

    #[test]
    fn a_time_limit_does_not_enter_the_absorbing_state() {
        let s = stored(Box::new(TimeLimit::new(Countdown::new(9), 2)), true, 3);
        assert_eq!(s.len(), 3);
        assert_eq!(s[1].3, vec![2.0, -2.0, 0.0]);
        assert!(!s[1].4 && s[1].5, "cut by the time limit, bootstrapped");
        let is_absorbing = crate::absorbing::is_absorbing;
        assert!(s.iter().all(|t| !is_absorbing(&t.0) && !is_absorbing(&t.3)));
    }
}
