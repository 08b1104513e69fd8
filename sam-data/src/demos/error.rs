//! Errors of demonstration files.

use std::path::PathBuf;
use thiserror::Error;

/// What can go wrong when reading, writing, validating or selecting demonstrations.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum DemoError {
    /// The file could not be opened, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a readable npz archive (empty, truncated, corrupt, or not a zip file).
    #[error("{origin} is not a readable .npz archive ({reason}); was it fully written?")]
    NotNpz {
        /// File path or `"<reader>"`.
        origin: String,
        /// What the zip or npy reader said.
        reason: String,
    },
    /// The keys match none of the supported layouts.
    #[error(
        "{origin}: cannot tell the layout from its keys [{}]; expected the native layout \
         (metadata, lengths, obs, actions, ...), the SAM layout (obs0, acs, env_rews, dones1, obs1, \
         ep_lens, ep_env_rets) or the baselines layout (obs, acs, rews, ep_rets)", keys.join(", ")
    )]
    UnknownLayout {
        /// File path.
        origin: String,
        /// Keys present.
        keys: Vec<String>,
    },
    /// A key the layout needs is missing.
    #[error("{origin}: key `{key}` of the {layout} layout is missing (keys present: {})", present.join(", "))]
    MissingKey {
        /// File path.
        origin: String,
        /// Missing key.
        key: &'static str,
        /// Layout name.
        layout: &'static str,
        /// Keys present.
        present: Vec<String>,
    },
    /// An array holds pickled Python objects.
    #[error(
        "{origin}: array `{key}` is a numpy object (pickled) array, which is never loaded (pickles \
         can run code). Convert the file to dense arrays first:\n  \
         python3 tools/convert_object_npz.py {origin} converted.npz\n\
         (it pads per-trajectory arrays to (trajectories, T, dim) and keeps ep_lens)"
    )]
    Pickled {
        /// File path.
        origin: String,
        /// Offending key.
        key: String,
    },
    /// An array has an unsupported element type.
    #[error("{origin}: array `{key}` has dtype {dtype}; expected a numeric or boolean dtype")]
    DType {
        /// File path.
        origin: String,
        /// Offending key.
        key: String,
        /// The dtype found.
        dtype: String,
    },
    /// An array has a shape that does not fit the layout, or arrays disagree in length.
    #[error("{origin}: {detail}")]
    Shape {
        /// File path.
        origin: String,
        /// What does not fit.
        detail: String,
    },
    /// An array header claims more data than the file holds or than the configured limit.
    #[error(
        "{origin}: array `{key}` claims {claimed} bytes but {limit_what} is {limit} bytes; the \
         file is corrupt, or raise LoadOptions::max_array_bytes"
    )]
    TooLarge {
        /// File path.
        origin: String,
        /// Offending key.
        key: String,
        /// Bytes the header claims.
        claimed: u64,
        /// Which limit applies.
        limit_what: &'static str,
        /// The limit.
        limit: u64,
    },
    /// A value is NaN or infinite.
    #[error("{origin}: `{key}` has a non-finite value ({value}) at flat index {index}")]
    NonFinite {
        /// File path.
        origin: String,
        /// Offending key.
        key: String,
        /// Flat index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// Values that must agree do not (for example stored returns and summed rewards).
    #[error("{origin}: {detail}")]
    Inconsistent {
        /// File path.
        origin: String,
        /// What disagrees.
        detail: String,
    },
    /// The file holds no transition.
    #[error("{origin}: no trajectory with at least one transition")]
    Empty {
        /// File path.
        origin: String,
    },
    /// The demonstrations do not fit the environment they are used with.
    #[error(
        "demonstrations have {what} dimension {got} but {env} needs {expected}; were they \
         recorded on another task?"
    )]
    EnvMismatch {
        /// `observation` or `action`.
        what: &'static str,
        /// Environment id.
        env: String,
        /// The env's dimension.
        expected: usize,
        /// The demonstrations' dimension.
        got: usize,
    },
    /// A selection parameter is out of range.
    #[error("invalid {name} = {value}: {expected}")]
    Invalid {
        /// Parameter name.
        name: &'static str,
        /// Given value.
        value: String,
        /// What is required.
        expected: String,
    },
    /// The file is not a readable HDF5 file, or its HDF5 content is not a Minari or D4RL
    /// dataset sam can read.
    #[error("{origin}: {reason}")]
    Hdf5 {
        /// File path.
        origin: String,
        /// What the HDF5 reader said or what does not fit.
        reason: String,
    },
    /// The file is HDF5 (a Minari or D4RL dataset) but this build reads HDF5 only with the
    /// `hdf5` feature.
    #[error(
        "{origin} is an HDF5 file (a Minari or D4RL dataset), which this build cannot read: \
         enable the `hdf5` feature (`sam` has it by default; for `sam-data` add \
         `features = [\"hdf5\"]` to the dependency, or pass `--features hdf5` to cargo)"
    )]
    Hdf5Disabled {
        /// File path.
        origin: String,
    },
    /// The environment or the actor failed during recording.
    #[error("recording failed: {0}")]
    Record(String),
}
