//! MuJoCo continuous-control tasks for `sam`, with exactly Gymnasium v5's semantics.
//!
//! - [`make`] builds a registered task by id, wrapped in its [`TimeLimit`]:
//!   `InvertedPendulum-v5`, `InvertedDoublePendulum-v5`, `Reacher-v5`, `Hopper-v5`,
//!   `Walker2d-v5` ([`ENV_IDS`]).
//! - [`MujocoSim`] is the generic core (model from an MJCF file or string, frame skip, state
//!   get/set, physics stepping with instability detection); a [`Task`] adds observation, reward,
//!   termination and reset distribution; [`MujocoEnv`] joins the two and implements
//!   [`Env`] and [`PhysicsEnv`] (state injection with
//!   [`PhysicsEnv::set_state`]).
//! - [`check_env`] checks any environment against the [`Env`] contract.
//!
//! Observations are `f32` (Gymnasium's are `f64`; the tests check agreement to 1e-6 relative);
//! rewards are `f64`. Bad actions (wrong length, NaN, infinity) and diverging simulations are
//! [`EnvError`]s, never panics or silent resets.
//!
//! The MuJoCo 3.17.0 library is fetched by the build script on first build (see the README).
//!
//! # Example
//! ```
//! use sam_envs::{Env, make};
//!
//! let mut env = make("Hopper-v5")?;
//! assert_eq!(env.observation_space().dim(), 11);
//! assert_eq!(env.action_space().dim(), 3);
//! let mut obs = env.reset(Some(0))?;
//! let mut ret = 0.0;
//! for _ in 0..1000 {
//!     let step = env.step(&[0.0, 0.0, 0.0])?;
//!     ret += step.reward;
//!     obs = step.obs;
//!     if step.terminated || step.truncated {
//!         break;
//!     }
//! }
//! assert!(ret > 0.0 && obs.len() == 11);
//!
//! // Unknown ids list the known ones.
//! let Err(err) = make("Hopper-v9") else { unreachable!() };
//! assert!(err.to_string().contains("known ids: InvertedPendulum-v5"));
//! # Ok::<(), sam_envs::EnvsError>(())
//! ```
//!
//! # Adding your own task
//! A task is a [`Task`] implementation over a [`MujocoSim`] built from your MJCF. This one
//! rewards keeping a hinged pendulum upright:
//! ```
//! use rand::rngs::StdRng;
//! use sam_envs::{Env, EnvError, EnvSpec, EnvsError, MujocoEnv, MujocoSim, Task, check_env};
//!
//! const XML: &str = r#"
//! <mujoco>
//!   <option timestep="0.01"/>
//!   <worldbody>
//!     <body name="pole">
//!       <joint name="hinge" type="hinge" axis="0 1 0" damping="0.1"/>
//!       <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.04" mass="1"/>
//!     </body>
//!   </worldbody>
//!   <actuator><motor joint="hinge" ctrlrange="-1 1" gear="2"/></actuator>
//! </mujoco>"#;
//!
//! struct Upright;
//!
//! impl Task for Upright {
//!     fn spec(&self) -> EnvSpec {
//!         EnvSpec {
//!             id: "Upright-v0".into(),
//!             max_episode_steps: Some(200),
//!             reward_threshold: None,
//!             random_return: None,
//!         }
//!     }
//!     fn observation_dim(&self) -> usize { 3 }
//!     fn observe(&self, sim: &MujocoSim, obs: &mut Vec<f32>) {
//!         let angle = sim.qpos()[0];
//!         obs.extend([angle.cos() as f32, angle.sin() as f32, sim.qvel()[0] as f32]);
//!     }
//!     // initial_state: the default adds U(-0.005, 0.005) to qpos and qvel.
//!     fn step(&mut self, sim: &mut MujocoSim, id: &str, a: &[f32]) -> Result<(f64, bool), EnvError> {
//!         sim.simulate(id, a)?;
//!         let angle = sim.qpos()[0];
//!         Ok((angle.cos(), angle.abs() > 1.5))
//!     }
//! }
//!
//! let sim = MujocoSim::from_xml_str(XML, 2)?;
//! let mut env = MujocoEnv::from_parts(sim, Upright)?.time_limited();
//! check_env(&mut env, 300).expect("the new task honours the Env contract");
//! # Ok::<(), EnvsError>(())
//! ```
#![warn(missing_docs)]

mod env;
mod error;
mod registry;
mod sim;
pub mod tasks;

pub use env::{MujocoEnv, PhysicsEnv, Task, action_sq_norm, uniform_noise_state};
pub use error::EnvsError;
pub use registry::{ENV_IDS, make, make_unlimited};
pub use sam_core::{BoxSpace, Env, EnvError, EnvSpec, Step, TimeLimit, check_env};
pub use sim::MujocoSim;
