use crate::{EnvsError, MujocoEnv, MujocoSim, Task, uniform_noise_state};
use rand::rngs::StdRng;
use sam_core::{EnvError, EnvSpec};

/// Options of [`InvertedPendulum`] (Gymnasium's keyword arguments).
#[derive(Debug, Clone, PartialEq)]
pub struct InvertedPendulumConfig {
    /// Half-width of the uniform noise added to `qpos` and `qvel` at reset (0.01).
    pub reset_noise_scale: f64,
}

impl Default for InvertedPendulumConfig {
    fn default() -> Self {
        Self {
            reset_noise_scale: 0.01,
        }
    }
}

/// `InvertedPendulum-v5`: balance a pole on a cart.
///
/// - timestep 0.02 x frame skip 2; action 1 in [-3, 3]; limit 1000 steps; threshold 950.
/// - observation (4): `qpos` (cart, pole angle), `qvel`.
/// - reward: 1 while not terminated, else 0.
/// - terminated: observation not finite, or `|qpos[1]| > 0.2`.
/// - reset: `qpos`, `qvel` each `+ U(-0.01, 0.01)`.
#[derive(Debug, Clone, Default)]
pub struct InvertedPendulum {
    config: InvertedPendulumConfig,
}

impl InvertedPendulum {
    /// The environment with default options (not time-limited; see [`MujocoEnv::time_limited`]).
    ///
    /// # Errors
    /// [`EnvsError`] if the embedded model fails to load (it does not).
    pub fn env() -> Result<MujocoEnv<Self>, EnvsError> {
        Self::with_config(InvertedPendulumConfig::default())
    }

    /// The environment with the given options.
    ///
    /// # Errors
    /// As [`InvertedPendulum::env`].
    pub fn with_config(config: InvertedPendulumConfig) -> Result<MujocoEnv<Self>, EnvsError> {
        let sim = MujocoSim::from_xml_str(super::assets::INVERTED_PENDULUM, 2)?;
        MujocoEnv::from_parts(sim, Self { config })
    }
}

impl Task for InvertedPendulum {
    fn spec(&self) -> EnvSpec {
        EnvSpec {
            id: "InvertedPendulum-v5".into(),
            max_episode_steps: Some(1000),
            reward_threshold: Some(950.0),
            // `rollout --env ID --episodes 100 --seed 0` (uniform actions), mean return.
            random_return: Some(5.340),
        }
    }

    fn observation_dim(&self) -> usize {
        4
    }

    fn observe(&self, sim: &MujocoSim, obs: &mut Vec<f32>) {
        obs.extend(sim.qpos().iter().chain(sim.qvel()).map(|&v| v as f32));
    }

    fn initial_state(&mut self, sim: &MujocoSim, rng: &mut StdRng) -> (Vec<f64>, Vec<f64>) {
        let s = self.config.reset_noise_scale;
        uniform_noise_state(sim, rng, s, s)
    }

    fn step(
        &mut self,
        sim: &mut MujocoSim,
        env_id: &str,
        action: &[f32],
    ) -> Result<(f64, bool), EnvError> {
        sim.simulate(env_id, action)?;
        let finite = sim.qpos().iter().chain(sim.qvel()).all(|v| v.is_finite());
        let terminated = !finite || sim.qpos()[1].abs() > 0.2;
        Ok((if terminated { 0.0 } else { 1.0 }, terminated))
    }
}
