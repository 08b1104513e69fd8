//! The environment interface and the time-limit wrapper.

use crate::{BoxSpace, EnvError, EnvSpec};

/// The result of one [`Env::step`], with Gymnasium's semantics.
///
/// `terminated` means the MDP reached a terminal state (value 0 beyond it: do not bootstrap);
/// `truncated` means the episode was cut for an outside reason, normally the time limit
/// (the state is not terminal: bootstrap from `obs`). Both can be true at once.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Observation after the step.
    pub obs: Vec<f32>,
    /// Reward of the transition.
    pub reward: f64,
    /// The new state is terminal.
    pub terminated: bool,
    /// The episode was cut (time limit) without reaching a terminal state.
    pub truncated: bool,
}

impl Step {
    /// Whether the episode is over for either reason: reset before stepping again.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// A reinforcement-learning environment with continuous observations and actions.
///
/// Observations and actions cross this boundary as flat `f32` vectors of lengths
/// `observation_space().dim()` and `action_space().dim()`.
///
/// Seeding follows Gymnasium: `reset(Some(seed))` re-seeds the environment's random generator
/// (used for the initial-state noise); `reset(None)` continues its stream. An environment that was
/// never seeded behaves as if seeded with 0, so every run is reproducible.
///
/// Environments never truncate by themselves: wrap them in [`TimeLimit`].
pub trait Env: Send {
    /// Id, step limit and reward threshold.
    fn spec(&self) -> &EnvSpec;
    /// The space observations lie in.
    fn observation_space(&self) -> &BoxSpace;
    /// The space actions must lie in.
    fn action_space(&self) -> &BoxSpace;
    /// Starts a new episode and returns its first observation.
    ///
    /// # Errors
    /// Implementation-specific, for example an unstable initial state.
    fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f32>, EnvError>;
    /// Applies `action` and advances the environment by one step.
    ///
    /// # Errors
    /// [`EnvError::ActionDim`] for a wrong action length, [`EnvError::NonFiniteAction`] for NaN or
    /// infinite actions, [`EnvError::NeedsReset`] before the first reset,
    /// [`EnvError::Unstable`] when the simulation diverges.
    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError>;
    /// The complete dynamic state (physics, generator, counters), such that
    /// [`Env::restore`] on an env of the same kind continues bit-identically. Used by
    /// checkpoints.
    ///
    /// # Errors
    /// [`EnvError::Unsupported`] unless the environment implements it (the default).
    fn snapshot(&self) -> Result<EnvSnapshot, EnvError> {
        Err(EnvError::Unsupported {
            env: self.spec().id.clone(),
            what: "snapshot",
        })
    }
    /// Restores a state taken by [`Env::snapshot`].
    ///
    /// # Errors
    /// [`EnvError::Snapshot`] for a snapshot of another environment, [`EnvError::Unsupported`]
    /// unless the environment implements it (the default).
    fn restore(&mut self, snapshot: &EnvSnapshot) -> Result<(), EnvError> {
        let _ = snapshot;
        Err(EnvError::Unsupported {
            env: self.spec().id.clone(),
            what: "restore",
        })
    }
}

/// An environment's dynamic state: the env id, real-valued state and integer state (generator
/// words, counters, flags), each wrapper appending its own.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnvSnapshot {
    /// Id of the environment that took it.
    pub env: String,
    /// Real-valued state (for MuJoCo: time, qpos, qvel, act, qacc_warmstart).
    pub reals: Vec<f64>,
    /// Integer state (generator, flags, step counters).
    pub words: Vec<u64>,
}

impl<E: Env + ?Sized> Env for Box<E> {
    fn snapshot(&self) -> Result<EnvSnapshot, EnvError> {
        (**self).snapshot()
    }
    fn restore(&mut self, snapshot: &EnvSnapshot) -> Result<(), EnvError> {
        (**self).restore(snapshot)
    }
    fn spec(&self) -> &EnvSpec {
        (**self).spec()
    }
    fn observation_space(&self) -> &BoxSpace {
        (**self).observation_space()
    }
    fn action_space(&self) -> &BoxSpace {
        (**self).action_space()
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f32>, EnvError> {
        (**self).reset(seed)
    }
    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        (**self).step(action)
    }
}

/// Checks an action against a space: length and finiteness (not the bounds: like MuJoCo,
/// environments clamp controls themselves, and control costs use the raw action).
///
/// # Errors
/// [`EnvError::ActionDim`] or [`EnvError::NonFiniteAction`].
pub fn validate_action(env_id: &str, space: &BoxSpace, action: &[f32]) -> Result<(), EnvError> {
    if action.len() != space.dim() {
        return Err(EnvError::ActionDim {
            env: env_id.to_owned(),
            expected: space.dim(),
            got: action.len(),
        });
    }
    if let Some((index, &value)) = action.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(EnvError::NonFiniteAction { index, value });
    }
    Ok(())
}

/// The returns of `episodes` episodes of a uniformly random policy: actions drawn from the
/// action space by a `StdRng` seeded with `seed`, the env reset with `Some(seed)` for the first
/// episode and `None` after (the procedure of the `rollout` example, which measured every
/// task's [`EnvSpec::random_return`]). An episode that has not ended after its step limit
/// (`max_episode_steps`, or 100 000 steps when the env has none) ends there.
///
/// # Errors
/// The env's errors.
pub fn random_policy_returns(
    env: &mut dyn Env,
    episodes: usize,
    seed: u64,
) -> Result<Vec<f64>, EnvError> {
    use rand::SeedableRng;
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let space = env.action_space().clone();
    let limit = env.spec().max_episode_steps.unwrap_or(100_000);
    let mut out = Vec::with_capacity(episodes.min(1 << 16));
    for episode in 0..episodes {
        env.reset((episode == 0).then_some(seed))?;
        let mut ret = 0.0;
        for _ in 0..limit {
            let step = env.step(&space.sample(&mut rng))?;
            ret += step.reward;
            if step.done() {
                break;
            }
        }
        out.push(ret);
    }
    Ok(out)
}

/// Ends episodes after a fixed number of steps by setting [`Step::truncated`], like Gymnasium's
/// `TimeLimit`. The only source of truncation in sam.
///
/// ```
/// use sam_core::{Env, TimeLimit, testing::PointEnv};
/// let mut env = TimeLimit::new(PointEnv::new(), 3);
/// env.reset(Some(0))?;
/// let a = [0.0_f32];
/// assert!(!env.step(&a)?.truncated);
/// assert!(!env.step(&a)?.truncated);
/// assert!(env.step(&a)?.truncated);
/// # Ok::<(), sam_core::EnvError>(())
/// ```
#[derive(Debug, Clone)]
pub struct TimeLimit<E> {
    inner: E,
    max_steps: usize,
    elapsed: usize,
    spec: EnvSpec,
}

impl<E: Env> TimeLimit<E> {
    /// Wraps `inner` with a limit of `max_steps` steps per episode (recorded in the spec).
    pub fn new(inner: E, max_steps: usize) -> Self {
        let mut spec = inner.spec().clone();
        spec.max_episode_steps = Some(max_steps);
        Self {
            inner,
            max_steps,
            elapsed: 0,
            spec,
        }
    }

    /// Steps taken in the current episode.
    pub fn elapsed_steps(&self) -> usize {
        self.elapsed
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &E {
        &self.inner
    }

    /// The wrapped environment, mutably (for example to inject a state).
    pub fn inner_mut(&mut self) -> &mut E {
        &mut self.inner
    }

    /// Unwraps.
    pub fn into_inner(self) -> E {
        self.inner
    }
}

impl<E: Env> Env for TimeLimit<E> {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    fn observation_space(&self) -> &BoxSpace {
        self.inner.observation_space()
    }
    fn action_space(&self) -> &BoxSpace {
        self.inner.action_space()
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f32>, EnvError> {
        self.elapsed = 0;
        self.inner.reset(seed)
    }
    fn snapshot(&self) -> Result<EnvSnapshot, EnvError> {
        let mut s = self.inner.snapshot()?;
        s.words.push(self.elapsed as u64);
        Ok(s)
    }
    fn restore(&mut self, snapshot: &EnvSnapshot) -> Result<(), EnvError> {
        let mut inner = snapshot.clone();
        let elapsed = inner.words.pop().ok_or_else(|| EnvError::Snapshot {
            env: self.spec.id.clone(),
            detail: "no TimeLimit step counter".into(),
        })?;
        self.inner.restore(&inner)?;
        self.elapsed = elapsed as usize;
        Ok(())
    }
    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        let mut step = self.inner.step(action)?;
        self.elapsed += 1;
        if self.elapsed >= self.max_steps {
            step.truncated = true;
        }
        Ok(step)
    }
}
