//! Fixed-capacity replay memory with uniform sampling and n-step targets computed at sample time.

use crate::error::{DataError, check_dim};
use rand::Rng;

/// One transition to store. Slices are copied into the buffer's flat storage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition<'a> {
    /// Observation `s_t`.
    pub obs: &'a [f32],
    /// Action `a_t`.
    pub action: &'a [f32],
    /// Reward `r_t`.
    pub reward: f32,
    /// Observation `s_{t+1}` (for a truncated step: the final observation, not the next reset's).
    pub next_obs: &'a [f32],
    /// `s_{t+1}` is terminal: no bootstrapping beyond it.
    pub terminated: bool,
    /// The episode was cut here (time limit); `s_{t+1}` is not terminal.
    pub truncated: bool,
}

/// Options of the n-step targets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NStep {
    /// Lookahead length `n >= 1` (SAM: 96).
    pub n: usize,
    /// Discount factor in `[0, 1]`.
    pub gamma: f32,
}

impl NStep {
    /// Checked options.
    ///
    /// # Errors
    /// [`DataError::Invalid`] if `n == 0` or `gamma` is outside `[0, 1]`.
    pub fn new(n: usize, gamma: f32) -> Result<Self, DataError> {
        if n == 0 {
            return Err(DataError::Invalid {
                name: "n",
                value: n.to_string(),
                expected: "at least 1",
            });
        }
        if !(0.0..=1.0).contains(&gamma) {
            return Err(DataError::Invalid {
                name: "gamma",
                value: gamma.to_string(),
                expected: "a discount in [0, 1]",
            });
        }
        Ok(Self { n, gamma })
    }
}

/// n-step targets of a sampled batch, row-aligned with [`Batch`].
#[derive(Debug, Clone, PartialEq)]
pub struct NStepBatch {
    /// `sum_{i<k} gamma^i r_{t+i}`.
    pub returns: Vec<f32>,
    /// `s_{t+k}`, the observation to bootstrap from, `[batch * obs_dim]`.
    pub next_obs: Vec<f32>,
    /// `gamma^k * (1 - terminated_{t+k-1})`: multiply the bootstrap value by this.
    pub discounts: Vec<f32>,
    /// `k`, the number of rewards summed (`1..=n`).
    pub steps: Vec<usize>,
}

/// A sampled batch in flat row-major storage.
///
/// # Shapes
/// `obs` and `next_obs` are `[size * obs_dim]`, `actions` `[size * act_dim]`, everything else
/// `[size]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    /// Number of rows.
    pub size: usize,
    /// Observation width.
    pub obs_dim: usize,
    /// Action width.
    pub act_dim: usize,
    /// Buffer index of each row (for priority updates).
    pub indices: Vec<usize>,
    /// Observations.
    pub obs: Vec<f32>,
    /// Actions.
    pub actions: Vec<f32>,
    /// Rewards.
    pub rewards: Vec<f32>,
    /// Next observations.
    pub next_obs: Vec<f32>,
    /// Terminated flags.
    pub terminated: Vec<bool>,
    /// Truncated flags.
    pub truncated: Vec<bool>,
    /// n-step targets, when asked for.
    pub nstep: Option<NStepBatch>,
    /// Importance-sampling weights (all 1 for uniform sampling).
    pub weights: Vec<f32>,
}

/// A ring buffer of transitions over flat `f32` storage.
///
/// `terminated` and `truncated` are stored separately, so that targets bootstrap through
/// time-limit truncations and stop only at true terminal states.
///
/// # n-step window
/// For a sampled index `t`, the window takes rewards `r_t, r_{t+1}, ...` (following the ring
/// forward, wrapping from the last slot to slot 0) and stops after `k` transitions when the first
/// of these happens: `k == n`; transition `t+k-1` ended its episode (terminated *or* truncated);
/// transition `t+k-1` is the newest one stored (the still-open current episode — the window
/// is shortened rather than reading slots that are not written yet or hold the oldest data).
/// It bootstraps from `next_obs` of transition `t+k-1` with discount `gamma^k`, times 0 if that
/// transition terminated. Because the ring always holds a contiguous stretch of history ending
/// at the newest transition, a window never crosses the write position, so it never mixes old and
/// new data.
///
/// ```
/// use sam_data::{NStep, ReplayBuffer, Transition};
/// let mut buf = ReplayBuffer::new(8, 1, 1)?;
/// for t in 0..3 {
///     buf.push(Transition { obs: &[t as f32], action: &[0.0], reward: 1.0,
///         next_obs: &[t as f32 + 1.0], terminated: t == 2, truncated: false })?;
/// }
/// let b = buf.gather(&[0], Some(NStep::new(5, 0.5)?))?;
/// let n = b.nstep.unwrap();
/// assert_eq!(n.returns, vec![1.0 + 0.5 + 0.25]); // stops at the terminal step
/// assert_eq!(n.discounts, vec![0.0]);
/// # Ok::<(), sam_data::DataError>(())
/// ```
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(into = "ReplayData", try_from = "ReplayData")]
pub struct ReplayBuffer {
    capacity: usize,
    obs_dim: usize,
    act_dim: usize,
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    next_obs: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    len: usize,
    head: usize,
}

/// The serialised form of a [`ReplayBuffer`]: only the filled rows (until the ring is full they
/// are the first `len`), which is also all the buffer holds in memory: a file read back never
/// allocates more than it contains.
#[derive(serde::Serialize, serde::Deserialize)]
struct ReplayData {
    capacity: usize,
    obs_dim: usize,
    act_dim: usize,
    len: usize,
    head: usize,
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    next_obs: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
}

impl From<ReplayBuffer> for ReplayData {
    fn from(b: ReplayBuffer) -> Self {
        let n = b.len;
        let (od, ad) = (b.obs_dim, b.act_dim);
        let mut obs = b.obs;
        obs.truncate(n * od);
        let mut actions = b.actions;
        actions.truncate(n * ad);
        let mut rewards = b.rewards;
        rewards.truncate(n);
        let mut next_obs = b.next_obs;
        next_obs.truncate(n * od);
        let mut terminated = b.terminated;
        terminated.truncate(n);
        let mut truncated = b.truncated;
        truncated.truncate(n);
        Self {
            capacity: b.capacity,
            obs_dim: od,
            act_dim: ad,
            len: n,
            head: b.head,
            obs,
            actions,
            rewards,
            next_obs,
            terminated,
            truncated,
        }
    }
}

impl TryFrom<ReplayData> for ReplayBuffer {
    type Error = DataError;
    fn try_from(d: ReplayData) -> Result<Self, DataError> {
        let (c, od, ad, n) = (d.capacity, d.obs_dim, d.act_dim, d.len);
        let consistent = n <= c
            && (n == c || d.head == n)
            && d.obs.len() == n * od
            && d.actions.len() == n * ad
            && d.rewards.len() == n
            && d.next_obs.len() == n * od
            && d.terminated.len() == n
            && d.truncated.len() == n;
        if !consistent || c == 0 || od == 0 || ad == 0 || d.head >= c {
            return Err(DataError::Invalid {
                name: "replay buffer",
                value: format!("{n} rows of capacity {c}"),
                expected: "a buffer written by ReplayBuffer (the file is damaged)",
            });
        }
        Ok(Self {
            capacity: c,
            obs_dim: od,
            act_dim: ad,
            obs: d.obs,
            actions: d.actions,
            rewards: d.rewards,
            next_obs: d.next_obs,
            terminated: d.terminated,
            truncated: d.truncated,
            len: n,
            head: d.head,
        })
    }
}

impl ReplayBuffer {
    /// An empty buffer. Storage grows with the rows stored (by doubling, never beyond the
    /// capacity), so a large capacity costs nothing until it is used.
    ///
    /// # Errors
    /// [`DataError::Invalid`] for a zero capacity or zero dimensions.
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Result<Self, DataError> {
        for (name, v) in [
            ("capacity", capacity),
            ("obs_dim", obs_dim),
            ("act_dim", act_dim),
        ] {
            if v == 0 {
                return Err(DataError::Invalid {
                    name,
                    value: "0".into(),
                    expected: "at least 1",
                });
            }
        }
        Ok(Self {
            capacity,
            obs_dim,
            act_dim,
            obs: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            next_obs: Vec::new(),
            terminated: Vec::new(),
            truncated: Vec::new(),
            len: 0,
            head: 0,
        })
    }

    /// Checks the internal invariants (array lengths, counters), for buffers read back from a
    /// checkpoint.
    ///
    /// # Errors
    /// [`DataError::Invalid`] naming the first inconsistency.
    pub fn validate(&self) -> Result<(), DataError> {
        let (c, n) = (self.capacity, self.len);
        let checks = [
            ("obs", self.obs.len() == n * self.obs_dim),
            ("actions", self.actions.len() == n * self.act_dim),
            ("rewards", self.rewards.len() == n),
            ("next_obs", self.next_obs.len() == n * self.obs_dim),
            ("terminated", self.terminated.len() == n),
            ("truncated", self.truncated.len() == n),
            ("len", n <= c),
            ("head", self.head < c.max(1) && (n == c || self.head == n)),
        ];
        for (name, ok) in checks {
            if !ok {
                return Err(DataError::Invalid {
                    name,
                    value: "inconsistent".into(),
                    expected: "a buffer written by ReplayBuffer (the file is damaged)",
                });
            }
        }
        Ok(())
    }

    /// Maximum number of transitions.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Stored transitions.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Observation width.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action width.
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    /// Index of the newest transition, if any.
    pub fn newest(&self) -> Option<usize> {
        (self.len > 0).then(|| (self.head + self.capacity - 1) % self.capacity)
    }

    /// Stores a transition, overwriting the oldest when full; returns its index.
    ///
    /// # Errors
    /// [`DataError::Dim`] for wrong lengths, [`DataError::NonFinite`] for NaN or infinite values;
    /// nothing is stored then.
    pub fn push(&mut self, t: Transition<'_>) -> Result<usize, DataError> {
        check_dim("obs", t.obs, self.obs_dim)?;
        check_dim("action", t.action, self.act_dim)?;
        check_dim("next_obs", t.next_obs, self.obs_dim)?;
        if !t.reward.is_finite() {
            return Err(DataError::NonFinite {
                what: "reward",
                index: 0,
                value: f64::from(t.reward),
            });
        }
        let i = self.head;
        let (o, a) = (self.obs_dim, self.act_dim);
        if self.len < self.capacity {
            // Still filling (then `head == len`): rows are appended, the storage growing by
            // doubling up to the capacity exactly.
            if self.rewards.len() == self.rewards.capacity() {
                let more = self.len.max(1024).min(self.capacity - self.len);
                self.obs.reserve_exact(more * o);
                self.actions.reserve_exact(more * a);
                self.next_obs.reserve_exact(more * o);
                self.rewards.reserve_exact(more);
                self.terminated.reserve_exact(more);
                self.truncated.reserve_exact(more);
            }
            self.obs.extend_from_slice(t.obs);
            self.actions.extend_from_slice(t.action);
            self.next_obs.extend_from_slice(t.next_obs);
            self.rewards.push(t.reward);
            self.terminated.push(t.terminated);
            self.truncated.push(t.truncated);
        } else {
            self.obs[i * o..(i + 1) * o].copy_from_slice(t.obs);
            self.actions[i * a..(i + 1) * a].copy_from_slice(t.action);
            self.next_obs[i * o..(i + 1) * o].copy_from_slice(t.next_obs);
            self.rewards[i] = t.reward;
            self.terminated[i] = t.terminated;
            self.truncated[i] = t.truncated;
        }
        self.head = (self.head + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        Ok(i)
    }

    /// The transition stored at `index`.
    ///
    /// # Errors
    /// [`DataError::Index`] if nothing is stored there.
    pub fn get(&self, index: usize) -> Result<Transition<'_>, DataError> {
        self.check_index(index)?;
        let (o, a) = (self.obs_dim, self.act_dim);
        Ok(Transition {
            obs: &self.obs[index * o..(index + 1) * o],
            action: &self.actions[index * a..(index + 1) * a],
            reward: self.rewards[index],
            next_obs: &self.next_obs[index * o..(index + 1) * o],
            terminated: self.terminated[index],
            truncated: self.truncated[index],
        })
    }

    fn check_index(&self, index: usize) -> Result<(), DataError> {
        // Slots 0..len are written (the ring fills from slot 0).
        if index >= self.len {
            return Err(DataError::Index {
                index,
                len: self.len,
            });
        }
        Ok(())
    }

    /// Draws `batch_size` indices uniformly with replacement.
    ///
    /// # Errors
    /// [`DataError::Empty`].
    pub fn sample_indices<R: Rng + ?Sized>(
        &self,
        batch_size: usize,
        rng: &mut R,
    ) -> Result<Vec<usize>, DataError> {
        if self.len == 0 {
            return Err(DataError::Empty);
        }
        Ok((0..batch_size)
            .map(|_| rng.random_range(0..self.len))
            .collect())
    }

    /// Draws `batch_size` indices uniformly with replacement among the `window` newest
    /// transitions (all of them while fewer are stored; a `window` of 0 or at least
    /// [`len`](Self::len) is the whole buffer and draws exactly as
    /// [`sample_indices`](Self::sample_indices)).
    ///
    /// ```
    /// use sam_data::{ReplayBuffer, Transition};
    /// use rand::{SeedableRng, rngs::StdRng};
    /// let mut buf = ReplayBuffer::new(4, 1, 1)?;
    /// for i in 0..6 {
    ///     let o = [i as f32];
    ///     buf.push(Transition { obs: &o, action: &[0.0], reward: 0.0, next_obs: &o,
    ///                           terminated: false, truncated: false })?;
    /// }
    /// // The ring holds steps 2..6 in slots 2, 3, 0, 1; the two newest are in slots 0 and 1.
    /// let mut rng = StdRng::seed_from_u64(0);
    /// let idx = buf.sample_recent_indices(64, 2, &mut rng)?;
    /// assert!(idx.iter().all(|&i| i < 2) && idx.contains(&0) && idx.contains(&1));
    /// # Ok::<(), sam_data::DataError>(())
    /// ```
    ///
    /// # Errors
    /// [`DataError::Empty`].
    pub fn sample_recent_indices<R: Rng + ?Sized>(
        &self,
        batch_size: usize,
        window: usize,
        rng: &mut R,
    ) -> Result<Vec<usize>, DataError> {
        let newest = match self.newest() {
            Some(newest) if window > 0 && window < self.len => newest,
            _ => return self.sample_indices(batch_size, rng),
        };
        // The window's k-th newest is `k` slots before the newest (mod capacity). While the
        // ring fills, `newest == len - 1 >= window`, so this never reaches an unwritten slot.
        Ok((0..batch_size)
            .map(|_| (newest + self.capacity - rng.random_range(0..window)) % self.capacity)
            .collect())
    }

    /// A uniform batch, with n-step targets when `nstep` is given.
    ///
    /// # Errors
    /// [`DataError::Empty`].
    pub fn sample<R: Rng + ?Sized>(
        &self,
        batch_size: usize,
        nstep: Option<NStep>,
        rng: &mut R,
    ) -> Result<Batch, DataError> {
        let indices = self.sample_indices(batch_size, rng)?;
        self.gather(&indices, nstep)
    }

    /// The batch of the given indices (importance weights 1).
    ///
    /// # Errors
    /// [`DataError::Index`] for an index that holds nothing.
    pub fn gather(&self, indices: &[usize], nstep: Option<NStep>) -> Result<Batch, DataError> {
        let size = indices.len();
        let (o, a) = (self.obs_dim, self.act_dim);
        let mut b = Batch {
            size,
            obs_dim: o,
            act_dim: a,
            indices: indices.to_vec(),
            obs: Vec::with_capacity(size * o),
            actions: Vec::with_capacity(size * a),
            rewards: Vec::with_capacity(size),
            next_obs: Vec::with_capacity(size * o),
            terminated: Vec::with_capacity(size),
            truncated: Vec::with_capacity(size),
            nstep: None,
            weights: vec![1.0; size],
        };
        let mut ns = nstep.map(|_| NStepBatch {
            returns: Vec::with_capacity(size),
            next_obs: Vec::with_capacity(size * o),
            discounts: Vec::with_capacity(size),
            steps: Vec::with_capacity(size),
        });
        for &i in indices {
            self.check_index(i)?;
            b.obs.extend_from_slice(&self.obs[i * o..(i + 1) * o]);
            b.actions
                .extend_from_slice(&self.actions[i * a..(i + 1) * a]);
            b.rewards.push(self.rewards[i]);
            b.next_obs
                .extend_from_slice(&self.next_obs[i * o..(i + 1) * o]);
            b.terminated.push(self.terminated[i]);
            b.truncated.push(self.truncated[i]);
            if let (Some(ns), Some(cfg)) = (ns.as_mut(), nstep) {
                let (ret, last, k) = self.nstep_window(i, cfg);
                ns.returns.push(ret);
                ns.next_obs
                    .extend_from_slice(&self.next_obs[last * o..(last + 1) * o]);
                let mask = if self.terminated[last] { 0.0 } else { 1.0 };
                ns.discounts.push(cfg.gamma.powi(k as i32) * mask);
                ns.steps.push(k);
            }
        }
        b.nstep = ns;
        Ok(b)
    }

    /// `(index of the last transition, k)` of the n-step window starting at `i` (rules in the
    /// type's docs).
    fn window_end(&self, i: usize, cfg: NStep) -> (usize, usize) {
        let newest = self.newest().unwrap_or(i);
        let mut j = i;
        let mut k = 1;
        while !(k == cfg.n || self.terminated[j] || self.truncated[j] || j == newest) {
            j = (j + 1) % self.capacity;
            k += 1;
        }
        (j, k)
    }

    /// `(discounted reward sum, index of the last transition, k)` of the window starting at `i`.
    fn nstep_window(&self, i: usize, cfg: NStep) -> (f32, usize, usize) {
        let (last, k) = self.window_end(i, cfg);
        let mut ret = 0.0f32;
        let mut discount = 1.0f32;
        for step in 0..k {
            ret += discount * self.rewards[(i + step) % self.capacity];
            discount *= cfg.gamma;
        }
        (ret, last, k)
    }

    /// The n-step windows of `indices` as lists of buffer indices, for learners whose rewards
    /// are recomputed at sample time (SAM's discriminator): evaluate the reward of every member,
    /// then [`NStepWindows::discounted_sums`].
    ///
    /// # Errors
    /// [`DataError::Index`] for an index that holds nothing.
    pub fn nstep_windows(&self, indices: &[usize], cfg: NStep) -> Result<NStepWindows, DataError> {
        let mut w = NStepWindows {
            offsets: Vec::with_capacity(indices.len() + 1),
            members: Vec::new(),
            last: Vec::with_capacity(indices.len()),
            discounts: Vec::with_capacity(indices.len()),
            gamma: cfg.gamma,
        };
        w.offsets.push(0);
        for &i in indices {
            self.check_index(i)?;
            let (last, k) = self.window_end(i, cfg);
            w.members.extend((0..k).map(|s| (i + s) % self.capacity));
            w.offsets.push(w.members.len());
            w.last.push(last);
            let mask = if self.terminated[last] { 0.0 } else { 1.0 };
            w.discounts.push(cfg.gamma.powi(k as i32) * mask);
        }
        Ok(w)
    }
}

/// n-step windows of a batch as buffer indices (see [`ReplayBuffer::nstep_windows`]).
#[derive(Debug, Clone, PartialEq)]
pub struct NStepWindows {
    /// Row `r`'s members are `members[offsets[r]..offsets[r + 1]]`, in time order.
    pub offsets: Vec<usize>,
    /// Buffer indices of all window members, row after row.
    pub members: Vec<usize>,
    /// Buffer index of each row's last transition (bootstrap from its `next_obs`).
    pub last: Vec<usize>,
    /// `gamma^k * (1 - terminated_last)` per row.
    pub discounts: Vec<f32>,
    gamma: f32,
}

impl NStepWindows {
    /// Per-row `sum_i gamma^i r_i` given one reward per member (in `members` order).
    pub fn discounted_sums(&self, member_rewards: &[f32]) -> Vec<f32> {
        self.offsets
            .windows(2)
            .map(|w| {
                let mut d = 1.0f32;
                let mut s = 0.0f32;
                for &r in &member_rewards[w[0]..w[1]] {
                    s += d * r;
                    d *= self.gamma;
                }
                s
            })
            .collect()
    }
}
