//! A tiny deterministic environment for tests and examples, with no physics engine.

use crate::{BoxSpace, Env, EnvError, EnvSpec, Step, validate_action};
use rand::{Rng, SeedableRng, rngs::StdRng};

/// A point mass on a line: observation `[x, v]`, action a force in `[-1, 1]`.
///
/// Dynamics per step (dt = 0.1): `v += 0.1 * a`, `x += 0.1 * v`. Reward `-x^2 - 0.01 a^2`.
/// Terminates when `|x| > 2`. Reset draws `x, v ~ U(-0.5, 0.5)` from the seeded generator.
/// Optimal behaviour drives the mass to the origin, so a working learner improves its return.
#[derive(Debug, Clone)]
pub struct PointEnv {
    spec: EnvSpec,
    obs_space: BoxSpace,
    act_space: BoxSpace,
    rng: StdRng,
    state: Option<[f32; 2]>,
}

impl Default for PointEnv {
    fn default() -> Self {
        Self::new()
    }
}

impl PointEnv {
    /// A new, not yet reset environment (id `Point-v0`).
    pub fn new() -> Self {
        Self {
            spec: EnvSpec {
                id: "Point-v0".into(),
                max_episode_steps: None,
                reward_threshold: None,
            },
            obs_space: BoxSpace::unbounded(2),
            act_space: BoxSpace::new(vec![-1.0], vec![1.0]).expect("valid bounds"),
            rng: StdRng::seed_from_u64(0),
            state: None,
        }
    }
}

impl Env for PointEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }
    fn action_space(&self) -> &BoxSpace {
        &self.act_space
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f32>, EnvError> {
        if let Some(s) = seed {
            self.rng = StdRng::seed_from_u64(s);
        }
        let s = [
            self.rng.random_range(-0.5..0.5),
            self.rng.random_range(-0.5..0.5),
        ];
        self.state = Some(s);
        Ok(s.to_vec())
    }
    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        validate_action(&self.spec.id, &self.act_space, action)?;
        let [mut x, mut v] = self
            .state
            .ok_or_else(|| EnvError::NeedsReset(self.spec.id.clone()))?;
        let a = action[0].clamp(-1.0, 1.0);
        v += 0.1 * a;
        x += 0.1 * v;
        self.state = Some([x, v]);
        Ok(Step {
            obs: vec![x, v],
            reward: f64::from(-x * x - 0.01 * action[0] * action[0]),
            terminated: x.abs() > 2.0,
            truncated: false,
        })
    }
}
