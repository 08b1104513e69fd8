use crate::{EnvsError, MujocoEnv, MujocoSim, Task, action_sq_norm};
use rand::{Rng, rngs::StdRng};
use sam_core::{EnvError, EnvSpec};

/// Options of [`Reacher`] (Gymnasium's keyword arguments).
#[derive(Debug, Clone, PartialEq)]
pub struct ReacherConfig {
    /// Weight of the distance term (1).
    pub reward_dist_weight: f64,
    /// Weight of the control cost (1).
    pub reward_control_weight: f64,
}

impl Default for ReacherConfig {
    fn default() -> Self {
        Self {
            reward_dist_weight: 1.0,
            reward_control_weight: 1.0,
        }
    }
}

/// `Reacher-v5`: move a two-link arm's fingertip to a random target.
///
/// - timestep 0.01 x frame skip 2; action 2 in [-1, 1]; limit 50 steps; threshold -3.75.
/// - observation (10): `cos(qpos[0..2])`, `sin(qpos[0..2])`, `qpos[2..4]` (target),
///   `qvel[0..2]`, `(fingertip - target)[0..2]` (body positions).
/// - reward: `-||fingertip - target|| - sum(a^2)`, after the physics step.
/// - never terminates.
/// - reset: `qpos = init + U(-0.1, 0.1)`; the goal is drawn from `U(-0.2, 0.2)^2` until its norm
///   is below 0.2 and written to `qpos[2..4]`; `qvel = init + U(-0.005, 0.005)`, `qvel[2..4] = 0`.
#[derive(Debug, Clone)]
pub struct Reacher {
    config: ReacherConfig,
    fingertip: usize,
    target: usize,
}

impl Reacher {
    /// The environment with default options (not time-limited).
    ///
    /// # Errors
    /// [`EnvsError`] if the embedded model fails to load (it does not).
    pub fn env() -> Result<MujocoEnv<Self>, EnvsError> {
        Self::with_config(ReacherConfig::default())
    }

    /// The environment with the given options.
    ///
    /// # Errors
    /// As [`Reacher::env`].
    pub fn with_config(config: ReacherConfig) -> Result<MujocoEnv<Self>, EnvsError> {
        let sim = MujocoSim::from_xml_str(super::assets::REACHER, 2)?;
        let fingertip = sim.body_id("fingertip")?;
        let target = sim.body_id("target")?;
        MujocoEnv::from_parts(
            sim,
            Self {
                config,
                fingertip,
                target,
            },
        )
    }

    fn tip_minus_target(&self, sim: &MujocoSim) -> [f64; 3] {
        let f = sim.body_xpos(self.fingertip);
        let t = sim.body_xpos(self.target);
        [f[0] - t[0], f[1] - t[1], f[2] - t[2]]
    }
}

impl Task for Reacher {
    fn spec(&self) -> EnvSpec {
        EnvSpec {
            id: "Reacher-v5".into(),
            max_episode_steps: Some(50),
            reward_threshold: Some(-3.75),
            // `rollout --env ID --episodes 100 --seed 0` (uniform actions), mean return.
            random_return: (self.config == ReacherConfig::default()).then_some(-42.833),
        }
    }

    fn observation_dim(&self) -> usize {
        10
    }

    fn observe(&self, sim: &MujocoSim, obs: &mut Vec<f32>) {
        let q = sim.qpos();
        obs.extend(q[..2].iter().map(|v| v.cos() as f32));
        obs.extend(q[..2].iter().map(|v| v.sin() as f32));
        obs.extend(q[2..].iter().map(|&v| v as f32));
        obs.extend(sim.qvel()[..2].iter().map(|&v| v as f32));
        let d = self.tip_minus_target(sim);
        obs.extend([d[0] as f32, d[1] as f32]);
    }

    fn initial_state(&mut self, sim: &MujocoSim, rng: &mut StdRng) -> (Vec<f64>, Vec<f64>) {
        let mut qpos: Vec<f64> = sim
            .init_qpos()
            .iter()
            .map(|q| rng.random_range(-0.1..0.1) + q)
            .collect();
        let goal = loop {
            let g: [f64; 2] = [rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2)];
            if g[0].hypot(g[1]) < 0.2 {
                break g;
            }
        };
        let n = qpos.len();
        qpos[n - 2..].copy_from_slice(&goal);
        let mut qvel: Vec<f64> = sim
            .init_qvel()
            .iter()
            .map(|q| q + rng.random_range(-0.005..0.005))
            .collect();
        let n = qvel.len();
        qvel[n - 2..].fill(0.0);
        (qpos, qvel)
    }

    fn step(
        &mut self,
        sim: &mut MujocoSim,
        env_id: &str,
        action: &[f32],
    ) -> Result<(f64, bool), EnvError> {
        sim.simulate(env_id, action)?;
        let d = self.tip_minus_target(sim);
        let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let reward = -dist * self.config.reward_dist_weight
            - action_sq_norm(action) * self.config.reward_control_weight;
        Ok((reward, false))
    }
}
