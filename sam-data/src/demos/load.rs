//! [`Demonstrations::load`]: the file's format told from its signature or path, then the npz
//! reader (`npz.rs`) or the HDF5 one (`hdf5.rs`, feature `hdf5`).

#[cfg(feature = "hdf5")]
use super::checks::check_returns;
use super::{DemoError, Demonstrations, Layout, LoadOptions};
use std::fs::File;
use std::io::{BufReader, Read, Seek};
use std::path::Path;

/// The first bytes of every HDF5 file (a superblock at offset 0, as h5py and Minari write).
const HDF5_SIGNATURE: &[u8; 8] = b"\x89HDF\r\n\x1a\n";

/// Reads into `buf` until it is full or the reader ends; the number of bytes read.
fn read_up_to(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// A Minari dataset (directory or its HDF5 file) or a D4RL-style file.
#[cfg(feature = "hdf5")]
fn load_hdf5(path: &Path, opts: &LoadOptions) -> Result<Demonstrations, DemoError> {
    let file = super::hdf5::resolve(path)?;
    let demos = super::hdf5::load(&file, opts)?;
    check_returns(&file.display().to_string(), &demos.trajectories)?;
    Ok(demos)
}

#[cfg(not(feature = "hdf5"))]
fn load_hdf5(path: &Path, _opts: &LoadOptions) -> Result<Demonstrations, DemoError> {
    Err(DemoError::Hdf5Disabled {
        origin: path.display().to_string(),
    })
}

impl Demonstrations {
    /// Loads a file in any supported layout, detected from its keys.
    ///
    /// `path` may be an `.npz` file (native, SAM or baselines layout), or, with the `hdf5`
    /// feature, a Farama Minari dataset - its directory (`<id>/`, holding
    /// `data/main_data.hdf5`), its `data/` directory or its `main_data.hdf5` - or a D4RL-style
    /// HDF5 file; HDF5 is recognised by its signature, whatever the file is called. The HDF5
    /// layouts are [`Layout::Minari`] and [`Layout::D4rl`]; sizes are bounded as for npz
    /// ([`LoadOptions::max_array_bytes`], a decoded budget per file byte, bounded inflation of
    /// compressed chunks), and external files or links inside an HDF5 file are never followed.
    ///
    /// # Errors
    /// Any [`DemoError`]: unreadable, corrupt or truncated files, unknown layouts, missing keys,
    /// pickled arrays, ragged or inconsistent shapes, non-finite values, absurd sizes.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, DemoError> {
        Self::load_with(path, &LoadOptions::default())
    }

    /// Loads a file with explicit options.
    ///
    /// # Errors
    /// As [`Demonstrations::load`].
    pub fn load_with(path: impl AsRef<Path>, opts: &LoadOptions) -> Result<Self, DemoError> {
        let path = path.as_ref();
        let io = |source| DemoError::Io {
            path: path.into(),
            source,
        };
        let hdf5_layout = matches!(opts.layout, Some(Layout::Minari | Layout::D4rl));
        if path.is_dir() || hdf5_layout {
            return load_hdf5(path, opts);
        }
        let mut file = File::open(path).map_err(io)?;
        let mut head = [0u8; 8];
        let n = read_up_to(&mut file, &mut head).map_err(io)?;
        if head[..n] == HDF5_SIGNATURE[..] {
            return load_hdf5(path, opts);
        }
        file.seek(std::io::SeekFrom::Start(0)).map_err(io)?;
        Self::from_reader(BufReader::new(file), &path.display().to_string(), opts)
    }

    /// Reads a Minari or D4RL HDF5 file held in memory (feature `hdf5`); `origin` names it in
    /// error messages. A Minari file's env id and spaces then come from its root attributes
    /// only (`metadata.json` lives beside the file).
    ///
    /// # Errors
    /// As [`Demonstrations::load`].
    #[cfg(feature = "hdf5")]
    pub fn from_hdf5_bytes(
        bytes: Vec<u8>,
        origin: &str,
        opts: &LoadOptions,
    ) -> Result<Self, DemoError> {
        let demos = super::hdf5::from_bytes(bytes, origin, opts)?;
        check_returns(origin, &demos.trajectories)?;
        Ok(demos)
    }
}
