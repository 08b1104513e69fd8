//! A trained policy loaded back from its run directory, ready to act.

use crate::AlgoError;
use crate::nn::{DeterministicActor, GaussianPolicy, tensor2, values};
use crate::normalize::ObsNormalizer;
use burn::tensor::backend::Backend;
use sam_core::{Actor, BoxSpace, CoreError};
use std::path::Path;

/// Which of a run's saved policies to load.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Saved {
    /// The policy at the end of training (`actor.*` / `policy.*`).
    Final,
    /// The policy of the best mean evaluation so far (`actor_best.*` / `policy_best.*`).
    Best,
}

impl Saved {
    fn suffix(self) -> &'static str {
        match self {
            Self::Final => "",
            Self::Best => "_best",
        }
    }
}

enum Net<B: Backend> {
    /// SAM's (and TD3's) deterministic actor.
    Deterministic(DeterministicActor<B>),
    /// GAIL's and BC's Gaussian policy, acting with its mean clipped to the action bounds.
    Gaussian(GaussianPolicy<B>, BoxSpace),
}

/// The noise-free policy a run of `train_sam`, `train_gail` or `train_bc` saved, with the
/// observation normaliser it was trained with: exactly the policy the run's evaluations used.
///
/// It implements [`Actor`], so it can be rolled out with [`crate::run::evaluate`] or record new
/// demonstrations with `sam_data::record`.
///
/// ```no_run
/// use sam_algos::run::evaluate;
/// use sam_algos::{Saved, TrainedPolicy};
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let policy = TrainedPolicy::<sam_algos::Cpu>::load(
///     "runs/sam/Hopper-v5-s0".as_ref(),
///     Saved::Best,
///     &Default::default(),
/// )?;
/// let mut env = sam_envs::make("Hopper-v5")?;
/// let episodes = evaluate(&mut env, &mut |o| policy.act_unchecked(o), 10, 0)?;
/// # Ok(())
/// # }
/// ```
pub struct TrainedPolicy<B: Backend> {
    net: Net<B>,
    norm: Option<ObsNormalizer>,
    obs_dim: usize,
    /// The network takes the absorbing-state indicator (0 when acting) after the observation.
    absorbing: bool,
    device: B::Device,
}

impl<B: Backend> TrainedPolicy<B> {
    /// Loads the `which` policy of `run_dir`: `actor{,_best}.{mpk,json}` (SAM) or
    /// `policy{,_best}.{mpk,json}` (GAIL, BC), and `obs_norm{,_best}.json` when the run
    /// normalised observations.
    ///
    /// # Errors
    /// [`AlgoError::Io`] when the folder holds no such policy (with what it should hold),
    /// [`AlgoError::Checkpoint`] for damaged or mismatched files.
    pub fn load(run_dir: &Path, which: Saved, device: &B::Device) -> Result<Self, AlgoError> {
        let s = which.suffix();
        let actor = run_dir.join(format!("actor{s}.mpk"));
        let policy = run_dir.join(format!("policy{s}.mpk"));
        let (net, obs_dim, absorbing) = if actor.is_file() {
            let (a, spec) = crate::nn::load_actor::<B>(&actor, device)?;
            (Net::Deterministic(a), spec.obs_dim, spec.absorbing)
        } else if policy.is_file() {
            let (p, spec) = crate::nn::load_policy::<B>(&policy, device)?;
            let space = if spec.action_low.is_empty() {
                BoxSpace::new(
                    vec![f32::NEG_INFINITY; spec.act_dim],
                    vec![f32::INFINITY; spec.act_dim],
                )
            } else {
                BoxSpace::new(spec.action_low.clone(), spec.action_high.clone())
            }
            .map_err(|e| AlgoError::Checkpoint {
                path: policy.with_extension("json").display().to_string(),
                detail: e.to_string(),
            })?;
            (Net::Gaussian(p, space), spec.obs_dim, false)
        } else {
            return Err(AlgoError::Io {
                path: run_dir.display().to_string(),
                message: format!(
                    "no saved policy: expected actor{s}.mpk (SAM) or policy{s}.mpk (GAIL, BC) \
                     from a finished or evaluated run"
                ),
            });
        };
        let norm_path = run_dir.join(format!("obs_norm{s}.json"));
        let norm = if norm_path.is_file() {
            let text = crate::files::read_text_bounded(&norm_path, crate::files::MAX_JSON_BYTES)?;
            let n: ObsNormalizer =
                serde_json::from_str(&text).map_err(|e| AlgoError::Checkpoint {
                    path: norm_path.display().to_string(),
                    detail: e.to_string(),
                })?;
            if n.stats.dim() != obs_dim || n.absorbing != absorbing {
                return Err(AlgoError::Checkpoint {
                    path: norm_path.display().to_string(),
                    detail: format!(
                        "{} observation dimensions (absorbing-state indicator: {}), the policy \
                         takes {obs_dim} (indicator: {absorbing})",
                        n.stats.dim(),
                        n.absorbing
                    ),
                });
            }
            Some(n)
        } else {
            None
        };
        Ok(Self {
            net,
            norm,
            obs_dim,
            absorbing,
            device: device.clone(),
        })
    }

    /// Observation width the policy takes.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Whether it normalises observations (the run's `normalize_obs`).
    pub fn normalizes(&self) -> bool {
        self.norm.is_some()
    }

    /// The action for one observation, which must have [`obs_dim`](Self::obs_dim) values
    /// (checked by [`Actor::act`]; here a wrong length gives a wrong action or an empty one).
    pub fn act_unchecked(&self, obs: &[f32]) -> Vec<f32> {
        let o = if self.absorbing {
            crate::absorbing::widen(obs, self.obs_dim)
        } else {
            obs.to_vec()
        };
        let o = match &self.norm {
            Some(n) => n.normalized(&o),
            None => o,
        };
        let x = tensor2::<B>(&o, self.obs_dim + usize::from(self.absorbing), &self.device);
        match &self.net {
            Net::Deterministic(a) => values(a.forward(x)),
            Net::Gaussian(p, space) => {
                let mut a = values(p.mean(x));
                space.clip(&mut a);
                a
            }
        }
    }
}

impl<B: Backend> Actor for TrainedPolicy<B> {
    fn act(&mut self, obs: &[f32]) -> Result<Vec<f32>, CoreError> {
        if obs.len() != self.obs_dim {
            return Err(CoreError::Shape {
                context: "TrainedPolicy::act observation".into(),
                expected: self.obs_dim,
                got: obs.len(),
            });
        }
        Ok(self.act_unchecked(obs))
    }
}

/// Writes `obs_norm{suffix}.json` next to a saved policy when the policy normalises its
/// observations, and removes a stale one when it does not (a loader applies the file if present).
pub(crate) fn save_obs_norm(
    run_dir: &Path,
    suffix: &str,
    norm: Option<&crate::normalize::ObsNormalizer>,
) -> Result<(), AlgoError> {
    let path = run_dir.join(format!("obs_norm{suffix}.json"));
    match norm {
        Some(n) => {
            let json = serde_json::to_string(n).map_err(|e| crate::files::io_err(&path, e))?;
            crate::files::write_atomic(&path, json.as_bytes())
        }
        None => match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                Err(crate::files::io_err(&path, e))
            }
            _ => Ok(()),
        },
    }
}
