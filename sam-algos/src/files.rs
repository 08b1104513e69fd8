//! File helpers shared by the trainers' run directories: errors, CSV logs, atomic writes.

use crate::AlgoError;
use std::io::Write;
use std::path::{Path, PathBuf};

/// An [`AlgoError::Io`] naming `path`.
pub(crate) fn io_err(path: &Path, e: impl std::fmt::Display) -> AlgoError {
    AlgoError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Creates `dir/name` and writes its header line.
pub(crate) fn create_csv(dir: &Path, name: &str, header: &str) -> Result<std::fs::File, AlgoError> {
    let p = dir.join(name);
    let mut f = std::fs::File::create(&p).map_err(|e| io_err(&p, e))?;
    writeln!(f, "{header}").map_err(|e| io_err(&p, e))?;
    Ok(f)
}

/// A temporary path beside `path`, for writing before an atomic rename.
pub(crate) fn temp_beside(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp{}", std::process::id()))
}

/// Writes `bytes` to a temporary file beside `path`, then renames it over `path`.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), AlgoError> {
    let tmp = temp_beside(path);
    std::fs::write(&tmp, bytes).map_err(|e| io_err(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| io_err(path, e))
}

/// Saves a module as `<stem>.mpk` (burn's named MessagePack record, full precision) through a
/// temporary name and a rename.
pub(crate) fn save_record<B: burn::tensor::backend::Backend, M: burn::module::Module<B>>(
    module: &M,
    stem: &Path,
) -> Result<(), AlgoError> {
    use burn::record::{FullPrecisionSettings, NamedMpkFileRecorder};
    let recorder = NamedMpkFileRecorder::<FullPrecisionSettings>::new();
    // burn's recorders replace the extension of the path they are given, so the temporary
    // name must carry a throwaway extension: `.<stem>.mpk.tmpPID.x` -> `.<stem>.mpk.tmpPID.mpk`.
    let mpk = stem.with_extension("mpk");
    let tmp = PathBuf::from(format!("{}.x", temp_beside(&mpk).display()));
    module
        .clone()
        .save_file(&tmp, &recorder)
        .map_err(|e| io_err(&tmp, e))?;
    std::fs::rename(tmp.with_extension("mpk"), &mpk).map_err(|e| io_err(&mpk, e))
}

/// Reads a config of type `T` from a JSON (`.json`) or TOML (any other extension, typically
/// `.toml`) file. Missing fields take their defaults; unknown fields are refused.
///
/// # Errors
/// [`AlgoError::Io`] if the file cannot be read, [`AlgoError::ConfigFile`] if it does not parse
/// (the message names the offending field and line).
pub fn load_config<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, AlgoError> {
    let text = std::fs::read_to_string(path).map_err(|e| io_err(path, e))?;
    let parsed = if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    {
        // serde_json's own message has the position but not the field: name it.
        let de = &mut serde_json::Deserializer::from_str(&text);
        serde_path_to_error::deserialize(de).map_err(|e| match e.path().to_string() {
            p if p == "." => e.inner().to_string(),
            p => format!("field `{p}`: {}", e.inner()),
        })
    } else {
        toml::from_str(&text).map_err(|e| e.to_string())
    };
    parsed.map_err(|message| AlgoError::ConfigFile {
        path: path.display().to_string(),
        message,
    })
}

/// Worker 0's `metrics.csv` and `eval.csv`: created with their headers for a new run, opened
/// for appending when resuming (after `open_latest` cut them back to the checkpoint). Other
/// workers get `None`s.
pub(crate) fn open_logs(
    run_dir: &Path,
    lead: bool,
    resuming: bool,
    metrics_header: &str,
) -> Result<(Option<std::fs::File>, Option<std::fs::File>), AlgoError> {
    if !lead {
        return Ok((None, None));
    }
    let open = |name: &str, header: &str| {
        if resuming {
            let p = run_dir.join(name);
            std::fs::OpenOptions::new()
                .append(true)
                .open(&p)
                .map_err(|e| io_err(&p, e))
        } else {
            create_csv(run_dir, name, header)
        }
    };
    Ok((
        Some(open("metrics.csv", metrics_header)?),
        Some(open("eval.csv", "seed,interactions,episode,return,length")?),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_errors_name_the_file_the_field_and_the_position() {
        let dir = std::env::temp_dir().join(format!("sam-config-err-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let json = dir.join("bad.json");
        std::fs::write(&json, r#"{"gamma": 0.99, "actor_hidden": [64, "x"]}"#).unwrap();
        let err = load_config::<crate::SamConfig>(&json)
            .unwrap_err()
            .to_string();
        assert!(err.contains("bad.json"), "{err}");
        assert!(err.contains("field `actor_hidden[1]`"), "{err}");
        assert!(err.contains("line 1 column"), "{err}");
        let toml = dir.join("bad.toml");
        std::fs::write(&toml, "gamma = 0.99\nnstep = \"abc\"\n").unwrap();
        let err = load_config::<crate::SamConfig>(&toml)
            .unwrap_err()
            .to_string();
        assert!(err.contains("bad.toml") && err.contains("line 2"), "{err}");
        assert!(err.contains("nstep"), "{err}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
