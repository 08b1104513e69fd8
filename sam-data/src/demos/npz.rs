//! Reading and writing demonstrations as `.npz` archives (with the maintained `npyz` crate).
//!
//! # Native layout (version 1)
//! Written by [`Demonstrations::save`]; `M` is the total number of transitions, `N` the number
//! of trajectories, trajectories stored one after another:
//!
//! | key | dtype | shape | meaning |
//! | --- | --- | --- | --- |
//! | `metadata` | `u1` | `[bytes]` | UTF-8 JSON: `{"format": "sam-demonstrations", "version": 1, "env_id": ..., "obs_dim": ..., "act_dim": ...}` |
//! | `lengths` | `i8` | `[N]` | transitions stored per trajectory |
//! | `episode_returns` | `f8` | `[N]` | return of each full episode |
//! | `episode_lengths` | `i8` | `[N]` | length of each full episode |
//! | `obs` | `f4` | `[M, obs_dim]` | observations |
//! | `next_obs` | `f4` | `[M, obs_dim]` | next observations, written only when some `next_obs[t]` differs from `obs[t + 1]` inside a trajectory (subsampled data) |
//! | `final_next_obs` | `f4` | `[N, obs_dim]` | otherwise: the next observation after each trajectory's last transition (the rest is `obs[t + 1]`), halving the file |
//! | `actions` | `f4` | `[M, act_dim]` | actions |
//! | `rewards` | `f8` | `[M]` | rewards |
//! | `terminated`, `truncated` | `b1` | `[M]` | flags |
//! | `obs_low`, `obs_high`, `act_low`, `act_high` | `f4` | `[dim]` | spaces (optional) |
//!
//! # SAM layout (the authors' code, densified)
//! `obs0`, `obs1` `[N, T, obs_dim]`, `acs` `[N, T, act_dim]`, `env_rews`, `dones1` `[N, T]`,
//! `ep_lens`, `ep_env_rets` `[N]`; trajectories shorter than `T` are zero-padded and `ep_lens`
//! gives their true lengths. A set `dones1` flag is read as `terminated`, or as `truncated` when
//! it falls on step [`LoadOptions::max_episode_steps`]; a trajectory that ends without a flag
//! is truncated. The authors' original files store one pickled object array per key: those are
//! refused with [`DemoError::Pickled`], whose message gives the conversion command.
//!
//! # OpenAI baselines GAIL layout
//! `obs` `[N, T, obs_dim]` (or flat `[M, obs_dim]`), `acs`, `rews`, optional `ep_rets`, and
//! optionally `dones` or `episode_starts` (required for flat arrays, to split episodes). There is
//! no next-observation key: `next_obs[t] = obs[t + 1]`, and the last transition of each
//! trajectory repeats its own observation (documented loss; imitation from `(s, a)` pairs and BC
//! do not use it).

use super::checks::{BOMB_MIN_BYTES, BOMB_RATIO, check_finite, check_returns, to_f32};
use super::{DemoError, Demonstrations, Trajectory};
use npyz::npz::{NpzArchive, NpzWriter};
use npyz::{DType, Order, TypeChar, WriterBuilder};
use sam_core::BoxSpace;
use std::fs::File;
use std::io::{BufWriter, Read, Seek, Write};
use std::path::Path;

/// The file layouts [`Demonstrations::load_with`] understands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// sam's own layout (see the module docs).
    Native,
    /// The SAM authors' layout, densified.
    Sam,
    /// OpenAI baselines' GAIL layout.
    Baselines,
    /// A Farama Minari dataset (feature `hdf5`): a directory `<id>/data/` with
    /// `main_data.hdf5` and `metadata.json`; groups `episode_0`, `episode_1`, ... (numeric
    /// order), each with `observations` `[T + 1, obs_dim]` (one longer than the actions),
    /// `actions` `[T, act_dim]`, `rewards`, `terminations`, `truncations` `[T]`. The env id and
    /// spaces come from `metadata.json` (or the file's root attributes), and the episodes'
    /// `total_steps` and `rewards_sum` attributes are checked against the data. Dict
    /// observation spaces are refused.
    Minari,
    /// A D4RL-style flat HDF5 file (feature `hdf5`): `observations` `[M, obs_dim]`, `actions`
    /// `[M, act_dim]`, `rewards`, `terminals` `[M]`, optional `timeouts` `[M]` and
    /// `next_observations` `[M, obs_dim]`. An episode ends after a `terminals` (terminated) or
    /// `timeouts` (truncated) flag, or after [`LoadOptions::max_episode_steps`] steps; the steps
    /// after the last flag form a final truncated episode. Without `next_observations`, the last
    /// step of each episode repeats its own observation as next observation.
    D4rl,
}

/// Options of [`Demonstrations::load_with`].
#[derive(Debug, Clone, PartialEq)]
pub struct LoadOptions {
    /// Layout to read; `None` detects it from the keys.
    pub layout: Option<Layout>,
    /// Largest array (in bytes) that is read; headers and zip entries claiming more are refused
    /// before any allocation, and no entry is inflated past it. Default 512 MiB (1 000
    /// Walker2d trajectories of 1 000 steps need about 140 MB); raise it for larger datasets.
    /// Entries above 64 MiB that inflate more than 200x are refused as likely zip bombs.
    pub max_array_bytes: u64,
    /// The environment's step limit, to read a done flag on that step as a truncation (SAM and
    /// baselines layouts, which do not tell the two apart).
    pub max_episode_steps: Option<usize>,
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self {
            layout: None,
            max_array_bytes: 512 << 20,
            max_episode_steps: None,
        }
    }
}

const FORMAT: &str = "sam-demonstrations";
const VERSION: u64 = 1;

/// A numeric array read from the archive, converted to `f64`.
struct Array {
    shape: Vec<usize>,
    data: Vec<f64>,
}

struct Reader<R: Read + Seek> {
    npz: NpzArchive<R>,
    origin: String,
    keys: Vec<String>,
    max_bytes: u64,
    /// Decoded bytes the arrays still read may use (see [`DECODED_PER_BYTE`]).
    budget: u64,
}

impl<R: Read + Seek> Reader<R> {
    fn new(mut reader: R, origin: String, max_bytes: u64) -> Result<Self, DemoError> {
        let file_bytes = reader
            .seek(std::io::SeekFrom::End(0))
            .and_then(|n| reader.seek(std::io::SeekFrom::Start(0)).map(|_| n))
            .map_err(|e| DemoError::NotNpz {
                origin: origin.clone(),
                reason: e.to_string(),
            })?;
        let npz = NpzArchive::new(reader).map_err(|e| DemoError::NotNpz {
            origin: origin.clone(),
            reason: e.to_string(),
        })?;
        let keys = npz.array_names().map(str::to_owned).collect();
        Ok(Self {
            npz,
            origin,
            keys,
            max_bytes,
            budget: DECODED_FREE_BYTES.saturating_add(file_bytes.saturating_mul(DECODED_PER_BYTE)),
        })
    }

    fn has(&self, key: &str) -> bool {
        self.keys.iter().any(|k| k == key)
    }

    fn need(&mut self, key: &'static str, layout: &'static str) -> Result<Array, DemoError> {
        if !self.has(key) {
            return Err(DemoError::MissingKey {
                origin: self.origin.clone(),
                key,
                layout,
                present: self.keys.clone(),
            });
        }
        self.read(key)
    }

    fn maybe(&mut self, key: &'static str) -> Result<Option<Array>, DemoError> {
        if self.has(key) {
            self.read(key).map(Some)
        } else {
            Ok(None)
        }
    }

    fn read(&mut self, key: &str) -> Result<Array, DemoError> {
        let origin = self.origin.clone();
        let corrupt = |e: std::io::Error| DemoError::NotNpz {
            origin: origin.clone(),
            reason: format!("array `{key}`: {e}"),
        };
        let max = self.max_bytes;
        let mut entry = self
            .npz
            .zip_archive()
            .by_name(&npyz::npz::file_name_from_array_name(key))
            .map_err(|e| DemoError::NotNpz {
                origin: origin.clone(),
                reason: format!("array `{key}`: {e}"),
            })?;
        // The entry's declared sizes, before anything is inflated.
        let (size, packed) = (entry.size(), entry.compressed_size());
        let limit = max.saturating_add(1 << 20);
        if size > limit {
            return Err(DemoError::TooLarge {
                origin: origin.clone(),
                key: key.into(),
                claimed: size,
                limit_what: "LoadOptions::max_array_bytes",
                limit: max,
            });
        }
        if size > BOMB_MIN_BYTES && size / packed.max(1) > BOMB_RATIO {
            return Err(DemoError::NotNpz {
                origin,
                reason: format!(
                    "array `{key}` inflates {packed} compressed bytes to {size} ({}x): refused \
                     as a likely zip bomb (recorded demonstrations compress far less)",
                    size / packed.max(1)
                ),
            });
        }
        // Header and elements are decoded from the inflating stream straight into the final
        // buffer (one `f64` per element, allocated once the header's size is checked): no copy
        // of the entry is held. The stream is bounded by the limit whatever the zip claims.
        let stream = std::io::BufReader::new((&mut entry).take(limit));
        let file = npyz::NpyFile::new(stream).map_err(corrupt)?;
        if file.uses_pickled_array() {
            return Err(DemoError::Pickled {
                origin,
                key: key.into(),
            });
        }
        let DType::Plain(ts) = file.dtype() else {
            return Err(DemoError::DType {
                origin,
                key: key.into(),
                dtype: format!("{:?}", file.dtype()),
            });
        };
        let shape: Vec<usize> = file.shape().iter().map(|&d| d as usize).collect();
        let elements = file
            .shape()
            .iter()
            .try_fold(1u64, |acc, &d| acc.checked_mul(d))
            .unwrap_or(u64::MAX);
        let claimed = elements.saturating_mul(ts.num_bytes().unwrap_or(usize::MAX) as u64);
        let too_large = |limit_what, limit| DemoError::TooLarge {
            origin: origin.clone(),
            key: key.into(),
            claimed,
            limit_what,
            limit,
        };
        if claimed > size {
            return Err(too_large("the archive entry", size));
        }
        if claimed > max {
            return Err(too_large("LoadOptions::max_array_bytes", max));
        }
        if file.order() == Order::Fortran && shape.len() > 1 {
            return Err(DemoError::Shape {
                origin,
                detail: format!(
                    "array `{key}` is Fortran-ordered; save it with np.ascontiguousarray"
                ),
            });
        }
        let n = usize::try_from(elements).map_err(|_| too_large("this platform", max))?;
        // Decoded, every element is an f64: a file may not decode to more than its own size
        // allows (amplification of booleans or zeros), whatever its entries claim one by one.
        let decoded = elements.saturating_mul(8);
        if decoded > self.budget {
            return Err(DemoError::NotNpz {
                origin,
                reason: format!(
                    "array `{key}` would decode to {decoded} bytes, more than a file of this size \
                     can hold ({} bytes left of {DECODED_FREE_BYTES} + {DECODED_PER_BYTE} per \
                     file byte): refused as a likely zip bomb",
                    self.budget
                ),
            });
        }
        self.budget -= decoded;
        let size_field = ts.size_field();
        let data: Vec<f64> = match (ts.type_char(), size_field) {
            (TypeChar::Float, 4) => decode(file, n, |v: f32| f64::from(v)),
            (TypeChar::Float, 8) => decode(file, n, |v: f64| v),
            (TypeChar::Int, 1) => decode(file, n, |v: i8| f64::from(v)),
            (TypeChar::Int, 2) => decode(file, n, |v: i16| f64::from(v)),
            (TypeChar::Int, 4) => decode(file, n, |v: i32| f64::from(v)),
            (TypeChar::Int, 8) => decode(file, n, |v: i64| v as f64),
            (TypeChar::Uint, 1) => decode(file, n, |v: u8| f64::from(v)),
            (TypeChar::Uint, 2) => decode(file, n, |v: u16| f64::from(v)),
            (TypeChar::Uint, 4) => decode(file, n, |v: u32| f64::from(v)),
            (TypeChar::Uint, 8) => decode(file, n, |v: u64| v as f64),
            (TypeChar::Bool, _) => decode(file, n, |b: bool| f64::from(u8::from(b))),
            _ => {
                return Err(DemoError::DType {
                    origin,
                    key: key.into(),
                    dtype: ts.to_string(),
                });
            }
        }
        .map_err(corrupt)?;
        // Read the entry to its end (bounded) so that the zip CRC is checked.
        std::io::copy(&mut (&mut entry).take(limit), &mut std::io::sink()).map_err(corrupt)?;
        Ok(Array { shape, data })
    }

    fn bytes(&mut self, key: &'static str, layout: &'static str) -> Result<Vec<u8>, DemoError> {
        Ok(self
            .need(key, layout)?
            .data
            .iter()
            .map(|&b| b as u8)
            .collect())
    }
}

/// Decoded bytes every file may use whatever its size (64 MiB) ...
const DECODED_FREE_BYTES: u64 = 64 << 20;
/// ... plus this many per byte of the file: recorded floats decode to 2-6x their compressed
/// size (f64 from f32 that deflate 1-3x), flags of zeros to far more but they are small; a
/// file whose arrays add up to more is a bomb.
const DECODED_PER_BYTE: u64 = 256;

/// `n` elements of type `T` from `file`, converted to `f64` into one buffer grown as they
/// arrive (never beyond `n`).
fn decode<T, R, F>(file: npyz::NpyFile<R>, n: usize, f: F) -> std::io::Result<Vec<f64>>
where
    T: npyz::Deserialize,
    R: Read,
    F: Fn(T) -> f64,
{
    let reader = file
        .data::<T>()
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e.to_string()))?;
    // The buffer grows with the elements that actually arrive (doubling, never past the `n`
    // the header declares): a small file that declares a large array costs what it holds.
    let mut out = Vec::with_capacity(n.min(1 << 16));
    for v in reader {
        if out.len() == out.capacity() {
            out.reserve_exact(out.len().min(n.saturating_sub(out.len())).max(1));
        }
        out.push(f(v?));
    }
    Ok(out)
}

fn shape_err(origin: &str, detail: String) -> DemoError {
    DemoError::Shape {
        origin: origin.into(),
        detail,
    }
}

impl Demonstrations {
    /// Reads demonstrations from any seekable reader; `origin` names it in error messages.
    ///
    /// # Errors
    /// As [`Demonstrations::load`].
    pub fn from_reader<R: Read + Seek>(
        reader: R,
        origin: &str,
        opts: &LoadOptions,
    ) -> Result<Self, DemoError> {
        let mut r = Reader::new(reader, origin.into(), opts.max_array_bytes)?;
        let layout = match opts.layout {
            Some(l) => l,
            None if r.has("metadata") && r.has("lengths") => Layout::Native,
            None if r.has("obs0") => Layout::Sam,
            None if r.has("obs") && r.has("acs") => Layout::Baselines,
            None => {
                return Err(DemoError::UnknownLayout {
                    origin: origin.into(),
                    keys: r.keys.clone(),
                });
            }
        };
        let demos = match layout {
            Layout::Minari | Layout::D4rl => {
                return Err(DemoError::Invalid {
                    name: "layout",
                    value: format!("{layout:?}"),
                    expected: "an npz layout: HDF5 datasets are read from files, with \
                               Demonstrations::load"
                        .into(),
                });
            }
            Layout::Native => read_native(&mut r)?,
            Layout::Sam => read_sam(&mut r, opts)?,
            Layout::Baselines => read_baselines(&mut r, opts)?,
        };
        if demos.transitions() == 0 {
            return Err(DemoError::Empty {
                origin: origin.into(),
            });
        }
        check_returns(origin, &demos.trajectories)?;
        Ok(demos)
    }

    /// Writes the native layout atomically: to a temporary file beside `path`, synced, then
    /// renamed, so that a crash never leaves a half-written file under `path`.
    ///
    /// # Errors
    /// [`DemoError::Io`].
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), DemoError> {
        let path = path.as_ref();
        let io = |source| DemoError::Io {
            path: path.into(),
            source,
        };
        let tmp = path.with_extension(format!("npz.tmp{}", std::process::id()));
        let result = self.write_native(&tmp).map_err(io);
        if result.is_err() {
            let _ = std::fs::remove_file(&tmp);
            return result;
        }
        std::fs::rename(&tmp, path).map_err(io)
    }

    fn write_native(&self, tmp: &Path) -> std::io::Result<()> {
        let file = File::create(tmp)?;
        let mut npz = NpzWriter::new(BufWriter::new(file));
        let m = self.transitions() as u64;
        let meta = serde_json::json!({
            "format": FORMAT,
            "version": VERSION,
            "env_id": self.env_id,
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
        })
        .to_string()
        .into_bytes();
        let t = &self.trajectories;
        write_array(&mut npz, "metadata", &[meta.len() as u64], meta)?;
        write_array(
            &mut npz,
            "lengths",
            &[t.len() as u64],
            t.iter().map(|t| t.len() as i64),
        )?;
        write_array(
            &mut npz,
            "episode_returns",
            &[t.len() as u64],
            t.iter().map(|t| t.episode_return),
        )?;
        write_array(
            &mut npz,
            "episode_lengths",
            &[t.len() as u64],
            t.iter().map(|t| t.episode_length as i64),
        )?;
        let (od, ad) = (self.obs_dim as u64, self.act_dim as u64);
        write_array(
            &mut npz,
            "obs",
            &[m, od],
            t.iter().flat_map(|t| t.obs.iter().copied()),
        )?;
        let d = self.obs_dim;
        let contiguous = t
            .iter()
            .all(|t| t.len() < 2 || t.next_obs[..(t.len() - 1) * d] == t.obs[d..]);
        if contiguous {
            let finals = t
                .iter()
                .flat_map(|t| t.next_obs[t.next_obs.len() - d..].iter().copied());
            write_array(&mut npz, "final_next_obs", &[t.len() as u64, od], finals)?;
        } else {
            write_array(
                &mut npz,
                "next_obs",
                &[m, od],
                t.iter().flat_map(|t| t.next_obs.iter().copied()),
            )?;
        }
        write_array(
            &mut npz,
            "actions",
            &[m, ad],
            t.iter().flat_map(|t| t.actions.iter().copied()),
        )?;
        write_array(
            &mut npz,
            "rewards",
            &[m],
            t.iter().flat_map(|t| t.rewards.iter().copied()),
        )?;
        write_array(
            &mut npz,
            "terminated",
            &[m],
            t.iter().flat_map(|t| t.terminated.iter().copied()),
        )?;
        write_array(
            &mut npz,
            "truncated",
            &[m],
            t.iter().flat_map(|t| t.truncated.iter().copied()),
        )?;
        for (lo, hi, space) in [
            ("obs_low", "obs_high", &self.observation_space),
            ("act_low", "act_high", &self.action_space),
        ] {
            if let Some(s) = space {
                write_array(&mut npz, lo, &[s.dim() as u64], s.low().iter().copied())?;
                write_array(&mut npz, hi, &[s.dim() as u64], s.high().iter().copied())?;
            }
        }
        let mut w = npz.zip_writer().finish().map_err(std::io::Error::other)?;
        w.flush()?;
        w.get_ref().sync_all()
    }
}

fn write_array<T, W, I>(
    npz: &mut NpzWriter<W>,
    name: &str,
    shape: &[u64],
    data: I,
) -> std::io::Result<()>
where
    T: npyz::AutoSerialize,
    W: Write + Seek,
    I: IntoIterator<Item = T>,
{
    let mut w = npz
        .array::<T>(name, npyz::zip::write::FileOptions::default())?
        .default_dtype()
        .shape(shape)
        .begin_nd()?;
    w.extend(data)?;
    w.finish()
}

fn space(lo: Option<Array>, hi: Option<Array>, dim: usize) -> Option<BoxSpace> {
    match (lo, hi) {
        (Some(l), Some(h)) if l.data.len() == dim && h.data.len() == dim => {
            BoxSpace::new(to_f32(&l.data), to_f32(&h.data)).ok()
        }
        _ => None,
    }
}

fn read_native<R: Read + Seek>(r: &mut Reader<R>) -> Result<Demonstrations, DemoError> {
    const L: &str = "native";
    let origin = r.origin.clone();
    let meta_bytes = r.bytes("metadata", L)?;
    let meta: serde_json::Value =
        serde_json::from_slice(&meta_bytes).map_err(|e| DemoError::Inconsistent {
            origin: origin.clone(),
            detail: format!("metadata is not JSON: {e}"),
        })?;
    if meta["format"] != FORMAT {
        return Err(DemoError::Inconsistent {
            origin,
            detail: format!(
                "metadata format is {}, expected \"{FORMAT}\"",
                meta["format"]
            ),
        });
    }
    let version = meta["version"].as_u64().unwrap_or(0);
    if version != VERSION {
        return Err(DemoError::Inconsistent {
            origin,
            detail: format!("native layout version {version}; this sam reads version {VERSION}"),
        });
    }
    let dim = |k: &str| meta[k].as_u64().filter(|&d| d > 0).map(|d| d as usize);
    let (Some(od), Some(ad)) = (dim("obs_dim"), dim("act_dim")) else {
        return Err(DemoError::Inconsistent {
            origin,
            detail: "metadata lacks a positive obs_dim or act_dim".into(),
        });
    };
    let env_id = meta["env_id"].as_str().map(str::to_owned);
    let lengths = r.need("lengths", L)?.data;
    let rets = r.need("episode_returns", L)?.data;
    let ep_lens = r.need("episode_lengths", L)?.data;
    let n = lengths.len();
    if rets.len() != n || ep_lens.len() != n {
        return Err(shape_err(
            &origin,
            format!(
                "lengths, episode_returns, episode_lengths have {n}, {}, {} entries",
                rets.len(),
                ep_lens.len()
            ),
        ));
    }
    let total: usize = lengths.iter().map(|&l| l as usize).sum();
    fn get<R: Read + Seek>(
        r: &mut Reader<R>,
        key: &'static str,
        width: usize,
        total: usize,
    ) -> Result<Vec<f64>, DemoError> {
        let a = r.need(key, "native")?;
        if a.data.len() != total * width {
            return Err(shape_err(
                &r.origin,
                format!(
                    "`{key}` has shape {:?}, expected [{total}, {width}] (the sum of lengths)",
                    a.shape
                ),
            ));
        }
        check_finite(&r.origin, key, &a.data)?;
        Ok(a.data)
    }
    let obs = get(r, "obs", od, total)?;
    let next_obs = if r.has("next_obs") || !r.has("final_next_obs") {
        get(r, "next_obs", od, total)?
    } else {
        let finals = r.need("final_next_obs", L)?;
        if finals.data.len() != n * od {
            return Err(shape_err(
                &origin,
                format!(
                    "`final_next_obs` has shape {:?}, expected [{n}, {od}]",
                    finals.shape
                ),
            ));
        }
        check_finite(&origin, "final_next_obs", &finals.data)?;
        let mut next = Vec::with_capacity(total * od);
        let mut s = 0;
        for (&len, fin) in lengths.iter().zip(finals.data.chunks_exact(od)) {
            let l = len as usize;
            if l > 0 {
                next.extend_from_slice(&obs[(s + 1) * od..(s + l) * od]);
                next.extend_from_slice(fin);
            }
            s += l;
        }
        next
    };
    let actions = get(r, "actions", ad, total)?;
    let rewards = get(r, "rewards", 1, total)?;
    let terminated = get(r, "terminated", 1, total)?;
    let truncated = get(r, "truncated", 1, total)?;
    check_finite(&origin, "episode_returns", &rets)?;
    let mut trajectories = Vec::with_capacity(n);
    let mut s = 0;
    for i in 0..n {
        let l = lengths[i] as usize;
        trajectories.push(Trajectory {
            obs: to_f32(&obs[s * od..(s + l) * od]),
            actions: to_f32(&actions[s * ad..(s + l) * ad]),
            rewards: rewards[s..s + l].to_vec(),
            next_obs: to_f32(&next_obs[s * od..(s + l) * od]),
            terminated: terminated[s..s + l].iter().map(|&b| b != 0.0).collect(),
            truncated: truncated[s..s + l].iter().map(|&b| b != 0.0).collect(),
            episode_return: rets[i],
            episode_length: ep_lens[i] as usize,
        });
        s += l;
    }
    let observation_space = space(r.maybe("obs_low")?, r.maybe("obs_high")?, od);
    let action_space = space(r.maybe("act_low")?, r.maybe("act_high")?, ad);
    Ok(Demonstrations {
        env_id,
        obs_dim: od,
        act_dim: ad,
        observation_space,
        action_space,
        trajectories,
    })
}

/// Flag semantics shared by the SAM and baselines layouts: a done on step `max_episode_steps`
/// is a truncation, any other done a termination.
fn done_flags(done: bool, step: usize, opts: &LoadOptions) -> (bool, bool) {
    let at_limit = opts.max_episode_steps.is_some_and(|m| step + 1 == m);
    (done && !at_limit, done && at_limit)
}

fn read_sam<R: Read + Seek>(
    r: &mut Reader<R>,
    opts: &LoadOptions,
) -> Result<Demonstrations, DemoError> {
    const L: &str = "SAM";
    let origin = r.origin.clone();
    let obs0 = r.need("obs0", L)?;
    let acs = r.need("acs", L)?;
    let rews = r.need("env_rews", L)?;
    let dones = r.need("dones1", L)?;
    let obs1 = r.need("obs1", L)?;
    let ep_lens = r.need("ep_lens", L)?;
    let rets = r.need("ep_env_rets", L)?;
    let (n, t, od) = match obs0.shape[..] {
        [n, t, d] if d > 0 => (n, t, d),
        _ => {
            return Err(shape_err(
                &origin,
                format!(
                    "`obs0` has shape {:?}, expected [trajectories, T, obs_dim]",
                    obs0.shape
                ),
            ));
        }
    };
    let ad = match acs.shape[..] {
        [an, at, d] if an == n && at == t && d > 0 => d,
        _ => {
            return Err(shape_err(
                &origin,
                format!(
                    "`acs` has shape {:?}, expected [{n}, {t}, act_dim]",
                    acs.shape
                ),
            ));
        }
    };
    for (key, a, want) in [
        ("obs1", &obs1, vec![n, t, od]),
        ("env_rews", &rews, vec![n, t]),
        ("dones1", &dones, vec![n, t]),
        ("ep_lens", &ep_lens, vec![n]),
        ("ep_env_rets", &rets, vec![n]),
    ] {
        // (n, t, 1) is accepted for per-step scalars.
        let ok = a.shape == want || (want.len() == 2 && a.shape == [n, t, 1]);
        if !ok {
            return Err(shape_err(
                &origin,
                format!("`{key}` has shape {:?}, expected {want:?}", a.shape),
            ));
        }
    }
    check_finite(&origin, "ep_env_rets", &rets.data)?;
    let mut trajectories = Vec::with_capacity(n);
    for i in 0..n {
        let len = ep_lens.data[i];
        if !(len >= 1.0 && len <= t as f64 && len.fract() == 0.0) {
            return Err(DemoError::Inconsistent {
                origin,
                detail: format!("ep_lens[{i}] = {len} but trajectories hold T = {t} steps"),
            });
        }
        let len = len as usize;
        let rows = |a: &Array, w: usize, key: &str| -> Result<Vec<f64>, DemoError> {
            let v = a.data[i * t * w..(i * t + len) * w].to_vec();
            check_finite(&origin, key, &v).map(|()| v)
        };
        let d = rows(&dones, 1, "dones1")?;
        let mut terminated = Vec::with_capacity(len);
        let mut truncated = Vec::with_capacity(len);
        for (s, &done) in d.iter().enumerate() {
            let (te, tr) = done_flags(done != 0.0, s, opts);
            terminated.push(te);
            truncated.push(tr || (s + 1 == len && done == 0.0));
        }
        trajectories.push(Trajectory {
            obs: to_f32(&rows(&obs0, od, "obs0")?),
            actions: to_f32(&rows(&acs, ad, "acs")?),
            rewards: rows(&rews, 1, "env_rews")?,
            next_obs: to_f32(&rows(&obs1, od, "obs1")?),
            terminated,
            truncated,
            episode_return: rets.data[i],
            episode_length: len,
        });
    }
    Ok(Demonstrations {
        env_id: None,
        obs_dim: od,
        act_dim: ad,
        observation_space: None,
        action_space: None,
        trajectories,
    })
}

fn read_baselines<R: Read + Seek>(
    r: &mut Reader<R>,
    opts: &LoadOptions,
) -> Result<Demonstrations, DemoError> {
    const L: &str = "baselines";
    let origin = r.origin.clone();
    let obs = r.need("obs", L)?;
    let acs = r.need("acs", L)?;
    let rews = r.need("rews", L)?;
    let rets = r.maybe("ep_rets")?;
    let dones = r.maybe("dones")?;
    let starts = r.maybe("episode_starts")?;
    check_finite(&origin, "obs", &obs.data)?;
    check_finite(&origin, "acs", &acs.data)?;
    check_finite(&origin, "rews", &rews.data)?;
    // Episode boundaries as (start row, length, ended by a done flag) over flat rows.
    let (od, ad, episodes): (usize, usize, Vec<(usize, usize, bool)>) = match (
        &obs.shape[..],
        &acs.shape[..],
    ) {
        ([n, t, od], [an, at, ad]) if an == n && at == t => {
            if rews.data.len() != n * t {
                return Err(shape_err(
                    &origin,
                    format!("`rews` has shape {:?}, expected [{n}, {t}]", rews.shape),
                ));
            }
            let eps = (0..*n)
                .map(|i| match &dones {
                    Some(d) => match (0..*t).find(|&s| d.data[i * t + s] != 0.0) {
                        Some(s) => (i * t, s + 1, true),
                        None => (i * t, *t, false),
                    },
                    None => (i * t, *t, false),
                })
                .collect();
            (*od, *ad, eps)
        }
        ([m, od], [am, ad]) if am == m => {
            if rews.data.len() != *m {
                return Err(shape_err(
                    &origin,
                    format!("`rews` has shape {:?}, expected [{m}]", rews.shape),
                ));
            }
            let mut eps = Vec::new();
            let mut begin = 0;
            for s in 0..*m {
                let ends = match (&starts, &dones) {
                    (Some(st), _) => s + 1 == *m || st.data[s + 1] != 0.0,
                    (None, Some(d)) => d.data[s] != 0.0 || s + 1 == *m,
                    (None, None) => {
                        return Err(shape_err(
                            &origin,
                            "flat `obs` needs `episode_starts` or `dones` to split episodes".into(),
                        ));
                    }
                };
                if ends {
                    let by_done = dones.as_ref().is_some_and(|d| d.data[s] != 0.0);
                    eps.push((begin, s + 1 - begin, by_done));
                    begin = s + 1;
                }
            }
            (*od, *ad, eps)
        }
        _ => {
            return Err(shape_err(
                &origin,
                format!(
                    "`obs` {:?} and `acs` {:?} must both be [trajectories, T, dim] or [transitions, dim]",
                    obs.shape, acs.shape
                ),
            ));
        }
    };
    if od == 0 || ad == 0 {
        return Err(shape_err(
            &origin,
            "zero-width observations or actions".into(),
        ));
    }
    if let Some(r) = &rets
        && r.data.len() != episodes.len()
    {
        return Err(DemoError::Inconsistent {
            origin,
            detail: format!(
                "`ep_rets` has {} entries for {} episodes",
                r.data.len(),
                episodes.len()
            ),
        });
    }
    let trajectories = episodes
        .iter()
        .enumerate()
        .map(|(i, &(start, len, by_done))| {
            let o = &obs.data[start * od..(start + len) * od];
            let mut next = o[od..].to_vec();
            next.extend_from_slice(&o[(len - 1) * od..]);
            let mut terminated = vec![false; len];
            let mut truncated = vec![false; len];
            let (te, tr) = done_flags(by_done, len - 1, opts);
            terminated[len - 1] = te;
            truncated[len - 1] = tr || !by_done;
            let rewards = rews.data[start..start + len].to_vec();
            let episode_return = rets
                .as_ref()
                .map_or_else(|| rewards.iter().sum(), |r| r.data[i]);
            Trajectory {
                obs: to_f32(o),
                actions: to_f32(&acs.data[start * ad..(start + len) * ad]),
                rewards,
                next_obs: to_f32(&next),
                terminated,
                truncated,
                episode_return,
                episode_length: len,
            }
        })
        .collect();
    Ok(Demonstrations {
        env_id: None,
        obs_dim: od,
        act_dim: ad,
        observation_space: None,
        action_space: None,
        trajectories,
    })
}
