//! Proportional prioritised experience replay (Schaul et al. 2016) over a [`ReplayBuffer`].

use crate::{Batch, DataError, NStep, ReplayBuffer, SumTree, Transition};
use rand::Rng;

/// A [`ReplayBuffer`] whose sampling probability is `p_i^alpha / sum_j p_j^alpha`.
///
/// New transitions get the largest priority seen so far, so each is likely sampled at least once.
/// Sampling is stratified: the total mass is cut into `batch_size` equal segments and one index
/// is drawn in each. Importance weights are `(N P(i))^-beta`, divided by the largest possible
/// weight `(N P_min)^-beta` so that they lie in `(0, 1]`. The original SAM launcher uses
/// `alpha = 0.3`, `beta = 1.0` and priorities `|td_1 + td_n| + 1e-6`.
///
/// ```
/// use rand::{SeedableRng, rngs::StdRng};
/// use sam_data::{PrioritizedReplay, Transition};
/// let mut per = PrioritizedReplay::new(16, 1, 1, 0.3)?;
/// for t in 0..4 {
///     per.push(Transition { obs: &[t as f32], action: &[0.0], reward: 0.0,
///         next_obs: &[0.0], terminated: false, truncated: false })?;
/// }
/// let mut rng = StdRng::seed_from_u64(0);
/// let batch = per.sample(8, 1.0, None, &mut rng)?;
/// per.update_priorities(&batch.indices, &vec![0.5; 8])?;
/// assert!(batch.weights.iter().all(|w| *w > 0.0 && *w <= 1.0));
/// # Ok::<(), sam_data::DataError>(())
/// ```
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct PrioritizedReplay {
    buffer: ReplayBuffer,
    tree: SumTree,
    raw: Vec<f64>,
    alpha: f64,
    max_priority: f64,
}

impl PrioritizedReplay {
    /// An empty prioritised buffer.
    ///
    /// # Errors
    /// As [`ReplayBuffer::new`], and [`DataError::Invalid`] for `alpha` outside `[0, 1]`.
    pub fn new(
        capacity: usize,
        obs_dim: usize,
        act_dim: usize,
        alpha: f64,
    ) -> Result<Self, DataError> {
        if !(0.0..=1.0).contains(&alpha) {
            return Err(DataError::Invalid {
                name: "alpha",
                value: alpha.to_string(),
                expected: "a priority exponent in [0, 1]",
            });
        }
        Ok(Self {
            buffer: ReplayBuffer::new(capacity, obs_dim, act_dim)?,
            tree: SumTree::new(capacity),
            raw: vec![0.0; capacity],
            alpha,
            max_priority: 1.0,
        })
    }

    /// Checks the internal invariants, for buffers read back from a checkpoint.
    ///
    /// # Errors
    /// [`DataError::Invalid`] naming the first inconsistency.
    pub fn validate(&self) -> Result<(), DataError> {
        self.buffer.validate()?;
        if self.raw.len() != self.buffer.capacity()
            || self.tree.leaves() < self.raw.len()
            || !self.tree.is_consistent()
        {
            return Err(DataError::Invalid {
                name: "priorities",
                value: format!("{} for capacity {}", self.raw.len(), self.buffer.capacity()),
                expected: "one priority per slot (the file is damaged)",
            });
        }
        Ok(())
    }

    /// The underlying buffer.
    pub fn buffer(&self) -> &ReplayBuffer {
        &self.buffer
    }

    /// Stored transitions.
    pub fn len(&self) -> usize {
        self.buffer.len()
    }

    /// Whether nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.buffer.is_empty()
    }

    /// The stored priority `p_i` (before the exponent) of index `i`.
    pub fn priority(&self, i: usize) -> f64 {
        self.raw.get(i).copied().unwrap_or(0.0)
    }

    /// Stores a transition with the maximal priority so far.
    ///
    /// # Errors
    /// As [`ReplayBuffer::push`].
    pub fn push(&mut self, t: Transition<'_>) -> Result<usize, DataError> {
        let i = self.buffer.push(t)?;
        self.raw[i] = self.max_priority;
        self.tree.set(i, self.max_priority.powf(self.alpha));
        Ok(i)
    }

    /// A stratified prioritised batch with importance weights for exponent `beta`.
    ///
    /// # Errors
    /// [`DataError::Empty`], or [`DataError::Invalid`] for `beta` outside `[0, 1]`.
    pub fn sample<R: Rng + ?Sized>(
        &self,
        batch_size: usize,
        beta: f64,
        nstep: Option<NStep>,
        rng: &mut R,
    ) -> Result<Batch, DataError> {
        if self.buffer.is_empty() {
            return Err(DataError::Empty);
        }
        if !(0.0..=1.0).contains(&beta) {
            return Err(DataError::Invalid {
                name: "beta",
                value: beta.to_string(),
                expected: "an importance exponent in [0, 1]",
            });
        }
        let total = self.tree.total();
        let segment = total / batch_size as f64;
        let indices: Vec<usize> = (0..batch_size)
            .map(|k| {
                let mass = segment * (k as f64 + rng.random::<f64>());
                self.tree.find(mass).min(self.buffer.len() - 1)
            })
            .collect();
        let mut batch = self.buffer.gather(&indices, nstep)?;
        let n = self.buffer.len() as f64;
        let max_weight = (n * self.tree.min() / total).powf(-beta);
        batch.weights = indices
            .iter()
            .map(|&i| ((n * self.tree.get(i) / total).powf(-beta) / max_weight) as f32)
            .collect();
        Ok(batch)
    }

    /// Sets the priorities of sampled indices (for example `|td| + 1e-6`).
    ///
    /// # Errors
    /// [`DataError::Dim`] when the lengths differ, [`DataError::Invalid`] for a priority that is
    /// not finite and positive, [`DataError::Index`] for an index that holds nothing. Nothing is
    /// changed on error.
    pub fn update_priorities(
        &mut self,
        indices: &[usize],
        priorities: &[f64],
    ) -> Result<(), DataError> {
        if indices.len() != priorities.len() {
            return Err(DataError::Dim {
                what: "priorities",
                expected: indices.len(),
                got: priorities.len(),
            });
        }
        for (&i, &p) in indices.iter().zip(priorities) {
            if i >= self.buffer.len() {
                return Err(DataError::Index {
                    index: i,
                    len: self.buffer.len(),
                });
            }
            if !(p.is_finite() && p > 0.0) {
                return Err(DataError::Invalid {
                    name: "priority",
                    value: p.to_string(),
                    expected: "finite and > 0",
                });
            }
        }
        for (&i, &p) in indices.iter().zip(priorities) {
            self.raw[i] = p;
            self.tree.set(i, p.powf(self.alpha));
            self.max_priority = self.max_priority.max(p);
        }
        Ok(())
    }
}
