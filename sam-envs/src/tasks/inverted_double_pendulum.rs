use super::clip10;
use crate::{EnvsError, MujocoEnv, MujocoSim, Task};
use rand::{Rng, rngs::StdRng};
use rand_distr::StandardNormal;
use sam_core::{EnvError, EnvSpec};

/// Options of [`InvertedDoublePendulum`] (Gymnasium's keyword arguments).
#[derive(Debug, Clone, PartialEq)]
pub struct InvertedDoublePendulumConfig {
    /// Bonus per step while not terminated (10).
    pub healthy_reward: f64,
    /// Scale of the reset noise: `qpos + U(-s, s)`, `qvel + s * N(0, 1)` (0.1).
    pub reset_noise_scale: f64,
}

impl Default for InvertedDoublePendulumConfig {
    fn default() -> Self {
        Self {
            healthy_reward: 10.0,
            reset_noise_scale: 0.1,
        }
    }
}

/// `InvertedDoublePendulum-v5`: balance two stacked poles on a cart.
///
/// - timestep 0.01 x frame skip 5; action 1 in [-1, 1]; limit 1000 steps; threshold 9100.
/// - observation (9): `qpos[0]`, `sin(qpos[1..3])`, `cos(qpos[1..3])`, `clip(qvel, -10, 10)`,
///   `clip(qfrc_constraint[0], -10, 10)`.
/// - reward: `10 * (not terminated) - (0.01 x^2 + (y - 2)^2) - (1e-3 v1^2 + 5e-3 v2^2)`, with
///   `(x, _, y)` the site `tip` after the step and `v1, v2 = qvel[1], qvel[2]`.
/// - terminated: `y <= 1`.
/// - reset: `qpos + U(-0.1, 0.1)`, `qvel + 0.1 * N(0, 1)`.
#[derive(Debug, Clone)]
pub struct InvertedDoublePendulum {
    config: InvertedDoublePendulumConfig,
    tip: usize,
}

impl InvertedDoublePendulum {
    /// The environment with default options (not time-limited).
    ///
    /// # Errors
    /// [`EnvsError`] if the embedded model fails to load (it does not).
    pub fn env() -> Result<MujocoEnv<Self>, EnvsError> {
        Self::with_config(InvertedDoublePendulumConfig::default())
    }

    /// The environment with the given options.
    ///
    /// # Errors
    /// As [`InvertedDoublePendulum::env`].
    pub fn with_config(config: InvertedDoublePendulumConfig) -> Result<MujocoEnv<Self>, EnvsError> {
        let sim = MujocoSim::from_xml_str(super::assets::INVERTED_DOUBLE_PENDULUM, 5)?;
        let tip = sim.site_id("tip")?;
        MujocoEnv::from_parts(sim, Self { config, tip })
    }
}

impl Task for InvertedDoublePendulum {
    fn spec(&self) -> EnvSpec {
        EnvSpec {
            id: "InvertedDoublePendulum-v5".into(),
            max_episode_steps: Some(1000),
            reward_threshold: Some(9100.0),
            // `rollout --env ID --episodes 100 --seed 0` (uniform actions), mean return.
            random_return: Some(48.338),
        }
    }

    fn observation_dim(&self) -> usize {
        9
    }

    fn observe(&self, sim: &MujocoSim, obs: &mut Vec<f32>) {
        let q = sim.qpos();
        obs.push(q[0] as f32);
        obs.extend(q[1..].iter().map(|v| v.sin() as f32));
        obs.extend(q[1..].iter().map(|v| v.cos() as f32));
        obs.extend(sim.qvel().iter().map(|&v| clip10(v)));
        obs.push(clip10(sim.data().qfrc_constraint()[0]));
    }

    fn initial_state(&mut self, sim: &MujocoSim, rng: &mut StdRng) -> (Vec<f64>, Vec<f64>) {
        let s = self.config.reset_noise_scale;
        let qpos = sim
            .init_qpos()
            .iter()
            .map(|q| q + rng.random_range(-s..s))
            .collect();
        let qvel = sim
            .init_qvel()
            .iter()
            .map(|q| q + rng.sample::<f64, _>(StandardNormal) * s)
            .collect();
        (qpos, qvel)
    }

    fn step(
        &mut self,
        sim: &mut MujocoSim,
        env_id: &str,
        action: &[f32],
    ) -> Result<(f64, bool), EnvError> {
        sim.simulate(env_id, action)?;
        let [x, _, y] = sim.site_xpos(self.tip);
        let terminated = y <= 1.0;
        let v = sim.qvel();
        let dist_penalty = 0.01 * x * x + (y - 2.0) * (y - 2.0);
        let vel_penalty = 1e-3 * v[1] * v[1] + 5e-3 * v[2] * v[2];
        let alive = if terminated {
            0.0
        } else {
            self.config.healthy_reward
        };
        Ok((alive - dist_penalty - vel_penalty, terminated))
    }
}
