//! Expert demonstrations: trajectories, file formats, selection, statistics, recording.

mod checks;
mod error;
#[cfg(feature = "hdf5")]
mod hdf5;
mod load;
mod noisy;
mod npz;
mod record;

pub use error::DemoError;
pub use noisy::GaussianActionNoise;
pub use npz::{Layout, LoadOptions};
pub use record::{MAX_UNLIMITED_EPISODE, record};

use rand::{Rng, SeedableRng, rngs::StdRng, seq::SliceRandom};
use sam_core::{BoxSpace, Env};
use std::fmt;

/// One expert episode (or a subsample of one), in flat row-major storage.
///
/// # Shapes
/// `obs` and `next_obs` are `[len * obs_dim]`, `actions` `[len * act_dim]`, `rewards`,
/// `terminated` and `truncated` `[len]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Observations `s_t`.
    pub obs: Vec<f32>,
    /// Actions `a_t`.
    pub actions: Vec<f32>,
    /// Rewards `r_t` of the environment.
    pub rewards: Vec<f64>,
    /// Next observations `s_{t+1}`.
    pub next_obs: Vec<f32>,
    /// `s_{t+1}` is terminal.
    pub terminated: Vec<bool>,
    /// The episode was cut after this transition.
    pub truncated: Vec<bool>,
    /// Return of the whole original episode (kept when the trajectory is subsampled).
    pub episode_return: f64,
    /// Length of the whole original episode (kept when the trajectory is subsampled).
    pub episode_length: usize,
}

impl Trajectory {
    /// Number of transitions stored.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether no transition is stored.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    fn select(&self, rows: &[usize], obs_dim: usize, act_dim: usize) -> Self {
        let pick = |v: &[f32], d: usize| -> Vec<f32> {
            rows.iter()
                .flat_map(|&t| v[t * d..(t + 1) * d].iter().copied())
                .collect()
        };
        Self {
            obs: pick(&self.obs, obs_dim),
            actions: pick(&self.actions, act_dim),
            rewards: rows.iter().map(|&t| self.rewards[t]).collect(),
            next_obs: pick(&self.next_obs, obs_dim),
            terminated: rows.iter().map(|&t| self.terminated[t]).collect(),
            truncated: rows.iter().map(|&t| self.truncated[t]).collect(),
            episode_return: self.episode_return,
            episode_length: self.episode_length,
        }
    }
}

/// A set of expert trajectories with the environment they were recorded on.
#[derive(Debug, Clone, PartialEq)]
pub struct Demonstrations {
    /// Environment id, when the file records it (the native layout does).
    pub env_id: Option<String>,
    /// Observation width.
    pub obs_dim: usize,
    /// Action width.
    pub act_dim: usize,
    /// Observation space, when known.
    pub observation_space: Option<BoxSpace>,
    /// Action space, when known.
    pub action_space: Option<BoxSpace>,
    /// The trajectories.
    pub trajectories: Vec<Trajectory>,
}

/// Summary statistics of [`Demonstrations`]; `Display` prints one `name: value` per line.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoStats {
    /// Number of trajectories.
    pub trajectories: usize,
    /// Number of stored transitions.
    pub transitions: usize,
    /// Mean episode return.
    pub return_mean: f64,
    /// Standard deviation of episode returns (population, as numpy's `std`).
    pub return_std: f64,
    /// Smallest episode return.
    pub return_min: f64,
    /// Largest episode return.
    pub return_max: f64,
    /// Mean episode length.
    pub length_mean: f64,
    /// Shortest episode.
    pub length_min: usize,
    /// Longest episode.
    pub length_max: usize,
}

impl fmt::Display for DemoStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "trajectories: {}", self.trajectories)?;
        writeln!(f, "transitions: {}", self.transitions)?;
        writeln!(f, "return_mean: {}", self.return_mean)?;
        writeln!(f, "return_std: {}", self.return_std)?;
        writeln!(f, "return_min: {}", self.return_min)?;
        writeln!(f, "return_max: {}", self.return_max)?;
        writeln!(f, "length_mean: {}", self.length_mean)?;
        writeln!(f, "length_min: {}", self.length_min)?;
        write!(f, "length_max: {}", self.length_max)
    }
}

impl Demonstrations {
    /// Number of trajectories.
    pub fn len(&self) -> usize {
        self.trajectories.len()
    }

    /// Whether there is no trajectory.
    pub fn is_empty(&self) -> bool {
        self.trajectories.is_empty()
    }

    /// Number of transitions over all trajectories.
    pub fn transitions(&self) -> usize {
        self.trajectories.iter().map(Trajectory::len).sum()
    }

    /// Statistics of episode returns and lengths.
    ///
    /// # Errors
    /// [`DemoError::Empty`] when there is no trajectory.
    pub fn stats(&self) -> Result<DemoStats, DemoError> {
        let n = self.trajectories.len();
        if n == 0 {
            return Err(DemoError::Empty {
                origin: self
                    .env_id
                    .clone()
                    .unwrap_or_else(|| "demonstrations".into()),
            });
        }
        let rets: Vec<f64> = self.trajectories.iter().map(|t| t.episode_return).collect();
        let lens: Vec<usize> = self.trajectories.iter().map(|t| t.episode_length).collect();
        let mean = rets.iter().sum::<f64>() / n as f64;
        let var = rets.iter().map(|r| (r - mean) * (r - mean)).sum::<f64>() / n as f64;
        Ok(DemoStats {
            trajectories: n,
            transitions: self.transitions(),
            return_mean: mean,
            return_std: var.sqrt(),
            return_min: rets.iter().copied().fold(f64::INFINITY, f64::min),
            return_max: rets.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            length_mean: lens.iter().sum::<usize>() as f64 / n as f64,
            length_min: lens.iter().copied().min().unwrap_or(0),
            length_max: lens.iter().copied().max().unwrap_or(0),
        })
    }

    /// The first `n` trajectories (as the original `--num_demos`).
    ///
    /// # Errors
    /// [`DemoError::Invalid`] if `n` is 0 or more than there are.
    pub fn first(&self, n: usize) -> Result<Self, DemoError> {
        self.check_count(n)?;
        Ok(self.with_trajectories(self.trajectories[..n].to_vec()))
    }

    /// `n` trajectories drawn at random without replacement, reproducibly from `seed`.
    ///
    /// # Errors
    /// [`DemoError::Invalid`] if `n` is 0 or more than there are.
    pub fn random(&self, n: usize, seed: u64) -> Result<Self, DemoError> {
        self.check_count(n)?;
        let mut idx: Vec<usize> = (0..self.len()).collect();
        idx.shuffle(&mut StdRng::seed_from_u64(seed));
        idx.truncate(n);
        Ok(self.with_trajectories(idx.iter().map(|&i| self.trajectories[i].clone()).collect()))
    }

    /// Keeps every `k`-th transition of each trajectory, starting at an offset drawn uniformly
    /// in `0..k` per trajectory (as GAIL subsamples its demonstrations, `k = 20`). Episode
    /// returns and lengths are those of the full episodes.
    ///
    /// # Errors
    /// [`DemoError::Invalid`] if `k` is 0.
    pub fn subsample(&self, k: usize, seed: u64) -> Result<Self, DemoError> {
        if k == 0 {
            return Err(DemoError::Invalid {
                name: "k",
                value: "0".into(),
                expected: "a subsampling period of at least 1".into(),
            });
        }
        let mut rng = StdRng::seed_from_u64(seed);
        let trajs = self
            .trajectories
            .iter()
            .map(|t| {
                let start = rng.random_range(0..k).min(t.len().saturating_sub(1));
                let rows: Vec<usize> = (start..t.len()).step_by(k).collect();
                t.select(&rows, self.obs_dim, self.act_dim)
            })
            .collect();
        Ok(self.with_trajectories(trajs))
    }

    /// Splits the trajectories at random into `(train, validation)` with
    /// `round(validation_fraction * len)` validation trajectories (at least one of each).
    ///
    /// # Errors
    /// [`DemoError::Invalid`] for a fraction outside `(0, 1)` or fewer than 2 trajectories.
    pub fn split(&self, validation_fraction: f64, seed: u64) -> Result<(Self, Self), DemoError> {
        if !(validation_fraction > 0.0 && validation_fraction < 1.0) || self.len() < 2 {
            return Err(DemoError::Invalid {
                name: "validation_fraction",
                value: validation_fraction.to_string(),
                expected: format!(
                    "a fraction in (0, 1) of at least 2 trajectories (there are {})",
                    self.len()
                ),
            });
        }
        let n_val =
            ((validation_fraction * self.len() as f64).round() as usize).clamp(1, self.len() - 1);
        let mut idx: Vec<usize> = (0..self.len()).collect();
        idx.shuffle(&mut StdRng::seed_from_u64(seed));
        let (val, train) = idx.split_at(n_val);
        let pick = |ids: &[usize]| {
            let mut ids = ids.to_vec();
            ids.sort_unstable();
            self.with_trajectories(ids.iter().map(|&i| self.trajectories[i].clone()).collect())
        };
        Ok((pick(train), pick(val)))
    }

    /// Checks that the demonstrations fit an environment: observation and action dimensions (and
    /// the env id, when both are known).
    ///
    /// # Errors
    /// [`DemoError::EnvMismatch`] or [`DemoError::Inconsistent`].
    pub fn check_env<E: Env + ?Sized>(&self, env: &E) -> Result<(), DemoError> {
        let id = env.spec().id.clone();
        if let Some(own) = &self.env_id
            && *own != id
        {
            return Err(DemoError::Inconsistent {
                origin: "demonstrations".into(),
                detail: format!("recorded on {own}, used with {id}"),
            });
        }
        for (what, expected, got) in [
            ("observation", env.observation_space().dim(), self.obs_dim),
            ("action", env.action_space().dim(), self.act_dim),
        ] {
            if expected != got {
                return Err(DemoError::EnvMismatch {
                    what,
                    env: id,
                    expected,
                    got,
                });
            }
        }
        Ok(())
    }

    /// All transitions as flat `(obs, actions)` arrays, the discriminator's expert data.
    ///
    /// # Shapes
    /// `[transitions * obs_dim]` and `[transitions * act_dim]`.
    pub fn flat_obs_actions(&self) -> (Vec<f32>, Vec<f32>) {
        let obs = self
            .trajectories
            .iter()
            .flat_map(|t| t.obs.iter().copied())
            .collect();
        let act = self
            .trajectories
            .iter()
            .flat_map(|t| t.actions.iter().copied())
            .collect();
        (obs, act)
    }

    fn check_count(&self, n: usize) -> Result<(), DemoError> {
        if n == 0 || n > self.len() {
            return Err(DemoError::Invalid {
                name: "n",
                value: n.to_string(),
                expected: format!("between 1 and the {} trajectories available", self.len()),
            });
        }
        Ok(())
    }

    fn with_trajectories(&self, trajectories: Vec<Trajectory>) -> Self {
        Self {
            trajectories,
            ..self.clone_meta()
        }
    }

    fn clone_meta(&self) -> Self {
        Self {
            env_id: self.env_id.clone(),
            obs_dim: self.obs_dim,
            act_dim: self.act_dim,
            observation_space: self.observation_space.clone(),
            action_space: self.action_space.clone(),
            trajectories: Vec::new(),
        }
    }
}
