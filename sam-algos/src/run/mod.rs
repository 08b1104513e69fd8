//! What every trainer's run shares: the run directory and its logs, evaluation, checkpoints
//! with bit-exact resume, `run.json`, and loading a run's trained policy back.
//!
//! - [`RunReport`] (what `train_*` return) and [`Progress`] (what they report while running).
//! - [`evaluate`]: the one evaluation loop.
//! - [`RunInfo`] / [`ExpertInfo`]: `run.json`.
//! - [`TrainedPolicy`] + [`Saved`]: a run's final or best policy, acting as its evaluations did.
//! - [`tensorboard`]: the run's TensorBoard event files (`tb/`) and their tags.
//! - One run per directory: a training process holds the directory's lock ([`LOCK_FILE`]), a
//!   new run refuses a directory that holds one, and [`remove_run`] is the explicit way to
//!   replace it.
//!
//! Crate-internal: `checkpoint` (the `RunConfig` a learner's config implements, checkpoint
//! directories, their files and checksums), the run log and the `RunWorker` trait the SAM and
//! GAIL loops drive, and the thread runner. Nothing here imports a learner.

pub(crate) mod checkpoint;
mod info;
mod lock;
mod log;
mod parts;
mod runner;
pub mod tensorboard;
mod trained;

pub use checkpoint::latest_checkpoint;
pub use info::{ExpertInfo, RunInfo, cpu_level, simd_level};
pub(crate) use lock::RunLock;
pub use lock::{LOCK_FILE, ensure_no_run, remove_run};
pub use log::{Progress, RunReport};
pub(crate) use log::{RunLog, RunWorker};
pub use parts::PartsContext;
pub use runner::evaluate;
#[cfg(feature = "mpi")]
pub(crate) use runner::run_process;
pub(crate) use runner::{eval_episodes, run_groups, run_workers};
pub(crate) use trained::save_obs_norm;
pub use trained::{Saved, TrainedPolicy};
