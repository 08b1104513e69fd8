//! One run per directory: the lock a training process holds on its run directory, and the one
//! explicit way to replace a run.
//!
//! The lock is the file `.lock` in the run directory, created exclusively, holding the owner's
//! process id and host name. A lock whose process no longer runs on this host (killed, crashed)
//! is stale and taken over; a live one refuses the second process with
//! [`AlgoError::RunDirInUse`]. The lock is removed when the run ends, successfully or not.

use crate::AlgoError;
use crate::files::io_err;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The lock file's name inside a run directory.
pub const LOCK_FILE: &str = ".lock";

/// Files whose presence means a directory holds a run (of any trainer); so does a complete
/// checkpoint (a leftover staging directory alone does not).
const RUN_MARKERS: [&str; 2] = ["config.json", "run.json"];

/// Held for the whole of a run; removes its lock file when dropped.
#[derive(Debug)]
pub(crate) struct RunLock {
    path: PathBuf,
    owner: String,
}

pub(crate) fn this_host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .map(|h| h.trim().to_string())
        .unwrap_or_default()
}

/// Whether process `pid` runs on this host; `None` when that cannot be known (no `/proc`).
fn alive(pid: u32) -> Option<bool> {
    let proc = Path::new("/proc");
    if !proc.join("self").exists() {
        return None;
    }
    // A zombie (killed, not yet reaped) holds nothing.
    let stat = std::fs::read_to_string(proc.join(pid.to_string()).join("stat"));
    Some(stat.is_ok_and(|s| {
        let state = s
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.trim_start().chars().next());
        !matches!(state, Some('Z' | 'X'))
    }))
}

impl RunLock {
    /// Takes the lock of `run_dir` (created if missing).
    ///
    /// # Errors
    /// [`AlgoError::RunDirInUse`] when a live process (or one on another host, whose liveness
    /// cannot be checked) holds it; [`AlgoError::Io`] when the directory or the file cannot be
    /// written.
    pub(crate) fn acquire(run_dir: &Path) -> Result<Self, AlgoError> {
        std::fs::create_dir_all(run_dir).map_err(|e| io_err(run_dir, e))?;
        let path = run_dir.join(LOCK_FILE);
        let owner = format!("{} {}", std::process::id(), this_host());
        // Two attempts: the second after removing a stale lock.
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    f.write_all(owner.as_bytes())
                        .and_then(|()| f.sync_all())
                        .map_err(|e| io_err(&path, e))?;
                    return Ok(Self { path, owner });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let text = crate::files::read_text_bounded(&path, 4096).unwrap_or_default();
                    let mut fields = text.split_whitespace();
                    let pid = fields.next().and_then(|p| p.parse::<u32>().ok());
                    let host = fields.next().unwrap_or("").to_string();
                    let stale = match pid {
                        // Unreadable or half-written: its writer died while writing it.
                        None => true,
                        Some(pid) if host == this_host() => alive(pid) == Some(false),
                        Some(_) => false,
                    };
                    if !stale {
                        return Err(AlgoError::RunDirInUse {
                            path: run_dir.display().to_string(),
                            pid: pid.unwrap_or(0),
                            host,
                        });
                    }
                    std::fs::remove_file(&path)
                        .or_else(|e| {
                            if e.kind() == std::io::ErrorKind::NotFound {
                                Ok(())
                            } else {
                                Err(e)
                            }
                        })
                        .map_err(|e| io_err(&path, e))?;
                }
                Err(e) => return Err(io_err(&path, e)),
            }
        }
        Err(AlgoError::Io {
            path: path.display().to_string(),
            message: "another process took the lock at the same moment".into(),
        })
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // Only our own lock (a process that took over a lock it judged stale owns it now).
        if std::fs::read_to_string(&self.path).is_ok_and(|t| t == self.owner) {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Refuses a new run in a directory that already holds one (a `config.json`, `run.json` or
/// complete checkpoint of any trainer); a missing or unrelated directory is fine. The trainers
/// call it themselves; call it first to fail before printing or creating anything.
///
/// # Errors
/// [`AlgoError::RunExists`] naming what is there and the ways on.
pub fn ensure_no_run(run_dir: &Path) -> Result<(), AlgoError> {
    let mut present: Vec<&str> = RUN_MARKERS
        .into_iter()
        .filter(|m| run_dir.join(m).exists())
        .collect();
    if crate::run::latest_checkpoint(run_dir).is_ok_and(|c| c.is_some()) {
        present.push("a complete checkpoint");
    }
    if present.is_empty() {
        return Ok(());
    }
    let what = crate::run::RunInfo::load(run_dir)
        .map(|i| {
            format!(
                "{} on {}, seed {}, {} interactions planned",
                i.algorithm, i.env, i.seed, i.interactions
            )
        })
        .unwrap_or_else(|_| format!("it has {}", present.join(", ")));
    Err(AlgoError::RunExists {
        path: run_dir.display().to_string(),
        what,
    })
}

/// Deletes the run in `run_dir` (the directory and everything in it), to start a new one there:
/// what `--overwrite` does. Refuses while a process holds the run's lock, and refuses a
/// directory that does not hold a run (so a mistyped path deletes nothing). A missing directory
/// is fine.
///
/// # Errors
/// [`AlgoError::RunDirInUse`] while the run is in use; [`AlgoError::Io`] for a directory that
/// holds no run or cannot be removed.
pub fn remove_run(run_dir: &Path) -> Result<(), AlgoError> {
    if !run_dir.exists() {
        return Ok(());
    }
    if ensure_no_run(run_dir).is_ok() {
        return Err(AlgoError::Io {
            path: run_dir.display().to_string(),
            message: "holds no run (no config.json, run.json or complete checkpoint): not \
                      deleting it"
                .into(),
        });
    }
    let lock = RunLock::acquire(run_dir)?;
    std::fs::remove_dir_all(run_dir).map_err(|e| io_err(run_dir, e))?;
    // The lock file went with the directory; dropping the guard finds nothing to remove.
    drop(lock);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("sam-lock-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_second_holder_is_refused_until_the_first_lets_go() {
        let d = tmp("second");
        let first = RunLock::acquire(&d).unwrap();
        let err = RunLock::acquire(&d).unwrap_err().to_string();
        assert!(err.contains("in use by process"), "{err}");
        assert!(err.contains(&std::process::id().to_string()), "{err}");
        drop(first);
        assert!(!d.join(LOCK_FILE).exists(), "lock removed");
        drop(RunLock::acquire(&d).unwrap());
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn stale_and_half_written_locks_are_taken_over() {
        let d = tmp("stale");
        std::fs::create_dir_all(&d).unwrap();
        // A pid that cannot run (above Linux's pid_max limit of 2^22).
        std::fs::write(d.join(LOCK_FILE), format!("4194305 {}", this_host())).unwrap();
        let lock = RunLock::acquire(&d).unwrap();
        let text = std::fs::read_to_string(d.join(LOCK_FILE)).unwrap();
        assert!(text.starts_with(&std::process::id().to_string()), "{text}");
        drop(lock);
        std::fs::write(d.join(LOCK_FILE), "").unwrap();
        drop(RunLock::acquire(&d).unwrap());
        // Another host's lock cannot be checked: refused.
        std::fs::write(d.join(LOCK_FILE), "1 some-other-host").unwrap();
        let err = RunLock::acquire(&d).unwrap_err().to_string();
        assert!(err.contains("some-other-host"), "{err}");
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn remove_run_deletes_runs_only() {
        let d = tmp("remove");
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("notes.txt"), "mine").unwrap();
        let err = remove_run(&d).unwrap_err().to_string();
        assert!(err.contains("holds no run"), "{err}");
        assert!(d.join("notes.txt").exists());
        std::fs::write(d.join("config.json"), "{}").unwrap();
        let held = RunLock::acquire(&d).unwrap();
        assert!(remove_run(&d).is_err(), "in use");
        drop(held);
        remove_run(&d).unwrap();
        assert!(!d.exists());
        remove_run(&d).unwrap();
    }
}
