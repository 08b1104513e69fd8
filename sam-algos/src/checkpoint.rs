//! Checkpoint plumbing: module and optimiser records as bytes, generator states, checksummed
//! files, and the `checkpoints/` directory of a run (atomic commits, pruning, discovery).
//!
//! A checkpoint is a directory `checkpoints/iter-<N>/` holding one set of files per worker and
//! a `meta.json` that lists every file with its length and FNV-1a 64 checksum. It is written
//! under a temporary name and renamed once every worker has finished, so a process killed
//! mid-write leaves only a `.iter-<N>.tmp` directory behind, which is ignored and removed
//! later; the previous complete checkpoint stays usable.

use crate::AlgoError;
use crate::files::io_err;
use burn::module::Module;
use burn::optim::Optimizer;
use burn::record::{FullPrecisionSettings, NamedMpkBytesRecorder, Recorder};
use burn::tensor::backend::{AutodiffBackend, Backend};
use rand_chacha::ChaCha12Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Version of the checkpoint layout; bumped on incompatible changes.
pub(crate) const FORMAT: u32 = 1;

type Rec = NamedMpkBytesRecorder<FullPrecisionSettings>;

fn ckpt_err(path: &Path, detail: impl std::fmt::Display) -> AlgoError {
    AlgoError::Checkpoint {
        path: path.display().to_string(),
        detail: detail.to_string(),
    }
}

/// A module's parameters as bytes (burn's named MessagePack record, full precision).
pub(crate) fn module_bytes<B: Backend, M: Module<B>>(m: &M) -> Result<Vec<u8>, AlgoError> {
    Rec::default()
        .record(m.clone().into_record(), ())
        .map_err(|e| ckpt_err(Path::new("<module>"), e))
}

/// Loads bytes from [`module_bytes`] into a module of the same architecture.
pub(crate) fn module_from_bytes<B: Backend, M: Module<B>>(
    m: M,
    bytes: Vec<u8>,
    what: &Path,
    device: &B::Device,
) -> Result<M, AlgoError> {
    let record =
        Recorder::<B>::load(&Rec::default(), bytes, device).map_err(|e| ckpt_err(what, e))?;
    Ok(m.load_record(record))
}

/// An optimiser's state (Adam moments and step counts) as bytes.
pub(crate) fn optim_bytes<B, M, O>(o: &O) -> Result<Vec<u8>, AlgoError>
where
    B: AutodiffBackend,
    M: burn::module::AutodiffModule<B>,
    O: Optimizer<M, B>,
{
    Recorder::<B>::record(&Rec::default(), o.to_record(), ())
        .map_err(|e| ckpt_err(Path::new("<optimizer>"), e))
}

/// Loads bytes from [`optim_bytes`] into an optimiser.
pub(crate) fn optim_from_bytes<B, M, O>(
    o: O,
    bytes: Vec<u8>,
    what: &Path,
    device: &B::Device,
) -> Result<O, AlgoError>
where
    B: AutodiffBackend,
    M: burn::module::AutodiffModule<B>,
    O: Optimizer<M, B>,
{
    let record: O::Record =
        Recorder::<B>::load(&Rec::default(), bytes, device).map_err(|e| ckpt_err(what, e))?;
    Ok(o.load_record(record))
}

/// The exact position of a ChaCha generator (seed, stream, word position).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) struct RngState {
    seed: [u8; 32],
    stream: u64,
    word_hi: u64,
    word_lo: u64,
}

impl RngState {
    pub(crate) fn of(rng: &ChaCha12Rng) -> Self {
        let w = rng.get_word_pos();
        Self {
            seed: rng.get_seed(),
            stream: rng.get_stream(),
            word_hi: (w >> 64) as u64,
            word_lo: w as u64,
        }
    }

    pub(crate) fn restore(&self) -> ChaCha12Rng {
        use rand::SeedableRng;
        let mut rng = ChaCha12Rng::from_seed(self.seed);
        rng.set_stream(self.stream);
        rng.set_word_pos((u128::from(self.word_hi) << 64) | u128::from(self.word_lo));
        rng
    }
}

/// FNV-1a 64 of `bytes` (detects damaged files; not a cryptographic hash).
pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// One file of a checkpoint, as listed in `meta.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) struct FileEntry {
    pub name: String,
    pub bytes: u64,
    pub fnv1a: u64,
}

/// Writes `bytes` as `dir/name` and returns its entry.
pub(crate) fn write_file(dir: &Path, name: &str, bytes: &[u8]) -> Result<FileEntry, AlgoError> {
    let p = dir.join(name);
    std::fs::write(&p, bytes).map_err(|e| io_err(&p, e))?;
    Ok(FileEntry {
        name: name.to_string(),
        bytes: bytes.len() as u64,
        fnv1a: fnv1a(bytes),
    })
}

/// Reads `dir/name` and checks it against its entry in `files`.
pub(crate) fn read_file(dir: &Path, name: &str, files: &[FileEntry]) -> Result<Vec<u8>, AlgoError> {
    let p = dir.join(name);
    let entry = files
        .iter()
        .find(|f| f.name == name)
        .ok_or_else(|| ckpt_err(&p, "not listed in meta.json"))?;
    let bytes = std::fs::read(&p).map_err(|e| io_err(&p, e))?;
    if bytes.len() as u64 != entry.bytes || fnv1a(&bytes) != entry.fnv1a {
        return Err(ckpt_err(
            &p,
            format!(
                "damaged: {} bytes with checksum {:016x}, meta.json says {} bytes / {:016x}; \
                 resume from an older checkpoint (delete this one)",
                bytes.len(),
                fnv1a(&bytes),
                entry.bytes,
                entry.fnv1a
            ),
        ));
    }
    Ok(bytes)
}

/// MessagePack encoding of serde state.
pub(crate) fn to_msgpack<T: Serialize>(v: &T) -> Result<Vec<u8>, AlgoError> {
    rmp_serde::to_vec(v).map_err(|e| ckpt_err(Path::new("<state>"), e))
}

/// MessagePack decoding of serde state.
pub(crate) fn from_msgpack<T: serde::de::DeserializeOwned>(
    bytes: &[u8],
    what: &Path,
) -> Result<T, AlgoError> {
    rmp_serde::from_slice(bytes).map_err(|e| ckpt_err(what, e))
}

/// The `checkpoints/` directory of a run.
#[derive(Debug, Clone)]
pub(crate) struct CheckpointDir {
    root: PathBuf,
}

impl CheckpointDir {
    pub(crate) fn new(run_dir: &Path) -> Self {
        Self {
            root: run_dir.join("checkpoints"),
        }
    }

    /// The temporary directory a checkpoint of iteration `it` is written into (created).
    pub(crate) fn staging(&self, it: usize) -> Result<PathBuf, AlgoError> {
        let p = self.root.join(format!(".iter-{it:09}.tmp"));
        std::fs::create_dir_all(&p).map_err(|e| io_err(&p, e))?;
        Ok(p)
    }

    /// Renames a staged checkpoint into place and keeps only the newest `keep`.
    pub(crate) fn commit(
        &self,
        staged: &Path,
        it: usize,
        keep: usize,
    ) -> Result<PathBuf, AlgoError> {
        let done = self.root.join(format!("iter-{it:09}"));
        if done.exists() {
            std::fs::remove_dir_all(&done).map_err(|e| io_err(&done, e))?;
        }
        std::fs::rename(staged, &done).map_err(|e| io_err(&done, e))?;
        let all = self.complete()?;
        for (_, old) in all.iter().rev().skip(keep.max(1)) {
            std::fs::remove_dir_all(old).map_err(|e| io_err(old, e))?;
        }
        // Leftovers of killed writers.
        if let Ok(rd) = std::fs::read_dir(&self.root) {
            for e in rd.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if name.starts_with(".iter-") && e.path() != staged {
                    let _ = std::fs::remove_dir_all(e.path());
                }
            }
        }
        Ok(done)
    }

    /// Complete checkpoints (those with a `meta.json`), oldest first.
    pub(crate) fn complete(&self) -> Result<Vec<(usize, PathBuf)>, AlgoError> {
        let mut out = Vec::new();
        let rd = match std::fs::read_dir(&self.root) {
            Ok(rd) => rd,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
            Err(e) => return Err(io_err(&self.root, e)),
        };
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(n) = name
                .strip_prefix("iter-")
                .and_then(|n| n.parse::<usize>().ok())
                && e.path().join("meta.json").is_file()
            {
                out.push((n, e.path()));
            }
        }
        out.sort();
        Ok(out)
    }

    /// The newest complete checkpoint.
    pub(crate) fn latest(&self) -> Result<Option<(usize, PathBuf)>, AlgoError> {
        Ok(self.complete()?.pop())
    }
}

/// Truncates a CSV log to its header and the rows `keep` accepts (used when resuming: rows
/// written after the checkpoint are dropped and re-made). Written atomically.
pub(crate) fn truncate_csv(path: &Path, keep: impl Fn(&[&str]) -> bool) -> Result<(), AlgoError> {
    let text = std::fs::read_to_string(path).map_err(|e| io_err(path, e))?;
    let mut out = String::with_capacity(text.len());
    for (i, line) in text.lines().enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        // A row cut by a kill has fewer fields than the header: dropped too.
        if i == 0 || (keep(&fields) && line_complete(&text, line)) {
            out.push_str(line);
            out.push('\n');
        }
    }
    crate::files::write_atomic(path, out.as_bytes())
}

fn line_complete(text: &str, line: &str) -> bool {
    let header_fields = text.lines().next().map_or(0, |h| h.split(',').count());
    line.split(',').count() == header_fields
}
