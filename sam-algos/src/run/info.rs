//! `run.json`: what a run directory holds, for plots and summaries.

use crate::AlgoError;
use crate::files::{io_err, write_atomic};
use sam_data::Demonstrations;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Returns of the demonstrations a run imitated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExpertInfo {
    /// Trajectories used.
    pub trajectories: usize,
    /// Mean return.
    pub return_mean: f64,
    /// Standard deviation of the returns.
    pub return_std: f64,
    /// Smallest return.
    pub return_min: f64,
    /// Largest return.
    pub return_max: f64,
}

/// The description every trainer writes to `<run_dir>/run.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// `sam`, `gail-trpo`, `gail-ppo`, `bc`, or `ddpg` / `trpo` / `ppo` for the learners run on
    /// the env reward.
    pub algorithm: String,
    /// Task id (`Env::spec().id`).
    pub env: String,
    /// Seed.
    pub seed: u64,
    /// Worker threads.
    pub workers: usize,
    /// The interaction budget.
    pub interactions: usize,
    /// The demonstrations imitated, if any.
    pub expert: Option<ExpertInfo>,
    /// The task's random-policy return ([`sam_core::EnvSpec::random_return`]), the zero of the
    /// normalised score; `None` for tasks without one (and in runs written before it existed).
    #[serde(default)]
    pub random_return: Option<f64>,
    /// The `sam` version that wrote the run.
    pub version: String,
}

impl RunInfo {
    /// A description; `expert` holds the demonstrations actually used (already cut to N).
    ///
    /// # Errors
    /// [`AlgoError::Demo`] if the demonstrations' statistics cannot be computed.
    pub fn new(
        algorithm: &str,
        env: &str,
        seed: u64,
        workers: usize,
        interactions: usize,
        expert: Option<&Demonstrations>,
    ) -> Result<Self, AlgoError> {
        let expert = match expert {
            Some(d) => {
                let s = d.stats()?;
                Some(ExpertInfo {
                    trajectories: s.trajectories,
                    return_mean: s.return_mean,
                    return_std: s.return_std,
                    return_min: s.return_min,
                    return_max: s.return_max,
                })
            }
            None => None,
        };
        Ok(Self {
            algorithm: algorithm.to_string(),
            env: env.to_string(),
            seed,
            workers,
            interactions,
            expert,
            random_return: None,
            version: env!("CARGO_PKG_VERSION").to_string(),
        })
    }

    /// The same description with the task's random-policy return (pass
    /// `env.spec().random_return`).
    #[must_use]
    pub fn with_random_return(mut self, random_return: Option<f64>) -> Self {
        self.random_return = random_return;
        self
    }

    /// The normalised score `(ret - R_random) / (R_expert - R_random)` of a return: 0 for the
    /// random policy, 1 for the demonstrations' mean return. `None` without demonstrations, a
    /// random-policy return, or an expert above it.
    pub fn normalized_score(&self, ret: f64) -> Option<f64> {
        sam_core::normalized_score(ret, self.random_return?, self.expert.as_ref()?.return_mean)
    }

    /// Writes `run_dir/run.json` atomically.
    ///
    /// # Errors
    /// [`AlgoError::Io`].
    pub fn save(&self, run_dir: &Path) -> Result<(), AlgoError> {
        let p = run_dir.join("run.json");
        let text = serde_json::to_string_pretty(self).map_err(|e| io_err(&p, e))?;
        write_atomic(&p, text.as_bytes())
    }

    /// Reads `run_dir/run.json`.
    ///
    /// # Errors
    /// [`AlgoError::Io`] if missing, [`AlgoError::ConfigFile`] if malformed.
    pub fn load(run_dir: &Path) -> Result<Self, AlgoError> {
        let path = run_dir.join("run.json");
        if !path.is_file() {
            return Err(AlgoError::Io {
                path: path.display().to_string(),
                message: "not found: is this a run directory written by train_sam, train_gail \
                          or train_bc?"
                    .into(),
            });
        }
        crate::files::load_config(&path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_without_run_json_is_named_as_not_a_run_directory() {
        let dir = std::env::temp_dir().join(format!("sam-runinfo-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let err = RunInfo::load(&dir).unwrap_err().to_string();
        assert!(
            err.contains("run.json") && err.contains("run directory"),
            "{err}"
        );
        std::fs::write(dir.join("run.json"), "{").unwrap();
        let err = RunInfo::load(&dir).unwrap_err();
        assert!(matches!(err, AlgoError::ConfigFile { .. }), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
