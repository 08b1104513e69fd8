//! [`MujocoEnv`]: a [`Task`] on top of a [`MujocoSim`], implementing [`Env`].

use crate::{EnvsError, MujocoSim};
use rand::{Rng, SeedableRng, rngs::StdRng};
use sam_core::{BoxSpace, Env, EnvError, EnvSnapshot, EnvSpec, Step, TimeLimit, validate_action};

/// The task-specific part of a MuJoCo environment: observation, reward, termination, reset
/// distribution. [`MujocoEnv`] supplies everything else (seeding, validation, state injection,
/// the [`Env`] implementation).
///
/// See the [crate docs](crate#adding-your-own-task) for a complete task in a few dozen lines.
pub trait Task: Send {
    /// Id, default step limit and reward threshold.
    fn spec(&self) -> EnvSpec;

    /// Length of the observation vector.
    fn observation_dim(&self) -> usize;

    /// Writes the current observation into `obs` (which arrives empty).
    fn observe(&self, sim: &MujocoSim, obs: &mut Vec<f32>);

    /// Draws an initial `(qpos, qvel)` after `mj_resetData`. The default adds `U(-0.005, 0.005)`
    /// noise to the model's initial state (Gymnasium's Hopper and Walker2d).
    fn initial_state(&mut self, sim: &MujocoSim, rng: &mut StdRng) -> (Vec<f64>, Vec<f64>) {
        uniform_noise_state(sim, rng, 5e-3, 5e-3)
    }

    /// Advances the physics with [`MujocoSim::simulate`] and returns `(reward, terminated)`.
    ///
    /// `action` has already been checked for length and finiteness.
    ///
    /// # Errors
    /// Whatever [`MujocoSim::simulate`] reports.
    fn step(
        &mut self,
        sim: &mut MujocoSim,
        env_id: &str,
        action: &[f32],
    ) -> Result<(f64, bool), EnvError>;
}

/// `init_qpos + U(-qpos_scale, qpos_scale)`, `init_qvel + U(-qvel_scale, qvel_scale)`.
pub fn uniform_noise_state(
    sim: &MujocoSim,
    rng: &mut StdRng,
    qpos_scale: f64,
    qvel_scale: f64,
) -> (Vec<f64>, Vec<f64>) {
    let qpos = sim
        .init_qpos()
        .iter()
        .map(|q| q + rng.random_range(-qpos_scale..qpos_scale))
        .collect();
    let qvel = sim
        .init_qvel()
        .iter()
        .map(|q| q + rng.random_range(-qvel_scale..qvel_scale))
        .collect();
    (qpos, qvel)
}

/// Squared norm of an action, computed in `f32` like Gymnasium's `np.sum(np.square(action))` on
/// its float32 actions.
pub fn action_sq_norm(action: &[f32]) -> f64 {
    f64::from(action.iter().map(|a| a * a).sum::<f32>())
}

/// An environment whose physical state can be read and injected (for tests against Gymnasium and
/// for starting episodes from chosen states).
pub trait PhysicsEnv: Env {
    /// Generalised positions.
    fn qpos(&self) -> &[f64];
    /// Generalised velocities.
    fn qvel(&self) -> &[f64];
    /// Sets the state (then `mj_forward`) and returns the observation there. The environment is
    /// ready to step afterwards, as after a reset.
    ///
    /// # Errors
    /// [`EnvError::StateDim`] or [`EnvError::NonFiniteState`].
    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<Vec<f32>, EnvError>;
}

/// A MuJoCo environment: a [`MujocoSim`] driven by a [`Task`].
#[derive(Debug)]
pub struct MujocoEnv<T> {
    sim: MujocoSim,
    task: T,
    spec: EnvSpec,
    obs_space: BoxSpace,
    rng: StdRng,
    ready: bool,
    // For snapshots: the generator is replayed from its last seed, and the physics from the
    // state before the last operation (see `Env::snapshot`).
    seed: u64,
    resets_since_seed: u64,
    last: LastOp,
}

/// How the current physics state was produced, so that a snapshot can reproduce it exactly
/// (derived quantities included).
#[derive(Debug, Clone)]
enum LastOp {
    /// `mj_forward` on this raw state (after a reset or `set_state`).
    Forwarded(Vec<f64>),
    /// `simulate(action)` from this raw state.
    Stepped(Vec<f64>, Vec<f32>),
}

const SNAPSHOT_FORWARDED: u64 = 1;
const SNAPSHOT_STEPPED: u64 = 2;

impl<T: Task> MujocoEnv<T> {
    /// Joins a simulation and a task.
    ///
    /// # Errors
    /// [`EnvsError::Incompatible`] when the task's observation does not have the length it declares.
    pub fn from_parts(sim: MujocoSim, task: T) -> Result<Self, EnvsError> {
        let spec = task.spec();
        let mut obs = Vec::new();
        task.observe(&sim, &mut obs);
        if obs.len() != task.observation_dim() {
            return Err(EnvsError::Incompatible(format!(
                "{}: observe() wrote {} values but observation_dim() is {}",
                spec.id,
                obs.len(),
                task.observation_dim()
            )));
        }
        Ok(Self {
            obs_space: BoxSpace::unbounded(task.observation_dim()),
            sim,
            task,
            spec,
            rng: StdRng::seed_from_u64(0),
            ready: false,
            seed: 0,
            resets_since_seed: 0,
            last: LastOp::Forwarded(Vec::new()),
        })
    }

    /// Wraps the environment in a [`TimeLimit`] of the task's default step limit (if it has one,
    /// else `u32::MAX` steps).
    pub fn time_limited(self) -> TimeLimit<Self> {
        let limit = self.spec.max_episode_steps.unwrap_or(u32::MAX as usize);
        TimeLimit::new(self, limit)
    }

    /// The simulation.
    pub fn sim(&self) -> &MujocoSim {
        &self.sim
    }

    /// The task.
    pub fn task(&self) -> &T {
        &self.task
    }

    /// The current observation.
    pub fn observation(&self) -> Vec<f32> {
        let mut obs = Vec::with_capacity(self.obs_space.dim());
        self.task.observe(&self.sim, &mut obs);
        obs
    }
}

impl<T: Task> Env for MujocoEnv<T> {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }

    fn action_space(&self) -> &BoxSpace {
        self.sim.action_space()
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f32>, EnvError> {
        if let Some(seed) = seed {
            self.rng = StdRng::seed_from_u64(seed);
            self.seed = seed;
            self.resets_since_seed = 0;
        }
        self.resets_since_seed += 1;
        self.sim.reset_data();
        let (qpos, qvel) = self.task.initial_state(&self.sim, &mut self.rng);
        self.set_state(&qpos, &qvel)
    }

    /// `[time, qpos, qvel, act, qacc_warmstart]` before the last operation and the operation
    /// (a forward pass, or a step with its action), plus the generator's seed and the number of
    /// resets since: restoring replays them, so derived quantities (body positions computed
    /// inside the last step, which rewards read) are reproduced bit for bit.
    fn snapshot(&self) -> Result<EnvSnapshot, EnvError> {
        let (kind, mut reals) = match &self.last {
            LastOp::Forwarded(raw) => (SNAPSHOT_FORWARDED, raw.clone()),
            LastOp::Stepped(raw, action) => {
                let mut r = raw.clone();
                r.extend(action.iter().map(|&a| f64::from(a)));
                (SNAPSHOT_STEPPED, r)
            }
        };
        if !self.ready {
            reals.clear();
        }
        Ok(EnvSnapshot {
            env: self.spec.id.clone(),
            reals,
            words: vec![
                u64::from(self.ready),
                self.seed,
                self.resets_since_seed,
                kind,
            ],
        })
    }

    fn restore(&mut self, snapshot: &EnvSnapshot) -> Result<(), EnvError> {
        let bad = |detail: String| EnvError::Snapshot {
            env: self.spec.id.clone(),
            detail,
        };
        if snapshot.env != self.spec.id {
            return Err(bad(format!("it was taken from {}", snapshot.env)));
        }
        let [ready, seed, resets, kind] = snapshot.words[..] else {
            return Err(bad(format!(
                "{} integer words, expected 4",
                snapshot.words.len()
            )));
        };
        // The generator: reseed and replay the resets since.
        self.rng = StdRng::seed_from_u64(seed);
        for _ in 0..resets {
            let _ = self.task.initial_state(&self.sim, &mut self.rng);
        }
        self.seed = seed;
        self.resets_since_seed = resets;
        if ready == 0 {
            self.ready = false;
            return Ok(());
        }
        let n = self.sim.raw_state_len();
        match kind {
            SNAPSHOT_FORWARDED if snapshot.reals.len() == n => {
                self.sim.set_raw_state(&snapshot.reals)?;
                self.sim.forward();
                self.last = LastOp::Forwarded(snapshot.reals.clone());
            }
            SNAPSHOT_STEPPED if snapshot.reals.len() == n + self.sim.action_space().dim() => {
                let (raw, action) = snapshot.reals.split_at(n);
                let action: Vec<f32> = action.iter().map(|&a| a as f32).collect();
                self.sim.set_raw_state(raw)?;
                self.sim.simulate(&self.spec.id, &action)?;
                self.last = LastOp::Stepped(raw.to_vec(), action);
            }
            _ => {
                return Err(bad(format!(
                    "kind {kind} with {} reals does not fit this model ({n} state values)",
                    snapshot.reals.len()
                )));
            }
        }
        self.ready = true;
        Ok(())
    }

    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        if !self.ready {
            return Err(EnvError::NeedsReset(self.spec.id.clone()));
        }
        validate_action(&self.spec.id, self.sim.action_space(), action)?;
        let pre = self.sim.raw_state();
        self.last = LastOp::Stepped(pre, action.to_vec());
        match self.task.step(&mut self.sim, &self.spec.id, action) {
            Ok((reward, terminated)) => Ok(Step {
                obs: self.observation(),
                reward,
                terminated,
                truncated: false,
            }),
            Err(e) => {
                // The data is no longer a valid continuation of the episode.
                self.ready = false;
                Err(e)
            }
        }
    }
}

impl<T: Task> PhysicsEnv for MujocoEnv<T> {
    fn qpos(&self) -> &[f64] {
        self.sim.qpos()
    }

    fn qvel(&self) -> &[f64] {
        self.sim.qvel()
    }

    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<Vec<f32>, EnvError> {
        self.sim.set_state(qpos, qvel)?;
        self.last = LastOp::Forwarded(self.sim.raw_state());
        self.ready = true;
        Ok(self.observation())
    }
}

impl<E: PhysicsEnv> PhysicsEnv for TimeLimit<E> {
    fn qpos(&self) -> &[f64] {
        self.inner().qpos()
    }
    fn qvel(&self) -> &[f64] {
        self.inner().qvel()
    }
    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<Vec<f32>, EnvError> {
        self.inner_mut().set_state(qpos, qvel)
    }
}

impl<E: PhysicsEnv + ?Sized> PhysicsEnv for Box<E> {
    fn qpos(&self) -> &[f64] {
        (**self).qpos()
    }
    fn qvel(&self) -> &[f64] {
        (**self).qvel()
    }
    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<Vec<f32>, EnvError> {
        (**self).set_state(qpos, qvel)
    }
}
