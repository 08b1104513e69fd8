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
pub(crate) fn create_csv(dir: &Path, name: &str, header: &str) -> Result<CsvLog, AlgoError> {
    let path = dir.join(name);
    let file = std::fs::File::create(&path).map_err(|e| io_err(&path, e))?;
    let mut log = CsvLog { path, file };
    log.row(format_args!("{header}"))?;
    Ok(log)
}

/// A temporary path beside `path`, for writing before an atomic rename.
pub(crate) fn temp_beside(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp{}", std::process::id()))
}

/// The fault-injection seam of every write path (feature `failpoints`, for tests): the fail
/// point `point` configured as `return(ENOSPC)` (or `EACCES`, `EROFS`, `EIO`, a raw errno) makes
/// the write fail with that OS error, exactly as the kernel would report it. Without the feature
/// this is a no-op the compiler removes.
#[allow(clippy::unnecessary_wraps)]
pub(crate) fn fault(point: &str) -> std::io::Result<()> {
    #[cfg(feature = "failpoints")]
    fail::fail_point!(point, |arg: Option<String>| {
        let code = match arg.as_deref().unwrap_or("EIO") {
            "ENOSPC" => 28,
            "EACCES" => 13,
            "EROFS" => 30,
            "EIO" => 5,
            n => n.parse().unwrap_or(5),
        };
        Err(std::io::Error::from_raw_os_error(code))
    });
    let _ = point;
    Ok(())
}

/// Writes `bytes` as a new file `path` (created or truncated) and syncs it to the disk; a
/// failed write removes what it left. Fault point `sam::write`.
pub(crate) fn write_synced(path: &Path, bytes: &[u8]) -> Result<(), AlgoError> {
    let written = fault("sam::write").and_then(|()| {
        let mut f = std::fs::File::create(path)?;
        f.write_all(bytes)?;
        f.sync_all()
    });
    written.map_err(|e| {
        let _ = std::fs::remove_file(path);
        io_err(path, e)
    })
}

/// Writes `bytes` to a temporary file beside `path`, syncs it, then renames it over `path`: a
/// reader sees the old file or the new one, never a part. A failed write leaves `path` as it
/// was and no temporary file behind.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), AlgoError> {
    let tmp = temp_beside(path);
    write_synced(&tmp, bytes)?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io_err(path, e)
    })
}

/// Reads a small text file (configs, `run.json`, `meta.json`, locks) whole, refusing one larger
/// than `limit` bytes before reading it: a file of the wrong kind (a dataset given as a config,
/// a device) cannot make the reader allocate without bound.
pub(crate) fn read_text_bounded(path: &Path, limit: u64) -> Result<String, AlgoError> {
    String::from_utf8(read_bytes_bounded(path, limit)?).map_err(|e| io_err(path, e))
}

/// Reads a file of at most `limit` bytes whole, never more than `limit + 1` bytes whatever it
/// is (a device or a pipe reports no size).
pub(crate) fn read_bytes_bounded(path: &Path, limit: u64) -> Result<Vec<u8>, AlgoError> {
    use std::io::Read;
    let f = std::fs::File::open(path).map_err(|e| io_err(path, e))?;
    let mut bytes = Vec::new();
    f.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| io_err(path, e))?;
    if bytes.len() as u64 > limit {
        return Err(io_err(
            path,
            format!(
                "larger than {limit} bytes, too large for a file of this kind: is it the right \
                 file?"
            ),
        ));
    }
    Ok(bytes)
}

/// Largest network record read as a policy file (1 GiB; the paper's networks are ~100 KB).
pub(crate) const MAX_RECORD_BYTES: u64 = 1 << 30;

/// Largest config file read (1 MiB; configs are a few hundred bytes).
pub(crate) const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// Largest JSON side file read (`meta.json`, `run.json`, policy descriptions, observation
/// normalisers: 64 MiB, far above what the largest task's files need).
pub(crate) const MAX_JSON_BYTES: u64 = 64 << 20;

/// An append-only CSV log (`metrics.csv`, `eval.csv`): rows are written whole, and a failed
/// write names the file. Fault point `sam::log`.
#[derive(Debug)]
pub(crate) struct CsvLog {
    path: PathBuf,
    file: std::fs::File,
}

impl CsvLog {
    /// Writes one row (a line break is appended).
    pub(crate) fn row(&mut self, row: std::fmt::Arguments<'_>) -> Result<(), AlgoError> {
        let line = format!("{row}\n");
        fault("sam::log")
            .and_then(|()| self.file.write_all(line.as_bytes()))
            .map_err(|e| io_err(&self.path, e))
    }

    /// Flushes the file to the OS.
    pub(crate) fn flush(&mut self) -> Result<(), AlgoError> {
        self.file.flush().map_err(|e| io_err(&self.path, e))
    }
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
    fault("sam::write").map_err(|e| {
        let _ = std::fs::remove_file(tmp.with_extension("mpk"));
        io_err(&mpk, e)
    })?;
    std::fs::rename(tmp.with_extension("mpk"), &mpk).map_err(|e| io_err(&mpk, e))
}

/// Reads a config of type `T` from a JSON (`.json`) or TOML (any other extension, typically
/// `.toml`) file. Missing fields take their defaults; unknown fields are refused.
///
/// # Errors
/// [`AlgoError::Io`] if the file cannot be read, [`AlgoError::ConfigFile`] if it does not parse
/// (the message names the offending field and line).
pub fn load_config<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, AlgoError> {
    let text = read_text_bounded(path, MAX_CONFIG_BYTES)?;
    let format = if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    {
        ConfigFormat::Json
    } else {
        ConfigFormat::Toml
    };
    parse_config(&text, format).map_err(|e| match e {
        AlgoError::ConfigFile { message, .. } => AlgoError::ConfigFile {
            path: path.display().to_string(),
            message,
        },
        other => other,
    })
}

/// The text formats of config files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfigFormat {
    /// TOML (errors give the line and column).
    Toml,
    /// JSON (errors give the field path and the position).
    Json,
}

/// Parses a config of type `T` from `text` (what [`load_config`] does after reading the file).
/// Missing fields take their defaults; unknown fields are refused. The fields are not checked:
/// the trainers check them (`validate` of each config).
///
/// ```
/// use sam_algos::{ConfigFormat, SamConfig, parse_config};
/// let cfg: SamConfig = parse_config("nstep = 5\nactor_lr = 3e-4", ConfigFormat::Toml)?;
/// assert_eq!((cfg.nstep, cfg.actor_lr), (5, 3e-4));
/// let err = parse_config::<SamConfig>(r#"{"nstep": "five"}"#, ConfigFormat::Json).unwrap_err();
/// assert!(err.to_string().contains("field `nstep`"));
/// # Ok::<(), sam_algos::AlgoError>(())
/// ```
///
/// # Errors
/// [`AlgoError::ConfigFile`] (with the path `<text>`) naming the offending field and position.
pub fn parse_config<T: serde::de::DeserializeOwned>(
    text: &str,
    format: ConfigFormat,
) -> Result<T, AlgoError> {
    let parsed = match format {
        ConfigFormat::Json => {
            // serde_json's own message has the position but not the field: name it.
            let de = &mut serde_json::Deserializer::from_str(text);
            serde_path_to_error::deserialize(de).map_err(|e| match e.path().to_string() {
                p if p == "." => e.inner().to_string(),
                p => format!("field `{p}`: {}", e.inner()),
            })
        }
        ConfigFormat::Toml => toml::from_str(text).map_err(|e| e.to_string()),
    };
    parsed.map_err(|message| AlgoError::ConfigFile {
        path: "<text>".into(),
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
) -> Result<(Option<CsvLog>, Option<CsvLog>), AlgoError> {
    if !lead {
        return Ok((None, None));
    }
    let open = |name: &str, header: &str| {
        if resuming {
            open_append(run_dir.join(name))
        } else {
            create_csv(run_dir, name, header)
        }
    };
    Ok((
        Some(open("metrics.csv", metrics_header)?),
        Some(open("eval.csv", EVAL_HEADER)?),
    ))
}

/// The columns of `eval.csv` and of every log of its kind.
pub(crate) const EVAL_HEADER: &str = "seed,interactions,episode,return,length";

/// An existing CSV log opened for appending.
fn open_append(path: PathBuf) -> Result<CsvLog, AlgoError> {
    let file = std::fs::OpenOptions::new()
        .append(true)
        .open(&path)
        .map_err(|e| io_err(&path, e))?;
    Ok(CsvLog { path, file })
}

/// An extra evaluation log of `eval.csv`'s columns (worker 0): created with its header for a
/// new run, or when resuming a run that has none yet; opened for appending otherwise.
pub(crate) fn open_eval_log(
    run_dir: &Path,
    name: &str,
    resuming: bool,
) -> Result<CsvLog, AlgoError> {
    let path = run_dir.join(name);
    if resuming && path.exists() {
        open_append(path)
    } else {
        create_csv(run_dir, name, EVAL_HEADER)
    }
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
