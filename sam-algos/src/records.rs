//! The bytes of a checkpoint's files: module and optimiser records (burn's named MessagePack,
//! full precision), generator positions, MessagePack state, and files written with their length
//! and FNV-1a 64 checksum and read back against them. A building block: the learners' and the
//! reward's checkpoint files use it, and the run layer's `checkpoints/` directory is made of it.

use crate::AlgoError;
use crate::files::io_err;
use burn::module::Module;
use burn::optim::Optimizer;
use burn::record::{FullPrecisionSettings, NamedMpkBytesRecorder, Recorder};
use burn::tensor::backend::{AutodiffBackend, Backend};
use rand_chacha::ChaCha12Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

type Rec = NamedMpkBytesRecorder<FullPrecisionSettings>;

/// A checkpoint error about `path`.
pub(crate) fn ckpt_err(path: &Path, detail: impl std::fmt::Display) -> AlgoError {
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

pub(crate) use crate::nn::module_from_bytes;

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
    crate::nn::check_record(what, &bytes)?;
    crate::nn::decode_record(what, || {
        let record: O::Record =
            Recorder::<B>::load(&Rec::default(), bytes, device).map_err(|e| ckpt_err(what, e))?;
        Ok(o.load_record(record))
    })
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

/// Writes `bytes` as `dir/name` (synced; fault points `sam::checkpoint` and `sam::write`) and
/// returns its entry.
pub(crate) fn write_file(dir: &Path, name: &str, bytes: &[u8]) -> Result<FileEntry, AlgoError> {
    let p = dir.join(name);
    crate::files::fault("sam::checkpoint").map_err(|e| io_err(&p, e))?;
    crate::files::write_synced(&p, bytes)?;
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
    // The size is checked before reading: a damaged file is never read whole into memory.
    let len = std::fs::metadata(&p).map_err(|e| io_err(&p, e))?.len();
    if len != entry.bytes {
        return Err(ckpt_err(
            &p,
            format!(
                "damaged: {len} bytes, meta.json says {} (the file changed after it was \
                 written)",
                entry.bytes
            ),
        ));
    }
    let bytes = std::fs::read(&p).map_err(|e| io_err(&p, e))?;
    let sum = fnv1a(&bytes);
    if bytes.len() as u64 != entry.bytes || sum != entry.fnv1a {
        return Err(ckpt_err(
            &p,
            format!(
                "damaged: {} bytes with checksum {sum:016x}, meta.json says {} bytes / {:016x} \
                 (the file changed after it was written)",
                bytes.len(),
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
    crate::msgpack_check::check(bytes).map_err(|e| ckpt_err(what, e))?;
    rmp_serde::from_slice(bytes).map_err(|e| ckpt_err(what, e))
}

/// Where a piece of a learner (a reward model, say) writes its trainable state while a
/// checkpoint is staged: every file goes into the checkpoint's directory under the piece's
/// prefix, is synced, and is listed in `meta.json` with its length and checksum when the
/// checkpoint commits. What a piece writes here is exactly what [`StateReader`] gives back on
/// resume; write everything that changes during training (parameters, optimiser state,
/// statistics, counters), or a resumed run will differ from an uninterrupted one.
#[derive(Debug, Clone, Copy)]
pub struct StateWriter<'a> {
    pub(crate) dir: &'a Path,
    pub(crate) prefix: &'a str,
}

impl<'a> StateWriter<'a> {
    /// A writer into the staging directory `dir`, file names prefixed with `prefix`.
    pub(crate) fn new(dir: &'a Path, prefix: &'a str) -> Self {
        Self { dir, prefix }
    }

    fn name(&self, name: &str) -> String {
        format!("{}{name}", self.prefix)
    }

    /// Writes `bytes` as the file `name`.
    ///
    /// # Errors
    /// [`AlgoError::Io`] when the file cannot be written.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<(), AlgoError> {
        write_file(self.dir, &self.name(name), bytes).map(|_| ())
    }

    /// Writes a burn module's parameters (burn's named MessagePack record, full precision).
    ///
    /// # Errors
    /// As [`StateWriter::write`], or [`AlgoError::Checkpoint`] when burn cannot encode it.
    pub fn write_module<B: Backend, M: Module<B>>(
        &self,
        name: &str,
        module: &M,
    ) -> Result<(), AlgoError> {
        self.write(name, &module_bytes(module)?)
    }

    /// Writes an optimiser's state (e.g. Adam's moments) for the module type `M`.
    ///
    /// # Errors
    /// As [`StateWriter::write_module`].
    pub fn write_optimizer<B, M, O>(&self, name: &str, optimizer: &O) -> Result<(), AlgoError>
    where
        B: AutodiffBackend,
        M: burn::module::AutodiffModule<B>,
        O: Optimizer<M, B>,
    {
        self.write(name, &optim_bytes::<B, M, O>(optimizer)?)
    }

    /// Writes any serde value (MessagePack).
    ///
    /// # Errors
    /// As [`StateWriter::write_module`].
    pub fn write_value<T: Serialize>(&self, name: &str, value: &T) -> Result<(), AlgoError> {
        self.write(name, &to_msgpack(value)?)
    }
}

/// What a piece of a learner reads its state back from when a run resumes: the files its
/// [`StateWriter`] wrote into the checkpoint, each checked against its length and checksum in
/// `meta.json` before it is decoded.
#[derive(Debug, Clone)]
pub struct StateReader<'a> {
    pub(crate) dir: &'a Path,
    pub(crate) prefix: &'a str,
    pub(crate) files: &'a [FileEntry],
    /// Files an older checkpoint format kept elsewhere, given back under their current names
    /// (read before the checkpoint's own files).
    pub(crate) migrated: Vec<(String, Vec<u8>)>,
}

impl<'a> StateReader<'a> {
    /// A reader of the committed checkpoint `dir` whose `meta.json` lists `files`.
    pub(crate) fn new(dir: &'a Path, prefix: &'a str, files: &'a [FileEntry]) -> Self {
        Self {
            dir,
            prefix,
            files,
            migrated: Vec::new(),
        }
    }

    /// This reader with the file `name` (without the prefix) given as `bytes`: what an older
    /// format kept in another file.
    pub(crate) fn with_migrated(mut self, name: &str, bytes: Vec<u8>) -> Self {
        self.migrated
            .push((format!("{}{name}", self.prefix), bytes));
        self
    }

    fn name(&self, name: &str) -> String {
        format!("{}{name}", self.prefix)
    }

    /// The path the file `name` has in the checkpoint (for error messages).
    pub fn path(&self, name: &str) -> std::path::PathBuf {
        self.dir.join(self.name(name))
    }

    /// Whether the checkpoint has the file `name`.
    pub fn contains(&self, name: &str) -> bool {
        let full = self.name(name);
        self.migrated.iter().any(|(n, _)| *n == full) || self.files.iter().any(|f| f.name == full)
    }

    /// The bytes of the file `name`, checked against `meta.json`.
    ///
    /// # Errors
    /// [`AlgoError::Checkpoint`] when the file is not listed, or its length or checksum differs
    /// from `meta.json`'s (it changed after it was written); [`AlgoError::Io`] when it cannot be
    /// read.
    pub fn read(&self, name: &str) -> Result<Vec<u8>, AlgoError> {
        let full = self.name(name);
        if let Some((_, bytes)) = self.migrated.iter().find(|(n, _)| *n == full) {
            return Ok(bytes.clone());
        }
        read_file(self.dir, &full, self.files)
    }

    /// Loads a module's parameters written by [`StateWriter::write_module`] into `module` (its
    /// structure: the same layers and sizes).
    ///
    /// # Errors
    /// As [`StateReader::read`], or [`AlgoError::Checkpoint`] when the record does not fit
    /// `module`.
    pub fn read_module<B: Backend, M: Module<B>>(
        &self,
        name: &str,
        module: M,
        device: &B::Device,
    ) -> Result<M, AlgoError> {
        let bytes = self.read(name)?;
        module_from_bytes(module, bytes, &self.path(name), device)
    }

    /// Loads an optimiser's state written by [`StateWriter::write_optimizer`] into `optimizer`.
    ///
    /// # Errors
    /// As [`StateReader::read_module`].
    pub fn read_optimizer<B, M, O>(
        &self,
        name: &str,
        optimizer: O,
        device: &B::Device,
    ) -> Result<O, AlgoError>
    where
        B: AutodiffBackend,
        M: burn::module::AutodiffModule<B>,
        O: Optimizer<M, B>,
    {
        let bytes = self.read(name)?;
        optim_from_bytes::<B, M, O>(optimizer, bytes, &self.path(name), device)
    }

    /// Decodes a serde value written by [`StateWriter::write_value`].
    ///
    /// # Errors
    /// As [`StateReader::read`], or [`AlgoError::Checkpoint`] when it does not decode as `T`.
    pub fn read_value<T: serde::de::DeserializeOwned>(&self, name: &str) -> Result<T, AlgoError> {
        from_msgpack(&self.read(name)?, &self.path(name))
    }
}
