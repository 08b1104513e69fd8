//! An environment checker in the spirit of Stable-Baselines3's `check_env`.

use crate::{CheckError, Env, EnvError};
use rand::{SeedableRng, rngs::StdRng};

/// Observations, rewards and the number of ended episodes of one checking pass.
type Rollout = (Vec<Vec<f32>>, Vec<f64>, usize);

/// What [`check_env`] measured on a conforming environment.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckReport {
    /// Steps taken in total.
    pub steps: usize,
    /// Episodes that ended (terminated or truncated) during the check.
    pub episodes_ended: usize,
}

/// Checks that `env` honours the [`Env`] contract, stepping it with random actions.
///
/// Checks, in order:
/// - the spaces are consistent (non-empty observations, a bounded, non-empty action space);
/// - `reset` and `step` return observations of the declared length, inside the observation
///   space and finite, and finite rewards;
/// - the same seed and the same actions give the same trajectory (determinism);
/// - a wrong action length and a NaN action are errors, not panics or silent resets.
///
/// `steps` random steps are taken per determinism pass.
///
/// # Errors
/// [`CheckError::Violation`] naming the failed check, or [`CheckError::Env`] for an unexpected
/// environment error.
///
/// ```
/// use sam_core::{check_env, testing::PointEnv, TimeLimit};
/// let report = check_env(&mut TimeLimit::new(PointEnv::new(), 20), 100)?;
/// assert!(report.episodes_ended >= 1);
/// # Ok::<(), sam_core::CheckError>(())
/// ```
pub fn check_env<E: Env + ?Sized>(env: &mut E, steps: usize) -> Result<CheckReport, CheckError> {
    let id = env.spec().id.clone();
    let violation = |check: &'static str, detail: String| CheckError::Violation {
        env: id.clone(),
        check,
        detail,
    };
    let obs_space = env.observation_space().clone();
    let act_space = env.action_space().clone();
    if id.is_empty() {
        return Err(violation("spec", "empty id".into()));
    }
    if obs_space.dim() == 0 || act_space.dim() == 0 {
        return Err(violation(
            "spaces",
            format!(
                "observation dim {}, action dim {}",
                obs_space.dim(),
                act_space.dim()
            ),
        ));
    }
    if !act_space.is_bounded() {
        return Err(violation(
            "spaces",
            "the action space must be bounded".into(),
        ));
    }
    let check_obs = |what: &'static str, obs: &[f32]| -> Result<(), CheckError> {
        if obs.len() != obs_space.dim() {
            return Err(violation(
                what,
                format!(
                    "observation has {} elements, space has {}",
                    obs.len(),
                    obs_space.dim()
                ),
            ));
        }
        if obs.iter().any(|v| !v.is_finite()) || !obs_space.contains(obs) {
            return Err(violation(
                what,
                format!("observation {obs:?} is not finite or outside the space"),
            ));
        }
        Ok(())
    };

    let run = |env: &mut E| -> Result<Rollout, CheckError> {
        let mut rng = StdRng::seed_from_u64(12345);
        let mut obs_log = Vec::with_capacity(steps + 1);
        let mut rewards = Vec::with_capacity(steps);
        let mut ended = 0;
        let obs = env.reset(Some(42))?;
        check_obs("reset", &obs)?;
        obs_log.push(obs);
        for _ in 0..steps {
            let action = act_space.sample(&mut rng);
            let step = env.step(&action)?;
            check_obs("step", &step.obs)?;
            if !step.reward.is_finite() {
                return Err(violation(
                    "step",
                    format!("reward {} is not finite", step.reward),
                ));
            }
            rewards.push(step.reward);
            obs_log.push(step.obs.clone());
            if step.done() {
                ended += 1;
                let obs = env.reset(None)?;
                check_obs("reset", &obs)?;
                obs_log.push(obs);
            }
        }
        Ok((obs_log, rewards, ended))
    };
    let first = run(env)?;
    let second = run(env)?;
    if first.0 != second.0 || first.1 != second.1 {
        return Err(violation(
            "determinism",
            "two runs with seed 42 and the same actions differ".into(),
        ));
    }

    env.reset(Some(0))?;
    let too_long = vec![0.0; act_space.dim() + 1];
    match env.step(&too_long) {
        Err(EnvError::ActionDim { .. }) => {}
        other => {
            return Err(violation(
                "bad action length",
                format!("expected EnvError::ActionDim, got {other:?}"),
            ));
        }
    }
    let mut nan = vec![0.0; act_space.dim()];
    nan[0] = f32::NAN;
    match env.step(&nan) {
        Err(EnvError::NonFiniteAction { .. }) => {}
        other => {
            return Err(violation(
                "NaN action",
                format!("expected EnvError::NonFiniteAction, got {other:?}"),
            ));
        }
    }
    Ok(CheckReport {
        steps: 2 * steps,
        episodes_ended: first.2 + second.2,
    })
}
