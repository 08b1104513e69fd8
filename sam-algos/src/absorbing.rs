//! DAC's absorbing states (Kostrikov et al., 2019, "Discriminator-Actor-Critic"): the
//! observation layout and the expert rows of a learner that learns the reward of ending an
//! episode instead of fixing it to zero.
//!
//! An adversarial reward fixes the value of termination implicitly: without absorbing states,
//! a terminal transition bootstraps from nothing, so ending an episode is worth exactly 0 from
//! then on. A reward that is always positive (`-log(1 - D)`) then pays for merely surviving, and
//! one that is negative away from the expert (`log D`, the logit) pays for falling at once
//! (docs/RESULTS.md measures both on Hopper). DAC instead treats termination as entering an
//! *absorbing state* `s_a` that loops on itself forever and whose reward the discriminator
//! learns like any other:
//!
//! - every observation gets one more column, the indicator: 0 for the environment's states,
//!   1 for `s_a`, whose other columns are 0 (in normalised coordinates:
//!   [`crate::normalize::ObsNormalizer`] maps an indicated row to zeros);
//! - a transition that terminates stores `s_a` as its next observation and is not terminal;
//!   then one more transition `(s_a, 0, s_a)` follows it (zero action, environment reward 0),
//!   ending the stored episode like a time limit, so that targets bootstrap from `s_a`;
//! - time limits are never terminal (DAC bootstraps through them);
//! - `s_a` rows do not enter the actor's loss (nothing is chosen there);
//! - a target that bootstraps from `s_a` uses its exact value `r(s_a, 0) / (1 - gamma)` under
//!   the current reward (DAC learns it by bootstrapping `Q(s_a)` from itself through the
//!   target network, which with SAM's `tau = 0.001` and `gamma = 0.99` takes of the order of
//!   100 000 updates to settle; until then ending an episode looks better than it is);
//! - expert trajectories that terminate get the same `(s_a, 0)` row, so the discriminator sees
//!   whether the expert ever ends an episode.
//!
//! `SamConfig::absorbing_states` switches this on; the networks then take `obs_dim + 1` inputs.
//!
//! ```
//! use sam_algos::absorbing::{absorbing_state, is_absorbing, widen};
//! assert_eq!(absorbing_state(2), vec![0.0, 0.0, 1.0]);
//! assert!(is_absorbing(&absorbing_state(2)));
//! assert_eq!(widen(&[1.0, 2.0, 3.0, 4.0], 2), vec![1.0, 2.0, 0.0, 3.0, 4.0, 0.0]);
//! assert!(!is_absorbing(&widen(&[1.0, 2.0], 2)));
//! ```

use sam_data::Demonstrations;

/// Whether a row (observation and indicator) is the absorbing state: its last value is set.
pub fn is_absorbing(row: &[f32]) -> bool {
    row.last().is_some_and(|&x| x > 0.5)
}

/// The absorbing state of an `obs_dim`-dimensional task: `obs_dim` zeros, then the indicator 1.
pub fn absorbing_state(obs_dim: usize) -> Vec<f32> {
    let mut s = vec![0.0; obs_dim + 1];
    s[obs_dim] = 1.0;
    s
}

/// Row-major observations of `obs_dim` columns with the indicator 0 appended to each row.
pub fn widen(obs: &[f32], obs_dim: usize) -> Vec<f32> {
    let d = obs_dim.max(1);
    let mut out = Vec::with_capacity(obs.len() / d * (d + 1));
    for row in obs.chunks_exact(d) {
        out.extend_from_slice(row);
        out.push(0.0);
    }
    out
}

/// The discriminator's expert rows `(obs, actions)` in the absorbing layout: every transition
/// with the indicator 0, and after each trajectory whose last transition terminated (not cut by
/// a time limit) the row `(s_a, 0)`.
///
/// ```
/// use sam_algos::absorbing::expert_rows;
/// use sam_data::{Demonstrations, Trajectory};
/// let traj = |terminated: bool| Trajectory {
///     obs: vec![1.0, 2.0], actions: vec![0.5, 0.5], rewards: vec![1.0, 1.0],
///     next_obs: vec![2.0, 3.0], terminated: vec![false, terminated],
///     truncated: vec![false, !terminated], episode_return: 2.0, episode_length: 2,
/// };
/// let demos = Demonstrations { env_id: None, obs_dim: 1, act_dim: 1,
///     observation_space: None, action_space: None,
///     trajectories: vec![traj(true), traj(false)] };
/// let (obs, act) = expert_rows(&demos);
/// // 2 + 1 rows for the terminated trajectory, 2 for the truncated one.
/// assert_eq!(obs, vec![1.0, 0.0, 2.0, 0.0, 0.0, 1.0, 1.0, 0.0, 2.0, 0.0]);
/// assert_eq!(act, vec![0.5, 0.5, 0.0, 0.5, 0.5]);
/// ```
pub fn expert_rows(demos: &Demonstrations) -> (Vec<f32>, Vec<f32>) {
    let (d, a) = (demos.obs_dim, demos.act_dim);
    let (mut obs, mut act) = (Vec::new(), Vec::new());
    for t in &demos.trajectories {
        obs.extend(widen(&t.obs, d));
        act.extend_from_slice(&t.actions);
        if t.terminated.last() == Some(&true) {
            obs.extend(absorbing_state(d));
            act.extend(std::iter::repeat_n(0.0, a));
        }
    }
    (obs, act)
}
