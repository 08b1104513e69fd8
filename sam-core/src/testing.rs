//! Tiny deterministic environments for tests and examples, with no physics engine.

use crate::{BoxSpace, Env, EnvError, EnvSnapshot, EnvSpec, Step, validate_action};
use rand::{Rng, SeedableRng};
// ChaCha12 is `StdRng`'s algorithm (the same stream from the same seed) with an exposed
// position, so that snapshots can hold it.
use rand_chacha::ChaCha12Rng;

/// A point mass on a line: observation `[x, v]`, action a force in `[-1, 1]`.
///
/// Dynamics per step (dt = 0.1): `v += 0.1 * a`, `x += 0.1 * v`. Reward `-x^2 - 0.01 a^2`.
/// Terminates when `|x| > 2`. Reset draws `x, v ~ U(-0.5, 0.5)` from the seeded generator.
/// Optimal behaviour drives the mass to the origin, so a working learner improves its return.
/// It never truncates: wrap it in a [`TimeLimit`](crate::TimeLimit). [`Env::snapshot`] and
/// [`Env::restore`] are supported (state and generator position).
#[derive(Debug, Clone)]
pub struct PointEnv {
    spec: EnvSpec,
    obs_space: BoxSpace,
    act_space: BoxSpace,
    rng: ChaCha12Rng,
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
                random_return: None,
            },
            obs_space: BoxSpace::unbounded(2),
            act_space: BoxSpace::new(vec![-1.0], vec![1.0]).expect("valid bounds"),
            rng: ChaCha12Rng::seed_from_u64(0),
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
            self.rng = ChaCha12Rng::seed_from_u64(s);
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
    fn snapshot(&self) -> Result<EnvSnapshot, EnvError> {
        let seed = self.rng.get_seed();
        let mut words: Vec<u64> = seed
            .chunks_exact(8)
            .map(|c| u64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect();
        let pos = self.rng.get_word_pos();
        words.extend([self.rng.get_stream(), (pos >> 64) as u64, pos as u64]);
        words.push(u64::from(self.state.is_some()));
        let [x, v] = self.state.unwrap_or([0.0; 2]);
        Ok(EnvSnapshot {
            env: self.spec.id.clone(),
            reals: vec![f64::from(x), f64::from(v)],
            words,
        })
    }
    fn restore(&mut self, snapshot: &EnvSnapshot) -> Result<(), EnvError> {
        let bad = |detail: String| EnvError::Snapshot {
            env: self.spec.id.clone(),
            detail,
        };
        if snapshot.env != self.spec.id {
            return Err(bad(format!("a snapshot of {}", snapshot.env)));
        }
        let (w, r) = (&snapshot.words, &snapshot.reals);
        if w.len() != 8 || r.len() != 2 {
            return Err(bad(format!(
                "{} words and {} reals, expected 8 and 2",
                w.len(),
                r.len()
            )));
        }
        let mut seed = [0u8; 32];
        for (chunk, word) in seed.chunks_exact_mut(8).zip(&w[..4]) {
            chunk.copy_from_slice(&word.to_le_bytes());
        }
        let mut rng = ChaCha12Rng::from_seed(seed);
        rng.set_stream(w[4]);
        rng.set_word_pos((u128::from(w[5]) << 64) | u128::from(w[6]));
        self.rng = rng;
        self.state = (w[7] != 0).then_some([r[0] as f32, r[1] as f32]);
        Ok(())
    }
}

/// An episode of exactly `end` steps that terminates: observation `[t, -t]` after step `t`
/// (`[0, 0]` at reset), reward `t` for step `t` (1, 2, ...), one action in `[-1, 1]` that
/// changes nothing. For testing what learners do at terminations (absorbing states, bootstrap
/// cut-offs); wrap it in a [`TimeLimit`](crate::TimeLimit) shorter than `end` for truncations.
///
/// ```
/// use sam_core::{Env, testing::Countdown};
/// let mut env = Countdown::new(2);
/// assert_eq!(env.reset(None)?, vec![0.0, 0.0]);
/// let s = env.step(&[0.0])?;
/// assert_eq!((s.obs, s.reward, s.terminated), (vec![1.0, -1.0], 1.0, false));
/// assert!(env.step(&[0.0])?.terminated);
/// # Ok::<(), sam_core::EnvError>(())
/// ```
#[derive(Debug, Clone)]
pub struct Countdown {
    spec: EnvSpec,
    obs_space: BoxSpace,
    act_space: BoxSpace,
    t: usize,
    end: usize,
}

impl Countdown {
    /// Episodes of `end` steps.
    pub fn new(end: usize) -> Self {
        Self {
            spec: EnvSpec {
                id: "Countdown-v0".into(),
                max_episode_steps: None,
                reward_threshold: None,
                random_return: None,
            },
            obs_space: BoxSpace::unbounded(2),
            act_space: BoxSpace::new(vec![-1.0], vec![1.0]).expect("valid bounds"),
            t: 0,
            end,
        }
    }

    fn obs(&self) -> Vec<f32> {
        vec![self.t as f32, -(self.t as f32)]
    }
}

impl Env for Countdown {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }
    fn action_space(&self) -> &BoxSpace {
        &self.act_space
    }
    fn reset(&mut self, _seed: Option<u64>) -> Result<Vec<f32>, EnvError> {
        self.t = 0;
        Ok(self.obs())
    }
    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        validate_action(&self.spec.id, &self.act_space, action)?;
        self.t += 1;
        Ok(Step {
            obs: self.obs(),
            reward: self.t as f64,
            terminated: self.t == self.end,
            truncated: false,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_restored_point_env_continues_exactly() {
        let mut a = PointEnv::new();
        a.reset(Some(3)).unwrap();
        a.step(&[0.5]).unwrap();
        let snap = a.snapshot().unwrap();
        let mut b = PointEnv::new();
        b.restore(&snap).unwrap();
        for t in 0..5 {
            let act = [0.1 * t as f32 - 0.2];
            assert_eq!(a.step(&act).unwrap(), b.step(&act).unwrap());
        }
        // The generator continues too: the next resets draw the same states.
        assert_eq!(a.reset(None).unwrap(), b.reset(None).unwrap());
        let mut other = snap.clone();
        other.env = "Other-v0".into();
        assert!(matches!(b.restore(&other), Err(EnvError::Snapshot { .. })));
    }
}
