//! On-policy rollout storage with GAE(lambda) advantages and returns.

use crate::error::{DataError, check_dim};

/// One on-policy step to store.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RolloutStep<'a> {
    /// Observation `s_t`.
    pub obs: &'a [f32],
    /// Action `a_t`.
    pub action: &'a [f32],
    /// Reward `r_t`.
    pub reward: f32,
    /// `V(s_t)` from the value function at collection time.
    pub value: f32,
    /// `log pi(a_t | s_t)` at collection time.
    pub log_prob: f32,
    /// `s_{t+1}` is terminal.
    pub terminated: bool,
    /// The episode was cut after this step (time limit).
    pub truncated: bool,
    /// `V(s_{t+1})` of the final observation, required when `truncated && !terminated`, so that
    /// truncation bootstraps instead of counting as a terminal state.
    pub final_value: Option<f32>,
}

/// A rollout of on-policy steps (one worker's), in collection order, with GAE.
///
/// [`RolloutBuffer::compute_gae`] runs, backwards over `t`:
///
/// ```text
/// next_v, chain = 0,              0   if terminated_t
///                 final_value_t,  0   else if truncated_t   (bootstrap, but a new episode follows)
///                 V_{t+1},        1   otherwise (last_value for the final step)
/// delta_t = r_t + gamma * next_v - V_t
/// A_t     = delta_t + gamma * lambda * chain * A_{t+1}
/// R_t     = A_t + V_t
/// ```
///
/// ```
/// use sam_data::{RolloutBuffer, RolloutStep};
/// let mut buf = RolloutBuffer::new(1, 1)?;
/// for (r, v) in [(1.0, 0.5), (1.0, 0.25)] {
///     buf.push(RolloutStep { obs: &[0.0], action: &[0.0], reward: r, value: v, log_prob: 0.0,
///         terminated: false, truncated: false, final_value: None })?;
/// }
/// buf.compute_gae(0.0, 0.5, 1.0)?; // last_value, gamma, lambda
/// // delta_1 = 1 + 0.5*0 - 0.25 = 0.75; A_1 = 0.75
/// // delta_0 = 1 + 0.5*0.25 - 0.5 = 0.625; A_0 = 0.625 + 0.5*0.75 = 1.0
/// assert_eq!(buf.advantages(), &[1.0, 0.75]);
/// assert_eq!(buf.returns(), &[1.5, 1.0]);
/// # Ok::<(), sam_data::DataError>(())
/// ```
#[derive(Debug, Clone)]
pub struct RolloutBuffer {
    obs_dim: usize,
    act_dim: usize,
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    values: Vec<f32>,
    log_probs: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    final_values: Vec<f32>,
    advantages: Vec<f32>,
    returns: Vec<f32>,
}

impl RolloutBuffer {
    /// An empty rollout buffer.
    ///
    /// # Errors
    /// [`DataError::Invalid`] for zero dimensions.
    pub fn new(obs_dim: usize, act_dim: usize) -> Result<Self, DataError> {
        if obs_dim == 0 || act_dim == 0 {
            return Err(DataError::Invalid {
                name: "obs_dim/act_dim",
                value: format!("{obs_dim}/{act_dim}"),
                expected: "at least 1 each",
            });
        }
        Ok(Self {
            obs_dim,
            act_dim,
            obs: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            values: Vec::new(),
            log_probs: Vec::new(),
            terminated: Vec::new(),
            truncated: Vec::new(),
            final_values: Vec::new(),
            advantages: Vec::new(),
            returns: Vec::new(),
        })
    }

    /// Stored steps.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// Removes every step (keeps the allocations).
    pub fn clear(&mut self) {
        for v in [
            &mut self.obs,
            &mut self.actions,
            &mut self.rewards,
            &mut self.values,
            &mut self.log_probs,
            &mut self.final_values,
            &mut self.advantages,
            &mut self.returns,
        ] {
            v.clear();
        }
        self.terminated.clear();
        self.truncated.clear();
    }

    /// Appends a step.
    ///
    /// # Errors
    /// [`DataError::Dim`] or [`DataError::NonFinite`] for bad vectors or scalars, and
    /// [`DataError::Invalid`] for a truncated, non-terminated step without `final_value`.
    pub fn push(&mut self, s: RolloutStep<'_>) -> Result<(), DataError> {
        check_dim("obs", s.obs, self.obs_dim)?;
        check_dim("action", s.action, self.act_dim)?;
        crate::error::check_finite("reward/value/log_prob", &[s.reward, s.value, s.log_prob])?;
        let final_value = match (s.truncated && !s.terminated, s.final_value) {
            (true, None) => {
                return Err(DataError::Invalid {
                    name: "final_value",
                    value: "None".into(),
                    expected: "V(final observation) for a truncated step, so that it bootstraps",
                });
            }
            (true, Some(v)) => {
                crate::error::check_finite("final_value", &[v])?;
                v
            }
            (false, _) => 0.0,
        };
        self.obs.extend_from_slice(s.obs);
        self.actions.extend_from_slice(s.action);
        self.rewards.push(s.reward);
        self.values.push(s.value);
        self.log_probs.push(s.log_prob);
        self.terminated.push(s.terminated);
        self.truncated.push(s.truncated);
        self.final_values.push(final_value);
        Ok(())
    }

    /// Computes advantages and returns. `last_value` is `V(s_T)` of the observation after the
    /// last stored step (ignored when that step ended its episode).
    ///
    /// # Errors
    /// [`DataError::Invalid`] for `gamma` or `lambda` outside `[0, 1]` or a non-finite
    /// `last_value`; [`DataError::Empty`] for an empty buffer.
    pub fn compute_gae(
        &mut self,
        last_value: f32,
        gamma: f32,
        lambda: f32,
    ) -> Result<(), DataError> {
        for (name, v) in [("gamma", gamma), ("lambda", lambda)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(DataError::Invalid {
                    name,
                    value: v.to_string(),
                    expected: "a value in [0, 1]",
                });
            }
        }
        crate::error::check_finite("last_value", &[last_value])?;
        let n = self.len();
        if n == 0 {
            return Err(DataError::Empty);
        }
        self.advantages = vec![0.0; n];
        self.returns = vec![0.0; n];
        let mut next_adv = 0.0f32;
        for t in (0..n).rev() {
            let (next_v, chain) = if self.terminated[t] {
                (0.0, 0.0)
            } else if self.truncated[t] {
                (self.final_values[t], 0.0)
            } else if t + 1 == n {
                (last_value, 1.0)
            } else {
                (self.values[t + 1], 1.0)
            };
            let delta = self.rewards[t] + gamma * next_v - self.values[t];
            next_adv = delta + gamma * lambda * chain * next_adv;
            self.advantages[t] = next_adv;
            self.returns[t] = next_adv + self.values[t];
        }
        Ok(())
    }

    /// Observations `[len * obs_dim]`.
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }

    /// Actions `[len * act_dim]`.
    pub fn actions(&self) -> &[f32] {
        &self.actions
    }

    /// Rewards.
    pub fn rewards(&self) -> &[f32] {
        &self.rewards
    }

    /// Values at collection time.
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// Log-probabilities at collection time.
    pub fn log_probs(&self) -> &[f32] {
        &self.log_probs
    }

    /// GAE advantages (after [`RolloutBuffer::compute_gae`]).
    pub fn advantages(&self) -> &[f32] {
        &self.advantages
    }

    /// Value targets `A_t + V_t` (after [`RolloutBuffer::compute_gae`]).
    pub fn returns(&self) -> &[f32] {
        &self.returns
    }
}
