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
#[serde(into = "PrioritizedData", try_from = "PrioritizedData")]
pub struct PrioritizedReplay {
    buffer: ReplayBuffer,
    /// Sum and min tree over `raw[i]^alpha`, of [`tree_leaves`] leaves for the rows stored.
    tree: SumTree,
    /// The priority of every stored row (`len` entries).
    raw: Vec<f64>,
    alpha: f64,
    max_priority: f64,
}

/// Leaves of the tree over `len` stored rows of a buffer of `capacity`: 1 024 (or the capacity's
/// power of two, if smaller), doubled as rows arrive. A function of `len` only, so a tree rebuilt
/// from a checkpoint has the same shape, and the same sums bit for bit, as the one it replaces.
fn tree_leaves(len: usize, capacity: usize) -> usize {
    let full = capacity.max(1).next_power_of_two();
    len.max(1).next_power_of_two().clamp(1024.min(full), full)
}

/// A tree of `leaves` leaves holding `raw[i]^alpha`.
fn build_tree(raw: &[f64], alpha: f64, leaves: usize) -> SumTree {
    SumTree::from_leaves(leaves, raw.iter().map(|p| p.powf(alpha)))
}

/// The serialised form of a [`PrioritizedReplay`]: the buffer's filled rows and their
/// priorities; the tree is rebuilt when read back (identical to the one written).
#[derive(serde::Serialize, serde::Deserialize)]
struct PrioritizedData {
    buffer: ReplayBuffer,
    priorities: Vec<f64>,
    alpha: f64,
    max_priority: f64,
}

impl From<PrioritizedReplay> for PrioritizedData {
    fn from(p: PrioritizedReplay) -> Self {
        Self {
            buffer: p.buffer,
            priorities: p.raw,
            alpha: p.alpha,
            max_priority: p.max_priority,
        }
    }
}

impl TryFrom<PrioritizedData> for PrioritizedReplay {
    type Error = DataError;
    fn try_from(d: PrioritizedData) -> Result<Self, DataError> {
        let damaged = |value: String| DataError::Invalid {
            name: "priorities",
            value,
            expected: "one finite, positive priority per stored row (the file is damaged)",
        };
        if d.priorities.len() != d.buffer.len() {
            return Err(damaged(format!(
                "{} for {} rows",
                d.priorities.len(),
                d.buffer.len()
            )));
        }
        if let Some(p) = d.priorities.iter().find(|p| !(p.is_finite() && **p > 0.0)) {
            return Err(damaged(p.to_string()));
        }
        let (alpha, max) = (d.alpha, d.max_priority);
        if !((0.0..=1.0).contains(&alpha) && max.is_finite() && max > 0.0) {
            return Err(damaged(format!("alpha {} max {}", d.alpha, d.max_priority)));
        }
        let leaves = tree_leaves(d.buffer.len(), d.buffer.capacity());
        Ok(Self {
            tree: build_tree(&d.priorities, d.alpha, leaves),
            buffer: d.buffer,
            raw: d.priorities,
            alpha: d.alpha,
            max_priority: d.max_priority,
        })
    }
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
            tree: SumTree::new(tree_leaves(0, capacity)),
            raw: Vec::new(),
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
        if self.raw.len() != self.buffer.len()
            || self.tree.leaves() != tree_leaves(self.buffer.len(), self.buffer.capacity())
            || !self.tree.is_consistent()
        {
            return Err(DataError::Invalid {
                name: "priorities",
                value: format!("{} for {} rows", self.raw.len(), self.buffer.len()),
                expected: "one priority per stored row (the file is damaged)",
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
        if i == self.raw.len() {
            self.raw.push(self.max_priority);
            let leaves = tree_leaves(self.raw.len(), self.buffer.capacity());
            if leaves != self.tree.leaves() {
                // Grown by doubling: rebuilt, with the sums an incremental tree would hold.
                self.tree = build_tree(&self.raw, self.alpha, leaves);
                return Ok(i);
            }
        } else {
            self.raw[i] = self.max_priority;
        }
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
