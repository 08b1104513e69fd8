//! Reading demonstrations from HDF5: Farama Minari datasets and D4RL-style files (feature
//! `hdf5`, with the pure-Rust `hdf5-reader` crate: no C library to install).
//!
//! # Minari
//! A dataset directory `<id>/data/` holds `main_data.hdf5` and `metadata.json`. The HDF5 file has
//! one group per episode, `episode_0`, `episode_1`, ... (read in numeric order), each with
//!
//! | dataset | shape | meaning |
//! | --- | --- | --- |
//! | `observations` | `[T + 1, obs_dim]` | `s_0 .. s_T` (one longer than the actions) |
//! | `actions` | `[T, act_dim]` | `a_0 .. a_{T-1}` |
//! | `rewards` | `[T]` | `r_t` |
//! | `terminations`, `truncations` | `[T]` | flags (only the last step may carry one) |
//!
//! and optional attributes `total_steps` and `rewards_sum`, checked against the data when
//! present. The environment id and spaces come from `metadata.json` beside the file (its
//! `env_spec` and `observation_space` / `action_space` entries), or from the file's root
//! attributes of the same names (older Minari versions); neither is required. Dict or tuple
//! observation spaces (stored as groups) are refused.
//!
//! # D4RL
//! Flat datasets at the root, `M` transitions of all episodes one after another:
//! `observations` `[M, obs_dim]`, `actions` `[M, act_dim]`, `rewards` `[M]` (or `[M, 1]`),
//! `terminals` `[M]`, optional `timeouts` `[M]` and `next_observations` `[M, obs_dim]`. An
//! episode ends after a step whose `terminals` (terminated) or `timeouts` (truncated) flag is
//! set; steps after the last flag form a final truncated episode. Without `next_observations`,
//! `next_obs[t] = obs[t + 1]` inside an episode and the last step of each episode repeats its own
//! observation (the same documented loss as the baselines npz layout).
//!
//! # Bounds
//! As for npz: every dataset's declared size is checked against
//! [`LoadOptions::max_array_bytes`](super::LoadOptions) and the whole file's decoded size
//! against what a file of its size can hold before anything is read; deflate-compressed chunks
//! are inflated through a bounded decoder; external data files and links are never followed.

use super::checks::{BOMB_MIN_BYTES, BOMB_RATIO, check_finite, to_f32};
use super::{DemoError, Demonstrations, Layout, LoadOptions, Trajectory};
use hdf5_reader::error::Error as H5Error;
use hdf5_reader::filters::{FILTER_DEFLATE, FilterRegistry};
use hdf5_reader::{ByteOrder, Dataset, Datatype, FileStorage, H5Type, Hdf5File, OpenOptions};
use sam_core::BoxSpace;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Decoded bytes (every element becomes an `f64`) any HDF5 file may use ...
const DECODED_FREE_BYTES: u64 = 16 << 20;
/// ... plus this many per byte of the file. Minari files are uncompressed (f64 observations
/// decode 1:1, f32 actions 2:1), D4RL files gzip floats 1-2x and flags far more but flags are
/// few: real files stay under ~8x; a file whose datasets add up to more is a bomb.
const DECODED_PER_BYTE: u64 = 64;

/// Largest `metadata.json` read (Minari's are a few KB).
const MAX_METADATA_BYTES: u64 = 16 << 20;

/// Where a Minari dataset or D4RL file named by `path` keeps its HDF5 file: `path` itself, or
/// `path/data/main_data.hdf5`, or `path/main_data.hdf5` for a dataset or `data` directory.
pub(super) fn resolve(path: &Path) -> Result<PathBuf, DemoError> {
    if !path.is_dir() {
        return Ok(path.into());
    }
    let candidates = [
        path.join("data").join("main_data.hdf5"),
        path.join("main_data.hdf5"),
    ];
    candidates
        .iter()
        .find(|p| p.is_file())
        .cloned()
        .ok_or_else(|| DemoError::Hdf5 {
            origin: path.display().to_string(),
            reason: format!(
                "a directory, but neither {} nor {} exists; a Minari dataset directory holds \
                 data/main_data.hdf5",
                candidates[0].display(),
                candidates[1].display()
            ),
        })
}

/// Loads the Minari or D4RL file at `file` (already resolved by [`resolve`]); a Minari
/// `metadata.json` beside it is read too.
pub(super) fn load(file: &Path, opts: &LoadOptions) -> Result<Demonstrations, DemoError> {
    let origin = file.display().to_string();
    let storage = FileStorage::open(file).map_err(|e| match e {
        H5Error::Io(source) => DemoError::Io {
            path: file.into(),
            source,
        },
        e => DemoError::Hdf5 {
            origin: origin.clone(),
            reason: e.to_string(),
        },
    })?;
    let meta = file
        .parent()
        .map(|d| d.join("metadata.json"))
        .filter(|p| p.is_file());
    guarded(&origin.clone(), || {
        load_storage(Arc::new(storage), origin, meta.as_deref(), opts)
    })
}

/// Runs a load with the HDF5 reader's panics (it has some on malformed files, e.g. arithmetic
/// overflow on absurd sizes) turned into the file's error.
fn guarded(
    origin: &str,
    load: impl FnOnce() -> Result<Demonstrations, DemoError>,
) -> Result<Demonstrations, DemoError> {
    sam_core::catch_panic_quietly(load).unwrap_or_else(|why| {
        Err(DemoError::Hdf5 {
            origin: origin.into(),
            reason: format!(
                "a malformed HDF5 file (the reader failed: {why}); was it fully written?"
            ),
        })
    })
}

/// Loads an HDF5 file held in memory (`origin` names it in errors); Minari metadata only from
/// the file's attributes.
pub(super) fn from_bytes(
    bytes: Vec<u8>,
    origin: &str,
    opts: &LoadOptions,
) -> Result<Demonstrations, DemoError> {
    guarded(origin, || {
        load_storage(
            Arc::new(hdf5_reader::BytesStorage::new(bytes)),
            origin.into(),
            None,
            opts,
        )
    })
}

fn load_storage(
    storage: hdf5_reader::storage::DynStorage,
    origin: String,
    metadata_json: Option<&Path>,
    opts: &LoadOptions,
) -> Result<Demonstrations, DemoError> {
    let h5 = |reason: String| DemoError::Hdf5 {
        origin: origin.clone(),
        reason,
    };
    let file_bytes = storage.len();
    let mut filters = FilterRegistry::new();
    let max = opts.max_array_bytes;
    filters.register(
        FILTER_DEFLATE,
        Box::new(move |_, data, _| inflate_bounded(data, max)),
    );
    let options = OpenOptions {
        filter_registry: Some(filters),
        // No external raw-data files or links: a file may only read itself.
        external_file_resolver: None,
        external_link_resolver: None,
        // Decoded chunks kept for reuse (the reader's default is 64 MiB).
        chunk_cache_bytes: 8 << 20,
        ..OpenOptions::default()
    };
    let h5file = Hdf5File::from_storage_with_options(storage, options).map_err(|e| {
        h5(format!(
            "not a readable HDF5 file ({e}); was it fully written?"
        ))
    })?;
    let root = h5file.root_group().map_err(|e| h5(e.to_string()))?;
    let (groups, datasets) = root.members().map_err(|e| h5(e.to_string()))?;
    let mut reader = Reader {
        origin: origin.clone(),
        max_bytes: max,
        budget: DECODED_FREE_BYTES.saturating_add(file_bytes.saturating_mul(DECODED_PER_BYTE)),
    };
    let is_minari = groups.iter().any(|g| episode_index(g.name()).is_some());
    let is_d4rl = datasets.iter().any(|d| leaf(d.name()) == "observations");
    let layout = match opts.layout {
        Some(l @ (Layout::Minari | Layout::D4rl)) => l,
        Some(other) => {
            return Err(h5(format!(
                "an HDF5 file, which holds the Minari or D4RL layout, not the {other:?} layout"
            )));
        }
        None if is_minari => Layout::Minari,
        None if is_d4rl => Layout::D4rl,
        None => {
            let mut keys: Vec<String> = groups
                .iter()
                .map(|g| format!("{}/", leaf(g.name())))
                .chain(datasets.iter().map(|d| leaf(d.name()).to_owned()))
                .collect();
            keys.truncate(20);
            return Err(h5(format!(
                "cannot tell the layout from its members [{}]; expected the Minari layout \
                 (groups episode_0, episode_1, ... with observations, actions, rewards, \
                 terminations, truncations) or the D4RL layout (observations, actions, rewards, \
                 terminals, timeouts)",
                keys.join(", ")
            )));
        }
    };
    let mut demos = match layout {
        Layout::Minari => read_minari(&mut reader, groups)?,
        _ => read_d4rl(&mut reader, &datasets, opts)?,
    };
    if layout == Layout::Minari {
        let described = match metadata_json {
            Some(p) => read_metadata_json(p)?,
            None => Described::from_attributes(&root),
        };
        described.apply(&origin, &mut demos)?;
    }
    Ok(demos)
}

/// Inflates a deflate-compressed chunk, refusing more than `max` bytes and ratios typical of
/// decompression bombs (the same rule as npz entries).
fn inflate_bounded(data: &[u8], max: u64) -> Result<Vec<u8>, H5Error> {
    let mut out = Vec::new();
    flate2::read::ZlibDecoder::new(data)
        .take(max.saturating_add(1))
        .read_to_end(&mut out)
        .map_err(|e| H5Error::DecompressionError(format!("deflate: {e}")))?;
    let n = out.len() as u64;
    if n > max {
        return Err(H5Error::DecompressionError(format!(
            "a chunk inflates past LoadOptions::max_array_bytes ({max} bytes)"
        )));
    }
    if n > BOMB_MIN_BYTES && n / (data.len() as u64).max(1) > BOMB_RATIO {
        return Err(H5Error::DecompressionError(format!(
            "a chunk inflates {} bytes to {n}: refused as a likely decompression bomb",
            data.len()
        )));
    }
    Ok(out)
}

fn leaf(name: &str) -> &str {
    name.rsplit('/').next().unwrap_or(name)
}

fn episode_index(name: &str) -> Option<u64> {
    let digits = leaf(name).strip_prefix("episode_")?;
    // `episode_01` is not a Minari name; accepting it would make two groups one index.
    if digits.is_empty() || (digits.len() > 1 && digits.starts_with('0')) {
        return None;
    }
    digits.parse().ok()
}

/// One element of any numeric HDF5 type (integers, floats, h5py's boolean enum), as `f64`.
#[derive(Clone, Copy)]
struct Num(f64);

fn fixed<const N: usize>(bytes: &[u8], order: ByteOrder) -> Result<[u8; N], H5Error> {
    let mut a: [u8; N] = bytes
        .get(..N)
        .and_then(|b| b.try_into().ok())
        .ok_or_else(|| {
            H5Error::InvalidData(format!("element of {} bytes, need {N}", bytes.len()))
        })?;
    if order == ByteOrder::BigEndian {
        a.reverse();
    }
    Ok(a)
}

impl H5Type for Num {
    fn hdf5_type() -> Datatype {
        Datatype::FloatingPoint {
            size: 8,
            byte_order: ByteOrder::LittleEndian,
        }
    }

    fn from_bytes(bytes: &[u8], dtype: &Datatype) -> Result<Self, H5Error> {
        let v = match dtype {
            Datatype::FloatingPoint {
                size: 4,
                byte_order,
            } => f64::from(f32::from_le_bytes(fixed(bytes, *byte_order)?)),
            Datatype::FloatingPoint {
                size: 8,
                byte_order,
            } => f64::from_le_bytes(fixed(bytes, *byte_order)?),
            Datatype::FixedPoint {
                size,
                signed,
                byte_order,
            } => match (size, signed) {
                (1, true) => f64::from(i8::from_le_bytes(fixed(bytes, *byte_order)?)),
                (1, false) => f64::from(u8::from_le_bytes(fixed(bytes, *byte_order)?)),
                (2, true) => f64::from(i16::from_le_bytes(fixed(bytes, *byte_order)?)),
                (2, false) => f64::from(u16::from_le_bytes(fixed(bytes, *byte_order)?)),
                (4, true) => f64::from(i32::from_le_bytes(fixed(bytes, *byte_order)?)),
                (4, false) => f64::from(u32::from_le_bytes(fixed(bytes, *byte_order)?)),
                (8, true) => i64::from_le_bytes(fixed(bytes, *byte_order)?) as f64,
                (8, false) => u64::from_le_bytes(fixed(bytes, *byte_order)?) as f64,
                _ => return Err(unsupported(dtype)),
            },
            Datatype::Enum { base, .. } => return Self::from_bytes(bytes, base),
            _ => return Err(unsupported(dtype)),
        };
        Ok(Self(v))
    }

    fn element_size(dtype: &Datatype) -> usize {
        hdf5_reader::dtype_element_size(dtype)
    }
}

fn unsupported(dtype: &Datatype) -> H5Error {
    H5Error::TypeMismatch {
        expected: "a numeric or boolean dataset".into(),
        actual: format!("{dtype:?}"),
    }
}

/// A numeric dataset read as `f64`, with its shape.
struct Array {
    shape: Vec<usize>,
    data: Vec<f64>,
}

struct Reader {
    origin: String,
    max_bytes: u64,
    /// Decoded bytes the datasets still read may use (as for npz).
    budget: u64,
}

impl Reader {
    /// Reads `ds` (named `key` in errors) after checking its declared size against the limits.
    fn read(&mut self, ds: &Dataset, key: &str) -> Result<Array, DemoError> {
        let dtype = ds.dtype();
        let numeric = matches!(
            dtype,
            Datatype::FloatingPoint { size: 4 | 8, .. } | Datatype::FixedPoint { .. }
        ) || matches!(dtype, Datatype::Enum { base, .. }
            if matches!(**base, Datatype::FixedPoint { .. }));
        if !numeric {
            return Err(DemoError::DType {
                origin: self.origin.clone(),
                key: key.into(),
                dtype: format!("{dtype:?}"),
            });
        }
        // The element count from the shape, checked (the reader's own count overflows on
        // absurd shapes).
        let elements = ds
            .shape()
            .iter()
            .try_fold(1u64, |acc, &d| acc.checked_mul(d))
            .unwrap_or(u64::MAX);
        let claimed = elements.saturating_mul(hdf5_reader::dtype_element_size(dtype).max(1) as u64);
        if claimed > self.max_bytes {
            return Err(DemoError::TooLarge {
                origin: self.origin.clone(),
                key: key.into(),
                claimed,
                limit_what: "LoadOptions::max_array_bytes",
                limit: self.max_bytes,
            });
        }
        let decoded = elements.saturating_mul(8);
        if decoded > self.budget {
            return Err(DemoError::Hdf5 {
                origin: self.origin.clone(),
                reason: format!(
                    "dataset `{key}` would decode to {decoded} bytes, more than a file of this \
                     size can hold ({} bytes left of {DECODED_FREE_BYTES} + {DECODED_PER_BYTE} \
                     per file byte): refused as a likely decompression bomb",
                    self.budget
                ),
            });
        }
        self.budget -= decoded;
        let fail = |e: H5Error| DemoError::Hdf5 {
            origin: self.origin.clone(),
            reason: format!("dataset `{key}`: {e}"),
        };
        let data: Vec<f64> = match dtype {
            Datatype::FloatingPoint { size: 4, .. } => ds
                .read_array::<f32>()
                .map_err(fail)?
                .iter()
                .map(|&v| f64::from(v))
                .collect(),
            Datatype::FloatingPoint { size: 8, .. } => {
                // A fresh array in standard layout: its buffer is the data, in order.
                ds.read_array::<f64>()
                    .map_err(fail)?
                    .into_raw_vec_and_offset()
                    .0
            }
            _ => ds
                .read_array::<Num>()
                .map_err(fail)?
                .iter()
                .map(|n| n.0)
                .collect(),
        };
        let shape: Vec<usize> = ds.shape().iter().map(|&d| d as usize).collect();
        if data.len() as u64 != elements {
            return Err(fail(H5Error::InvalidData(format!(
                "{} elements read, {elements} declared",
                data.len()
            ))));
        }
        Ok(Array { shape, data })
    }

    /// A `[n, dim]` (or `[n]`, read as dim 1) float array named `key`, checked finite.
    fn matrix(&mut self, ds: &Dataset, key: &str) -> Result<(usize, usize, Vec<f64>), DemoError> {
        let a = self.read(ds, key)?;
        check_finite(&self.origin, key, &a.data)?;
        match a.shape[..] {
            [n] => Ok((n, 1, a.data)),
            [n, d] => Ok((n, d, a.data)),
            _ => Err(self.shape(format!(
                "`{key}` has shape {:?}; expected [steps, dim]",
                a.shape
            ))),
        }
    }

    /// A `[n]` (or `[n, 1]`) array named `key`, checked finite.
    fn vector(&mut self, ds: &Dataset, key: &str) -> Result<Vec<f64>, DemoError> {
        let a = self.read(ds, key)?;
        check_finite(&self.origin, key, &a.data)?;
        match a.shape[..] {
            [_] | [_, 1] => Ok(a.data),
            _ => Err(self.shape(format!("`{key}` has shape {:?}; expected [steps]", a.shape))),
        }
    }

    fn shape(&self, detail: String) -> DemoError {
        DemoError::Shape {
            origin: self.origin.clone(),
            detail,
        }
    }
}

fn find<'a>(datasets: &'a [Dataset], key: &str) -> Option<&'a Dataset> {
    datasets.iter().find(|d| leaf(d.name()) == key)
}

fn missing(
    origin: &str,
    key: &'static str,
    layout: &'static str,
    present: Vec<String>,
) -> DemoError {
    DemoError::MissingKey {
        origin: origin.into(),
        key,
        layout,
        present,
    }
}

fn read_minari(
    r: &mut Reader,
    groups: Vec<hdf5_reader::group::Group>,
) -> Result<Demonstrations, DemoError> {
    let mut episodes: Vec<(u64, hdf5_reader::group::Group)> = groups
        .into_iter()
        .filter_map(|g| episode_index(g.name()).map(|i| (i, g)))
        .collect();
    episodes.sort_by_key(|(i, _)| *i);
    let mut dims: Option<(usize, usize)> = None;
    let mut trajectories = Vec::with_capacity(episodes.len().min(1 << 16));
    for (index, group) in &episodes {
        let name = format!("episode_{index}");
        let (subgroups, datasets) = group.members().map_err(|e| DemoError::Hdf5 {
            origin: r.origin.clone(),
            reason: format!("group `{name}`: {e}"),
        })?;
        let present = || -> Vec<String> {
            subgroups
                .iter()
                .map(|g| format!("{}/", leaf(g.name())))
                .chain(datasets.iter().map(|d| leaf(d.name()).to_owned()))
                .collect()
        };
        if subgroups.iter().any(|g| leaf(g.name()) == "observations") {
            return Err(r.shape(format!(
                "`{name}/observations` is a group: dict or tuple observation spaces are not \
                 supported (flatten the observations to one array per step)"
            )));
        }
        let need = |key: &'static str| {
            find(&datasets, key).ok_or_else(|| missing(&r.origin, key, "Minari", present()))
        };
        let obs_ds = need("observations")?;
        let act_ds = need("actions")?;
        let rew_ds = need("rewards")?;
        let term_ds = need("terminations")?;
        let trunc_ds = need("truncations")?;
        let (n_obs, obs_dim, obs) = r.matrix(obs_ds, &format!("{name}/observations"))?;
        let (n, act_dim, actions) = r.matrix(act_ds, &format!("{name}/actions"))?;
        let rewards = r.vector(rew_ds, &format!("{name}/rewards"))?;
        let terminated = r.vector(term_ds, &format!("{name}/terminations"))?;
        let truncated = r.vector(trunc_ds, &format!("{name}/truncations"))?;
        if n_obs != n + 1 {
            return Err(r.shape(format!(
                "`{name}`: {n_obs} observations for {n} actions; a Minari episode has one \
                 observation more than actions"
            )));
        }
        for (key, len) in [
            ("rewards", rewards.len()),
            ("terminations", terminated.len()),
            ("truncations", truncated.len()),
        ] {
            if len != n {
                return Err(r.shape(format!(
                    "`{name}/{key}` has {len} steps but `{name}/actions` has {n}"
                )));
            }
        }
        match dims {
            None => dims = Some((obs_dim, act_dim)),
            Some((o, a)) if (o, a) != (obs_dim, act_dim) => {
                return Err(r.shape(format!(
                    "`{name}` has observations of dim {obs_dim} and actions of dim {act_dim}, \
                     but earlier episodes have {o} and {a}"
                )));
            }
            Some(_) => {}
        }
        if n == 0 {
            continue;
        }
        let flags = |v: &[f64]| v.iter().map(|&x| x != 0.0).collect::<Vec<bool>>();
        let (terminated, truncated) = (flags(&terminated), flags(&truncated));
        if let Some(t) = (0..n - 1).find(|&t| terminated[t] || truncated[t]) {
            return Err(DemoError::Inconsistent {
                origin: r.origin.clone(),
                detail: format!(
                    "`{name}`: step {t} is marked terminated or truncated but the episode goes \
                     on to {n} steps"
                ),
            });
        }
        let episode_return: f64 = rewards.iter().sum();
        check_attributes(r, group, &name, n, episode_return)?;
        trajectories.push(Trajectory {
            obs: to_f32(&obs[..n * obs_dim]),
            next_obs: to_f32(&obs[obs_dim..]),
            actions: to_f32(&actions),
            rewards,
            terminated,
            truncated,
            episode_return,
            episode_length: n,
        });
    }
    let (obs_dim, act_dim) = dims.unwrap_or((0, 0));
    if trajectories.is_empty() {
        return Err(DemoError::Empty {
            origin: r.origin.clone(),
        });
    }
    Ok(Demonstrations {
        env_id: None,
        obs_dim,
        act_dim,
        observation_space: None,
        action_space: None,
        trajectories,
    })
}

/// Minari's per-episode `total_steps` and `rewards_sum` attributes, when present, must agree
/// with the data (a file whose arrays changed after it was written).
fn check_attributes(
    r: &Reader,
    group: &hdf5_reader::group::Group,
    name: &str,
    steps: usize,
    sum: f64,
) -> Result<(), DemoError> {
    let Ok(attributes) = group.attributes() else {
        return Ok(());
    };
    for a in attributes {
        let Ok(value) = a.read_as_f64() else {
            continue;
        };
        let bad = match a.name.as_str() {
            "total_steps" => value != steps as f64,
            "rewards_sum" => (value - sum).abs() > 1e-6 * sum.abs().max(1.0),
            _ => false,
        };
        if bad {
            return Err(DemoError::Inconsistent {
                origin: r.origin.clone(),
                detail: format!(
                    "`{name}`: attribute {} = {value} but the data has {} ({} steps, rewards \
                     summing to {sum}); the file changed after it was written",
                    a.name,
                    if a.name == "total_steps" {
                        steps as f64
                    } else {
                        sum
                    },
                    steps
                ),
            });
        }
    }
    Ok(())
}

fn read_d4rl(
    r: &mut Reader,
    datasets: &[Dataset],
    opts: &LoadOptions,
) -> Result<Demonstrations, DemoError> {
    let present =
        || -> Vec<String> { datasets.iter().map(|d| leaf(d.name()).to_owned()).collect() };
    let need = |key: &'static str| {
        find(datasets, key).ok_or_else(|| missing(&r.origin, key, "D4RL", present()))
    };
    let (obs_ds, act_ds, rew_ds, term_ds) = (
        need("observations")?,
        need("actions")?,
        need("rewards")?,
        need("terminals")?,
    );
    let (m, obs_dim, obs) = r.matrix(obs_ds, "observations")?;
    let (n_act, act_dim, actions) = r.matrix(act_ds, "actions")?;
    let rewards = r.vector(rew_ds, "rewards")?;
    let terminals = r.vector(term_ds, "terminals")?;
    let timeouts = match find(datasets, "timeouts") {
        Some(ds) => Some(r.vector(ds, "timeouts")?),
        None => None,
    };
    let next = match find(datasets, "next_observations") {
        Some(ds) => Some(r.matrix(ds, "next_observations")?),
        None => None,
    };
    let mut lengths = vec![
        ("actions", n_act),
        ("rewards", rewards.len()),
        ("terminals", terminals.len()),
    ];
    if let Some(t) = &timeouts {
        lengths.push(("timeouts", t.len()));
    }
    if let Some((n, d, _)) = &next {
        if *d != obs_dim {
            return Err(r.shape(format!(
                "`next_observations` has dim {d} but `observations` has {obs_dim}"
            )));
        }
        lengths.push(("next_observations", *n));
    }
    if let Some((key, len)) = lengths.iter().find(|(_, len)| *len != m) {
        return Err(r.shape(format!(
            "`{key}` has {len} steps but `observations` has {m}"
        )));
    }
    let mut trajectories = Vec::new();
    let mut start = 0;
    for t in 0..m {
        let term = terminals[t] != 0.0;
        // A step limit given in the options also ends episodes (files with no `timeouts`).
        let limit = opts.max_episode_steps.is_some_and(|l| t + 1 - start == l);
        let timeout = timeouts.as_ref().is_some_and(|v| v[t] != 0.0) || limit;
        if !(term || timeout || t + 1 == m) {
            continue;
        }
        let rows = start..t + 1;
        let len = rows.len();
        let next_obs = match &next {
            Some((_, _, v)) => v[start * obs_dim..(t + 1) * obs_dim].to_vec(),
            None => {
                let mut v = obs[(start + 1) * obs_dim..(t + 1) * obs_dim].to_vec();
                v.extend_from_slice(&obs[t * obs_dim..(t + 1) * obs_dim]);
                v
            }
        };
        let rew = rewards[rows.clone()].to_vec();
        let mut terminated = vec![false; len];
        let mut truncated = vec![false; len];
        terminated[len - 1] = term;
        truncated[len - 1] = !term;
        trajectories.push(Trajectory {
            obs: to_f32(&obs[start * obs_dim..(t + 1) * obs_dim]),
            next_obs: to_f32(&next_obs),
            actions: to_f32(&actions[start * act_dim..(t + 1) * act_dim]),
            episode_return: rew.iter().sum(),
            episode_length: len,
            rewards: rew,
            terminated,
            truncated,
        });
        start = t + 1;
    }
    if trajectories.is_empty() {
        return Err(DemoError::Empty {
            origin: r.origin.clone(),
        });
    }
    Ok(Demonstrations {
        env_id: None,
        obs_dim,
        act_dim,
        observation_space: None,
        action_space: None,
        trajectories,
    })
}

/// What a Minari dataset says about its environment.
#[derive(Default)]
struct Described {
    env_id: Option<String>,
    observation_space: Option<BoxSpace>,
    action_space: Option<BoxSpace>,
}

impl Described {
    fn from_attributes(root: &hdf5_reader::group::Group) -> Self {
        let text = |name: &str| root.attribute(name).ok()?.read_string().ok();
        Self::from_texts(
            text("env_spec"),
            text("observation_space"),
            text("action_space"),
        )
    }

    fn from_texts(env: Option<String>, obs: Option<String>, act: Option<String>) -> Self {
        let env_id = env
            .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok())
            .and_then(|v| v.get("id")?.as_str().map(str::to_owned));
        Self {
            env_id,
            observation_space: obs.as_deref().and_then(parse_box),
            action_space: act.as_deref().and_then(parse_box),
        }
    }

    /// Sets what was found and checks it against the data.
    fn apply(self, origin: &str, demos: &mut Demonstrations) -> Result<(), DemoError> {
        for (what, space, dim) in [
            ("observation", &self.observation_space, demos.obs_dim),
            ("action", &self.action_space, demos.act_dim),
        ] {
            if let Some(s) = space
                && s.dim() != dim
            {
                return Err(DemoError::Inconsistent {
                    origin: origin.into(),
                    detail: format!(
                        "metadata gives an {what} space of dim {} but the episodes hold {what}s \
                         of dim {dim}",
                        s.dim()
                    ),
                });
            }
        }
        demos.env_id = self.env_id;
        demos.observation_space = self.observation_space;
        demos.action_space = self.action_space;
        Ok(())
    }
}

/// A Gymnasium `Box` space as Minari serialises it (`{"type": "Box", "shape": [..], "low": [..],
/// "high": [..]}`, written by Python's `json` with `Infinity` for unbounded entries). Anything
/// else (other space types, malformed text) is `None`: the space is then simply unknown.
fn parse_box(text: &str) -> Option<BoxSpace> {
    // Python's json writes bare `Infinity`/`-Infinity`, which JSON does not have.
    let text = text
        .replace("-Infinity", "\"-inf\"")
        .replace("Infinity", "\"inf\"");
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    if v.get("type")?.as_str()? != "Box" {
        return None;
    }
    let bound = |key: &str| -> Option<Vec<f32>> {
        v.get(key)?
            .as_array()?
            .iter()
            .map(|x| match x {
                serde_json::Value::String(s) if s == "inf" => Some(f32::INFINITY),
                serde_json::Value::String(s) if s == "-inf" => Some(f32::NEG_INFINITY),
                x => x.as_f64().map(|f| f as f32),
            })
            .collect()
    };
    BoxSpace::new(bound("low")?, bound("high")?).ok()
}

fn read_metadata_json(path: &Path) -> Result<Described, DemoError> {
    let io = |source| DemoError::Io {
        path: path.into(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let mut text = String::new();
    file.take(MAX_METADATA_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(io)?;
    if text.len() as u64 > MAX_METADATA_BYTES {
        return Err(DemoError::Inconsistent {
            origin: path.display().to_string(),
            detail: format!(
                "larger than {MAX_METADATA_BYTES} bytes; a Minari metadata.json is a few KB"
            ),
        });
    }
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| DemoError::Inconsistent {
            origin: path.display().to_string(),
            detail: format!("not valid JSON ({e})"),
        })?;
    let text_of = |key: &str| v.get(key).and_then(|x| x.as_str()).map(str::to_owned);
    Ok(Described::from_texts(
        text_of("env_spec"),
        text_of("observation_space"),
        text_of("action_space"),
    ))
}
