//! Recording demonstrations from an actor in an environment.

use super::{DemoError, Demonstrations, Trajectory};
use sam_core::{Actor, Env};

/// Longest episode [`record`] follows (an env that never ends an episode would otherwise
/// grow the trajectory until memory runs out); the tasks' own limits are far below it.
pub const MAX_UNLIMITED_EPISODE: usize = 1_000_000;

/// Runs `n_episodes` episodes of `actor` in `env` and records them.
///
/// The first episode resets with `Some(seed)`, later ones with `None`, so the recording is
/// deterministic given the seed (and a deterministic actor). Episodes end at `terminated` or
/// `truncated` (wrap the env in a [`TimeLimit`](sam_core::TimeLimit) to bound them).
///
/// ```
/// use sam_core::{TimeLimit, testing::PointEnv};
/// use sam_data::record;
/// let mut env = TimeLimit::new(PointEnv::new(), 20);
/// let mut brake = |obs: &[f32]| vec![(-obs[0] - obs[1]).clamp(-1.0, 1.0)];
/// let demos = record(&mut env, &mut brake, 3, 7)?;
/// assert_eq!(demos.len(), 3);
/// assert_eq!(demos.transitions(), 60);
/// # Ok::<(), sam_data::DemoError>(())
/// ```
///
/// # Errors
/// [`DemoError::Record`] when the environment or the actor fails or an episode runs
/// [`MAX_UNLIMITED_EPISODE`] steps without ending, [`DemoError::Invalid`] for
/// `n_episodes == 0`.
pub fn record<E: Env + ?Sized, A: Actor + ?Sized>(
    env: &mut E,
    actor: &mut A,
    n_episodes: usize,
    seed: u64,
) -> Result<Demonstrations, DemoError> {
    if n_episodes == 0 {
        return Err(DemoError::Invalid {
            name: "n_episodes",
            value: "0".into(),
            expected: "at least 1".into(),
        });
    }
    let fail = |e: &dyn std::fmt::Display| DemoError::Record(e.to_string());
    let obs_dim = env.observation_space().dim();
    let act_dim = env.action_space().dim();
    let mut trajectories = Vec::with_capacity(n_episodes);
    for episode in 0..n_episodes {
        let mut obs = env
            .reset((episode == 0).then_some(seed))
            .map_err(|e| fail(&e))?;
        let mut t = Trajectory {
            obs: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            next_obs: Vec::new(),
            terminated: Vec::new(),
            truncated: Vec::new(),
            episode_return: 0.0,
            episode_length: 0,
        };
        loop {
            let action = actor.act(&obs).map_err(|e| fail(&e))?;
            if action.len() != act_dim {
                return Err(DemoError::Record(format!(
                    "the actor returned {} action values, the env needs {act_dim}",
                    action.len()
                )));
            }
            let step = env.step(&action).map_err(|e| fail(&e))?;
            t.obs.extend_from_slice(&obs);
            t.actions.extend_from_slice(&action);
            t.rewards.push(step.reward);
            t.next_obs.extend_from_slice(&step.obs);
            t.terminated.push(step.terminated);
            t.truncated.push(step.truncated);
            t.episode_return += step.reward;
            t.episode_length += 1;
            if step.done() {
                break;
            }
            if t.episode_length >= MAX_UNLIMITED_EPISODE {
                return Err(DemoError::Record(format!(
                    "episode {episode} ran {MAX_UNLIMITED_EPISODE} steps without ending: wrap the \
                     env in sam_core::TimeLimit (memory would grow without bound otherwise)"
                )));
            }
            obs = step.obs;
        }
        trajectories.push(t);
    }
    Ok(Demonstrations {
        env_id: Some(env.spec().id.clone()),
        obs_dim,
        act_dim,
        observation_space: Some(env.observation_space().clone()),
        action_space: Some(env.action_space().clone()),
        trajectories,
    })
}
