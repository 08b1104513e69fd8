//! Entry points for fuzzing the decoders of every file the library reads back (feature
//! `fuzzing`; not part of the stable API). Each takes arbitrary bytes and must return `Ok` or
//! an [`AlgoError`] with a message - never panic, never allocate more than a bounded multiple of
//! the input. The `cargo fuzz` targets in `fuzz/` and the seeded mutation test
//! (`tests/hostile_inputs.rs`) call them.

use crate::AlgoError;
use crate::run::checkpoint::{RunMeta, from_msgpack};
use std::path::Path;

fn text(bytes: &[u8]) -> Result<&str, AlgoError> {
    std::str::from_utf8(bytes).map_err(|e| AlgoError::ConfigFile {
        path: "<fuzz>".into(),
        message: e.to_string(),
    })
}

/// A config file's text as each config type (SAM, GAIL, BC), in TOML and in JSON, then
/// checked: `Ok` when one of them accepts it.
///
/// # Errors
/// The first parse or validation error when none does.
pub fn config(bytes: &[u8]) -> Result<(), AlgoError> {
    use crate::{BcConfig, ConfigFormat, GailConfig, SamConfig, parse_config};
    let t = text(bytes)?;
    let mut first = None;
    for format in [ConfigFormat::Toml, ConfigFormat::Json] {
        let results = [
            parse_config::<SamConfig>(t, format).and_then(|c| c.validate()),
            parse_config::<GailConfig>(t, format).and_then(|c| c.validate()),
            parse_config::<BcConfig>(t, format).and_then(|c| c.validate()),
        ];
        for r in results {
            match r {
                Ok(()) => return Ok(()),
                Err(e) => {
                    first.get_or_insert(e);
                }
            }
        }
    }
    first.map_or(Ok(()), Err)
}

/// A checkpoint's `meta.json` of a SAM or a GAIL run (as its `algorithm` says), with its
/// config checked.
///
/// # Errors
/// The parse or validation error.
pub fn checkpoint_meta(bytes: &[u8]) -> Result<(), AlgoError> {
    let t = text(bytes)?;
    let bad = |e: serde_json::Error| AlgoError::Checkpoint {
        path: "<meta.json>".into(),
        detail: e.to_string(),
    };
    #[derive(serde::Deserialize)]
    struct Algorithm {
        algorithm: String,
    }
    let a: Algorithm = serde_json::from_str(t).map_err(bad)?;
    if a.algorithm.starts_with("gail") {
        let m: RunMeta<crate::GailConfig> = serde_json::from_str(t).map_err(bad)?;
        m.config.validate()
    } else {
        let m: RunMeta<crate::SamConfig> = serde_json::from_str(t).map_err(bad)?;
        m.config.validate()
    }
}

/// A SAM collector's state file (`c<k>-state.msgpack`): replay memory, noise, generator, env
/// snapshot, stored rewards; the replay memory checked as a resume checks it.
///
/// # Errors
/// A decoding or consistency error.
pub fn sam_collector_state(bytes: &[u8]) -> Result<(), AlgoError> {
    let s: crate::sam::state::CollectorState = from_msgpack(bytes, Path::new("<collector>"))?;
    if let Some(r) = &s.replay {
        r.validate()?;
    }
    Ok(())
}

/// A SAM learner's state file (`learner-state.msgpack`).
///
/// # Errors
/// A decoding error.
pub fn sam_learner_state(bytes: &[u8]) -> Result<(), AlgoError> {
    from_msgpack::<crate::sam::state::LearnerState>(bytes, Path::new("<learner>")).map(|_| ())
}

/// A GAIL worker's state file.
///
/// # Errors
/// A decoding error.
pub fn gail_state(bytes: &[u8]) -> Result<(), AlgoError> {
    from_msgpack::<crate::gail::worker::GailState>(bytes, Path::new("<gail>")).map(|_| ())
}

/// A worker's env snapshot and observation (`w<k>-run.msgpack`).
///
/// # Errors
/// A decoding error.
pub fn run_state(bytes: &[u8]) -> Result<(), AlgoError> {
    from_msgpack::<crate::run::checkpoint::RunState>(bytes, Path::new("<run state>")).map(|_| ())
}

/// A network record (`*.mpk`) loaded into an InvertedPendulum-sized actor (4 observations,
/// 64-64 hidden units with layer norm, 1 action), as a resume loads one.
///
/// # Errors
/// A decoding error, or a record that does not fit the architecture.
pub fn actor_record(bytes: &[u8]) -> Result<(), AlgoError> {
    use crate::nn::{Activation, DeterministicActor, Init};
    let space =
        sam_core::BoxSpace::new(vec![-3.0], vec![3.0]).map_err(|e| AlgoError::Checkpoint {
            path: "<actor>".into(),
            detail: e.to_string(),
        })?;
    let dev = Default::default();
    let actor = DeterministicActor::<crate::Cpu>::new(
        4,
        &space,
        &[64, 64],
        Activation::LeakyRelu(0.2),
        true,
        Init::HeNormal,
        &dev,
    );
    crate::run::checkpoint::module_from_bytes(actor, bytes.to_vec(), Path::new("<actor>"), &dev)
        .map(|_| ())
}
