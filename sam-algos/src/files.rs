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
