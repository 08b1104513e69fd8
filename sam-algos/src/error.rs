//! Errors of sam-algos.

use thiserror::Error;

/// What can go wrong when configuring, training, checkpointing or evaluating a learner.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum AlgoError {
    /// A configuration value is out of range.
    #[error("invalid config field `{field}` = {value}: {expected}")]
    Config {
        /// Field name.
        field: &'static str,
        /// Given value.
        value: String,
        /// What is required.
        expected: &'static str,
    },
    /// A config file does not parse or has unknown fields.
    #[error(
        "config file {path}: {message} (fields and defaults: SamConfig / GailConfig / BcConfig docs)"
    )]
    ConfigFile {
        /// File path.
        path: String,
        /// What is wrong, with the field and position.
        message: String,
    },
    /// The environment failed.
    #[error(transparent)]
    Env(#[from] sam_core::EnvError),
    /// A buffer rejected data.
    #[error(transparent)]
    Data(#[from] sam_data::DataError),
    /// Demonstrations could not be used.
    #[error(transparent)]
    Demo(#[from] sam_data::DemoError),
    /// A training quantity became NaN or infinite.
    #[error(
        "{what} became non-finite ({value}) at update {update}; lower the learning rate or check rewards"
    )]
    NonFinite {
        /// Which quantity.
        what: &'static str,
        /// The value.
        value: f64,
        /// Update counter.
        update: usize,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {message}")]
    Io {
        /// File path.
        path: String,
        /// What failed.
        message: String,
    },
    /// Another process holds the run directory's lock.
    #[error(
        "run directory {path} is in use by process {pid} on host {host} (lock file {path}/.lock): \
         wait for that run to end or stop it, or choose another directory; if no such process \
         runs, delete the lock file"
    )]
    RunDirInUse {
        /// The run directory.
        path: String,
        /// The owner's process id (0 if unreadable).
        pid: u32,
        /// The owner's host name.
        host: String,
    },
    /// A new run was asked for in a directory that already holds one.
    #[error(
        "{path} already holds a run ({what}): continue it with `--resume {path}` (`resume_*`), \
         replace it with `--overwrite` (`sam_algos::run::remove_run`), or choose another \
         directory"
    )]
    RunExists {
        /// The run directory.
        path: String,
        /// What is there.
        what: String,
    },
    /// A checkpoint does not fit the network it is loaded into.
    #[error("checkpoint {path} does not fit: {detail}")]
    Checkpoint {
        /// File path.
        path: String,
        /// What does not fit.
        detail: String,
    },
}
