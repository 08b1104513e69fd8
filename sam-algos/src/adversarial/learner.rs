//! The reward seam of SAM's and GAIL's learners: [`RewardLearner`], implemented by the
//! [`Discriminator`], by [`FixedReward`] around any [`RewardModel`] and by the [`StandardReward`]
//! a config picks; scoring transition rows in fixed chunks, and the absorbing state's reward.

use super::*;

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
