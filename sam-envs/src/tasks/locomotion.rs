use super::clip10;
use crate::{EnvsError, MujocoEnv, MujocoSim, Task, action_sq_norm, uniform_noise_state};
use rand::rngs::StdRng;
use sam_core::{EnvError, EnvSpec};

/// Options of the planar locomotion tasks [`Hopper`] and [`Walker2d`] (Gymnasium's keyword
/// arguments; [`LocomotionConfig::hopper`] and [`LocomotionConfig::walker2d`] give the defaults).
#[derive(Debug, Clone, PartialEq)]
pub struct LocomotionConfig {
    /// Weight of the forward velocity `dx/dt` (1).
    pub forward_reward_weight: f64,
    /// Weight of the control cost `sum(a^2)` (1e-3).
    pub ctrl_cost_weight: f64,
    /// Reward per healthy step (1).
    pub healthy_reward: f64,
    /// End the episode when unhealthy (true).
    pub terminate_when_unhealthy: bool,
    /// Open interval every entry of `qpos[2..]` and `qvel` must lie in (Hopper: (-100, 100);
    /// Walker2d: no such check).
    pub healthy_state_range: Option<(f64, f64)>,
    /// Open interval of the torso height `qpos[1]`.
    pub healthy_z_range: (f64, f64),
    /// Open interval of the torso angle `qpos[2]`.
    pub healthy_angle_range: (f64, f64),
    /// Half-width of the uniform reset noise on `qpos` and `qvel` (5e-3).
    pub reset_noise_scale: f64,
    /// Leave `qpos[0]` (the x position) out of the observation (true).
    pub exclude_current_positions_from_observation: bool,
}

impl LocomotionConfig {
    /// Hopper-v5 defaults.
    pub fn hopper() -> Self {
        Self {
            forward_reward_weight: 1.0,
            ctrl_cost_weight: 1e-3,
            healthy_reward: 1.0,
            terminate_when_unhealthy: true,
            healthy_state_range: Some((-100.0, 100.0)),
            healthy_z_range: (0.7, f64::INFINITY),
            healthy_angle_range: (-0.2, 0.2),
            reset_noise_scale: 5e-3,
            exclude_current_positions_from_observation: true,
        }
    }

    /// Walker2d-v5 defaults.
    pub fn walker2d() -> Self {
        Self {
            healthy_state_range: None,
            healthy_z_range: (0.8, 2.0),
            healthy_angle_range: (-1.0, 1.0),
            ..Self::hopper()
        }
    }

    fn is_healthy(&self, sim: &MujocoSim) -> bool {
        let q = sim.qpos();
        let inside = |(lo, hi): (f64, f64), v: f64| lo < v && v < hi;
        let state_ok = self
            .healthy_state_range
            .is_none_or(|r| q[2..].iter().chain(sim.qvel()).all(|&v| inside(r, v)));
        state_ok && inside(self.healthy_z_range, q[1]) && inside(self.healthy_angle_range, q[2])
    }

    fn observe(&self, sim: &MujocoSim, obs: &mut Vec<f32>) {
        let skip = usize::from(self.exclude_current_positions_from_observation);
        obs.extend(sim.qpos()[skip..].iter().map(|&v| v as f32));
        obs.extend(sim.qvel().iter().map(|&v| clip10(v)));
    }

    fn step(
        &self,
        sim: &mut MujocoSim,
        env_id: &str,
        action: &[f32],
    ) -> Result<(f64, bool), EnvError> {
        let x_before = sim.qpos()[0];
        sim.simulate(env_id, action)?;
        let x_velocity = (sim.qpos()[0] - x_before) / sim.dt();
        let healthy = self.is_healthy(sim);
        let healthy_reward = if healthy { self.healthy_reward } else { 0.0 };
        let reward = self.forward_reward_weight * x_velocity + healthy_reward
            - self.ctrl_cost_weight * action_sq_norm(action);
        Ok((reward, !healthy && self.terminate_when_unhealthy))
    }

    fn obs_dim(&self, nq: usize, nv: usize) -> usize {
        nq + nv - usize::from(self.exclude_current_positions_from_observation)
    }
}

macro_rules! locomotion_task {
    ($name:ident, $id:literal, $asset:ident, $preset:ident, $nq:literal, $threshold:expr,
     $random:expr, $doc:literal) => {
        #[doc = $doc]
        #[derive(Debug, Clone)]
        pub struct $name {
            config: LocomotionConfig,
        }

        impl $name {
            /// The environment with default options (not time-limited).
            ///
            /// # Errors
            /// [`EnvsError`] if the embedded model fails to load (it does not).
            pub fn env() -> Result<MujocoEnv<Self>, EnvsError> {
                Self::with_config(LocomotionConfig::$preset())
            }

            /// The environment with the given options.
            ///
            /// # Errors
            /// As the default constructor.
            pub fn with_config(config: LocomotionConfig) -> Result<MujocoEnv<Self>, EnvsError> {
                let sim = MujocoSim::from_xml_str(super::assets::$asset, 4)?;
                MujocoEnv::from_parts(sim, Self { config })
            }
        }

        impl Task for $name {
            fn spec(&self) -> EnvSpec {
                EnvSpec {
                    id: $id.into(),
                    max_episode_steps: Some(1000),
                    reward_threshold: $threshold,
                    // Measured with the default options only (other weights, other returns).
                    random_return: (self.config == LocomotionConfig::$preset()).then_some($random),
                }
            }

            fn observation_dim(&self) -> usize {
                self.config.obs_dim($nq, $nq)
            }

            fn observe(&self, sim: &MujocoSim, obs: &mut Vec<f32>) {
                self.config.observe(sim, obs);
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
                self.config.step(sim, env_id, action)
            }
        }
    };
}

locomotion_task!(
    Hopper,
    "Hopper-v5",
    HOPPER,
    hopper,
    6,
    Some(3800.0),
    // `rollout --env Hopper-v5 --episodes 100 --seed 0` (uniform actions), mean return.
    16.819,
    "`Hopper-v5`: a one-legged planar robot hops forward.\n\n\
     - timestep 0.002 x frame skip 4; action 3 in [-1, 1]; limit 1000 steps; threshold 3800.\n\
     - observation (11): `qpos[1..]` (5), `clip(qvel, -10, 10)` (6).\n\
     - reward: `dx/dt + 1 * healthy - 1e-3 * sum(a^2)`, `dx` from `qpos[0]` before and after.\n\
     - healthy: every entry of `qpos[2..]` and `qvel` in (-100, 100), `qpos[1] > 0.7`, \
       `|qpos[2]| < 0.2`; terminated when not healthy.\n\
     - reset: `qpos`, `qvel` each `+ U(-5e-3, 5e-3)`."
);

locomotion_task!(
    Walker2d,
    "Walker2d-v5",
    WALKER2D,
    walker2d,
    9,
    None,
    2.399,
    "`Walker2d-v5`: a two-legged planar robot walks forward.\n\n\
     - timestep 0.002 x frame skip 4; action 6 in [-1, 1]; limit 1000 steps; no threshold.\n\
     - observation (17): `qpos[1..]` (8), `clip(qvel, -10, 10)` (9).\n\
     - reward: as Hopper.\n\
     - healthy: `0.8 < qpos[1] < 2.0` and `-1 < qpos[2] < 1`; terminated when not healthy.\n\
     - reset: as Hopper. The v5 model gives both feet friction 1.9."
);
