//! The `checkpoints/` directory of a run (atomic commits, pruning, discovery), opening and
//! resuming runs; the bytes of each file come from [`crate::records`].
//!
//! A checkpoint is a directory `checkpoints/iter-<N>/` holding one set of files per worker and
//! a `meta.json` that lists every file with its length and FNV-1a 64 checksum. It is written
//! under a temporary name and renamed once every worker has finished, so a process killed
//! mid-write leaves only a `.iter-<N>.tmp` directory behind, which is ignored and removed
//! later; the previous complete checkpoint stays usable.

use crate::AlgoError;
use crate::files::{io_err, write_atomic};
use crate::parallel::AllReduce;
use sam_core::{Env, EnvSnapshot};
use sam_data::Demonstrations;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub(crate) use crate::records::{
    FileEntry, RngState, ckpt_err, fnv1a, from_msgpack, module_bytes, module_from_bytes,
    optim_bytes, optim_from_bytes, read_file, to_msgpack, write_file,
};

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

    /// Moves the damaged checkpoint of iteration `it` out of the rotation, to
    /// `damaged-iter-<it>` (replacing an older one of that name).
    fn set_aside(&self, it: usize) -> Result<(), AlgoError> {
        let from = self.root.join(format!("iter-{it:09}"));
        let to = self.root.join(format!("damaged-iter-{it:09}"));
        if to.exists() {
            std::fs::remove_dir_all(&to).map_err(|e| io_err(&to, e))?;
        }
        std::fs::rename(&from, &to).map_err(|e| io_err(&from, e))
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

/// When a loop evaluates and checkpoints (the config fields of the same names).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Schedule {
    /// Evaluate every this many iterations (and after the last).
    pub eval_every: usize,
    /// Episodes per evaluation.
    pub eval_episodes: usize,
    /// Checkpoint every this many iterations (0: only after the last).
    pub checkpoint_every: usize,
    /// Checkpoints kept.
    pub keep_checkpoints: usize,
    /// Also checkpoint after this many minutes of wall time since the last one (0: never).
    pub checkpoint_minutes: f64,
    /// Write TensorBoard event files.
    pub tensorboard: bool,
}

/// What a learner's config must offer to be run, checkpointed and resumed.
pub(crate) trait RunConfig: Serialize + serde::de::DeserializeOwned + Clone {
    /// The name `run.json` and checkpoints record (`"sam"`, `"gail-trpo"`, ...).
    fn algorithm(&self) -> &'static str;
    /// The run's seed.
    fn seed(&self) -> u64;
    /// Worker threads.
    fn workers(&self) -> usize;
    /// Learner threads of one process (SAM's `threads`; GAIL runs a thread per worker).
    fn learner_threads(&self) -> usize;
    /// The interaction budget (all workers).
    fn interactions(&self) -> usize;
    /// The interaction budget, to extend it on resume.
    fn interactions_mut(&mut self) -> &mut usize;
    /// Interactions of all workers per iteration.
    fn interactions_per_iteration(&self) -> usize;
    /// Iterations of the whole budget.
    fn iterations(&self) -> usize {
        self.interactions()
            .div_ceil(self.interactions_per_iteration())
    }
    /// Expert trajectories used.
    fn demos(&self) -> usize;
    /// When the loop evaluates and checkpoints.
    fn schedule(&self) -> Schedule;
    /// Field checks.
    fn check(&self) -> Result<(), AlgoError>;
    /// Version of this learner's checkpoint layout, the one it writes; bumped on every change
    /// of the layout.
    const FORMAT: u32;
    /// The oldest format this version still reads (`OLDEST_FORMAT..=FORMAT`); older ones, and
    /// newer ones, are refused.
    const OLDEST_FORMAT: u32 = Self::FORMAT;
    /// What changed at the formats no longer read, for the message refusing an older
    /// checkpoint.
    const FORMAT_CHANGE: &'static str;
}

/// The [`RunConfig`] methods both configs answer from fields of the same names.
macro_rules! run_config_fields {
    () => {
        fn seed(&self) -> u64 {
            self.seed
        }
        fn workers(&self) -> usize {
            self.workers
        }
        fn interactions(&self) -> usize {
            self.interactions
        }
        fn interactions_mut(&mut self) -> &mut usize {
            &mut self.interactions
        }
        fn demos(&self) -> usize {
            self.demos
        }
        fn schedule(&self) -> $crate::run::checkpoint::Schedule {
            $crate::run::checkpoint::Schedule {
                eval_every: self.eval_every,
                eval_episodes: self.eval_episodes,
                checkpoint_every: self.checkpoint_every,
                keep_checkpoints: self.keep_checkpoints,
                checkpoint_minutes: self.checkpoint_minutes,
                tensorboard: self.tensorboard,
            }
        }
        fn check(&self) -> Result<(), $crate::AlgoError> {
            self.validate()
        }
    };
}

pub(crate) use run_config_fields;

/// A checkpoint's description (`meta.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct RunMeta<C> {
    pub format: u32,
    pub algorithm: String,
    pub env: String,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub iteration: usize,
    pub interactions: usize,
    pub eval_round: u64,
    pub evaluations: Vec<(usize, f64)>,
    pub wall_seconds: f64,
    pub expert_fingerprint: u64,
    /// Processes of the run (MPI; 1 without), which a resume must match.
    #[serde(default = "one")]
    pub processes: usize,
    /// The SIMD level of the CPU that wrote the checkpoint ([`crate::run::simd_level`]);
    /// `None` in checkpoints written before it was recorded.
    #[serde(default)]
    pub simd: Option<String>,
    pub config: C,
    pub files: Vec<FileEntry>,
}

fn one() -> usize {
    1
}

impl<C: RunConfig> RunMeta<C> {
    /// The description of a run that has not checkpointed yet.
    pub(crate) fn fresh(
        algorithm: &str,
        env: &str,
        obs_dim: usize,
        act_dim: usize,
        cfg: &C,
        expert: Option<&Demonstrations>,
    ) -> Self {
        Self {
            format: C::FORMAT,
            algorithm: algorithm.into(),
            env: env.to_string(),
            obs_dim,
            act_dim,
            iteration: 0,
            interactions: 0,
            eval_round: 0,
            evaluations: Vec::new(),
            wall_seconds: 0.0,
            expert_fingerprint: expert_fingerprint(expert),
            processes: crate::parallel::process_count(),
            simd: Some(crate::run::simd_level().to_string()),
            config: cfg.clone(),
            files: Vec::new(),
        }
    }
}

/// FNV-1a of the demonstrations' observations and actions (0 without demonstrations).
pub(crate) fn expert_fingerprint(d: Option<&Demonstrations>) -> u64 {
    match d {
        None => 0,
        Some(d) => {
            let (o, a) = d.flat_obs_actions();
            let bytes: Vec<u8> = o.iter().chain(&a).flat_map(|x| x.to_le_bytes()).collect();
            fnv1a(&bytes)
        }
    }
}

/// A worker's env and current observation in a checkpoint.
#[derive(Serialize, Deserialize)]
pub(crate) struct RunState {
    obs: Vec<f32>,
    env: EnvSnapshot,
}

/// Writes worker `rank`'s env snapshot and observation.
pub(crate) fn save_run_state(
    dir: &Path,
    rank: usize,
    env: &dyn Env,
    obs: &[f32],
) -> Result<(), AlgoError> {
    let state = RunState {
        obs: obs.to_vec(),
        env: env.snapshot()?,
    };
    write_file(dir, &format!("w{rank}-run.msgpack"), &to_msgpack(&state)?)?;
    Ok(())
}

/// Restores worker `rank`'s env and returns its observation.
pub(crate) fn load_run_state(
    dir: &Path,
    rank: usize,
    files: &[FileEntry],
    env: &mut dyn Env,
) -> Result<Vec<f32>, AlgoError> {
    let name = format!("w{rank}-run.msgpack");
    let bytes = read_file(dir, &name, files)?;
    let state: RunState = from_msgpack(&bytes, &dir.join(&name))?;
    env.restore(&state.env)?;
    Ok(state.obs)
}

/// Every worker stages its part with `save`; after a collective status check worker 0 lists and
/// checksums the files into `meta.json` and renames the directory into place; a second status
/// check tells everyone whether the commit succeeded (and keeps the next collective calls after
/// it).
pub(crate) fn write_collective<G: AllReduce + ?Sized, C: Serialize + Clone>(
    group: &G,
    run_dir: &Path,
    meta: &RunMeta<C>,
    keep: usize,
    save: impl FnOnce(&Path) -> Result<(), AlgoError>,
) -> Result<(), AlgoError> {
    let ckpts = CheckpointDir::new(run_dir);
    let written = ckpts.staging(meta.iteration).and_then(|dir| {
        save(&dir)?;
        Ok(dir)
    });
    let failed = first_failure(group, &written);
    let dir = written?;
    if let Some((k, why)) = failed {
        return Err(ckpt_err(
            &dir,
            format!("worker {k} could not write its part: {why}"),
        ));
    }
    let committed = if group.rank() == 0 {
        commit(&ckpts, &dir, meta, keep)
    } else {
        Ok(())
    };
    let failed = first_failure(group, &committed);
    committed?;
    if let Some((_, why)) = failed {
        return Err(ckpt_err(
            &dir,
            format!("worker 0 could not commit the checkpoint: {why}"),
        ));
    }
    Ok(())
}

/// The first member whose `result` is an error, with that error's message: every member learns
/// why another one failed, so the one whose report reaches the user first (under MPI, the first
/// to abort the job) names the real cause.
fn first_failure<G: AllReduce + ?Sized, T>(
    group: &G,
    result: &Result<T, AlgoError>,
) -> Option<(usize, String)> {
    let mine = match result {
        Ok(_) => Ok(String::new()),
        Err(e) => Err(e.to_string()),
    };
    exchange(group, mine)
        .into_iter()
        .enumerate()
        .find_map(|(k, r)| r.err().map(|why| (k, why)))
}

/// Every member's outcome, `Ok(text)` or `Err(message)`, in rank order, as every member learns
/// them (a collective: every member calls it). Texts travel as one value per byte, at most
/// 1 KiB each.
fn exchange<G: AllReduce + ?Sized>(
    group: &G,
    mine: Result<String, String>,
) -> Vec<Result<String, String>> {
    let (tag, text) = match &mine {
        Ok(t) => (1.0, t),
        Err(t) => (0.0, t),
    };
    let msg: Vec<f32> = std::iter::once(tag)
        .chain(text.bytes().take(1024).map(f32::from))
        .collect();
    group
        .gather(&msg)
        .into_iter()
        .map(|m| {
            let bytes: Vec<u8> = m.iter().skip(1).map(|&b| b as u8).collect();
            let text = String::from_utf8_lossy(&bytes).into_owned();
            if m.first() == Some(&1.0) {
                Ok(text)
            } else {
                Err(text)
            }
        })
        .collect()
}

/// Opens a run on every member of `group` in turn: member 0 (the one that writes the run's
/// shared files and holds its lock) first, the others once it has finished, so that none of
/// them reads the run directory while member 0 changes it (a new run's `config.json`, a
/// resume's cut logs, a damaged checkpoint set aside). Every member returns the same outcome:
/// an error if any member's `open` failed (the first one's message, naming its rank), or if
/// two members opened different things (`fingerprint`: where the run starts and its budget),
/// and otherwise what it opened. A collective: every member calls it, before any other.
#[cfg_attr(not(feature = "mpi"), allow(dead_code))]
pub(crate) fn open_in_turn<G: AllReduce + ?Sized, T>(
    group: &G,
    run_dir: &Path,
    open: impl FnOnce() -> Result<T, AlgoError>,
    fingerprint: impl Fn(&T) -> String,
) -> Result<T, AlgoError> {
    let other = |k: usize, why: &str| AlgoError::Io {
        path: run_dir.display().to_string(),
        message: format!("rank {k} could not open the run: {why}"),
    };
    // Member 0 opens; the others wait for its outcome, then open what it left.
    let opened = if group.rank() == 0 {
        let r = open();
        exchange(
            group,
            r.as_ref().map(|_| String::new()).map_err(|e| e.to_string()),
        );
        // Member 0's failure ends its opening here, after the others learned it.
        Ok(r?)
    } else {
        if let Some(Err(why)) = exchange(group, Ok(String::new())).into_iter().next() {
            return Err(other(0, &why));
        }
        open()
    };
    let mine = opened.as_ref().map(&fingerprint).map_err(|e| e.to_string());
    let all = exchange(group, mine);
    if let Some((k, why)) = all
        .iter()
        .enumerate()
        .find_map(|(k, r)| r.as_ref().err().map(|why| (k, why)))
    {
        return match opened {
            Err(e) if k == group.rank() => Err(e),
            _ => Err(other(k, why)),
        };
    }
    if let Some((k, Ok(theirs))) = all.iter().enumerate().find(|(_, r)| *r != &all[0]) {
        let ours = all[0].as_ref().map_or("", |s| s.as_str());
        return Err(ckpt_err(
            run_dir,
            format!(
                "rank {k} opened {theirs} where rank 0 opened {ours}: the directory changed \
                 while the run was being opened (another program writing in it?); start again"
            ),
        ));
    }
    opened
}

/// [`open_in_turn`] over the MPI world when this process is one of several (feature `mpi`);
/// otherwise just `open()`.
#[cfg_attr(not(feature = "mpi"), allow(unused_variables))]
pub(crate) fn open_everywhere<C: RunConfig>(
    run_dir: &Path,
    open: impl FnOnce() -> Result<Opened<C>, AlgoError>,
) -> Result<Opened<C>, AlgoError> {
    #[cfg(feature = "mpi")]
    if let Some(group) = crate::parallel::mpi::MpiGroup::world() {
        return open_in_turn(&group, run_dir, open, Opened::fingerprint);
    }
    open()
}

fn commit<C: Serialize + Clone>(
    ckpts: &CheckpointDir,
    dir: &Path,
    meta: &RunMeta<C>,
    keep: usize,
) -> Result<(), AlgoError> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map_err(|e| io_err(dir, e))?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != "meta.json")
        .collect();
    names.sort();
    let mut files = Vec::with_capacity(names.len());
    for name in names {
        let p = dir.join(&name);
        let bytes = std::fs::read(&p).map_err(|e| io_err(&p, e))?;
        files.push(FileEntry {
            name,
            bytes: bytes.len() as u64,
            fnv1a: fnv1a(&bytes),
        });
    }
    let meta = RunMeta {
        files,
        ..meta.clone()
    };
    let json = serde_json::to_string_pretty(&meta).map_err(|e| io_err(dir, e))?;
    write_atomic(&dir.join("meta.json"), json.as_bytes())?;
    ckpts.commit(dir, meta.iteration, keep)?;
    Ok(())
}

/// Where a resumed run starts: the checkpoint directory and its metadata.
pub(crate) struct Resume<C> {
    pub dir: PathBuf,
    pub meta: RunMeta<C>,
}

/// A run ready to train: new (from [`open_new`]) or opened from its newest checkpoint (from
/// [`open_latest`]), checked against the env and demonstrations given.
pub(crate) struct Opened<C> {
    /// Where a resumed run starts again (the checkpoint as stored); `None` for a new run.
    pub resume: Option<Resume<C>>,
    /// The metadata of the run (for a resumed one, the config with the budget given).
    pub meta: RunMeta<C>,
    /// The validated config.
    pub cfg: C,
    /// The env's action space.
    pub space: sam_core::BoxSpace,
    /// The demonstrations used (the config's first `demos`), checked against the env.
    pub expert: Option<Demonstrations>,
    /// The run directory's lock, held until the run ends (the writing process only).
    pub _lock: Option<crate::run::RunLock>,
}

impl<C: RunConfig> Opened<C> {
    /// What members of a group must agree on having opened: where the run starts and its budget.
    #[cfg_attr(not(feature = "mpi"), allow(dead_code))]
    fn fingerprint(&self) -> String {
        format!(
            "iteration {} of a {}-interaction run",
            self.resume.as_ref().map_or(0, |r| r.meta.iteration),
            self.cfg.interactions()
        )
    }
}

/// Starts a new run in `run_dir`: checks `cfg`, probes `make_env(0)`, checks and cuts the
/// demonstrations, takes the directory's lock, refuses a directory that already holds a run,
/// creates the directory and writes `config.json` (atomically) and `run.json`.
pub(crate) fn open_new<C: RunConfig, F>(
    make_env: &F,
    demos: Option<&Demonstrations>,
    cfg: C,
    run_dir: &Path,
) -> Result<Opened<C>, AlgoError>
where
    F: Fn(usize) -> Result<Box<dyn Env>, AlgoError>,
{
    open_fresh(make_env, demos, cfg, run_dir, None)
}

/// [`open_new`], or with `lock` given, the restart of a run that wrote no checkpoint (its
/// directory already holds its config).
fn open_fresh<C: RunConfig, F>(
    make_env: &F,
    demos: Option<&Demonstrations>,
    cfg: C,
    run_dir: &Path,
    lock: Option<crate::run::RunLock>,
) -> Result<Opened<C>, AlgoError>
where
    F: Fn(usize) -> Result<Box<dyn Env>, AlgoError>,
{
    cfg.check()?;
    let algorithm = cfg.algorithm();
    let probe = make_env(0)?;
    let expert = match demos {
        Some(d) => {
            d.check_env(probe.as_ref())?;
            Some(d.first(cfg.demos())?)
        }
        None => None,
    };
    let obs_dim = probe.observation_space().dim();
    let env_id = probe.spec().id.clone();
    let random_return = probe.spec().random_return;
    let space = probe.action_space().clone();
    drop(probe);
    // One process writes the run's shared files (MPI: rank 0) and holds the lock.
    let lead = crate::parallel::process_rank() == 0;
    let lock = match lock {
        Some(l) => Some(l),
        None if lead => {
            let l = crate::run::RunLock::acquire(run_dir)?;
            crate::run::ensure_no_run(run_dir)?;
            Some(l)
        }
        None => None,
    };
    if lead {
        std::fs::create_dir_all(run_dir).map_err(|e| io_err(run_dir, e))?;
        save_config(run_dir, &cfg)?;
        crate::run::RunInfo::new(
            algorithm,
            &env_id,
            cfg.seed(),
            cfg.workers(),
            cfg.interactions(),
            expert.as_ref(),
        )?
        .with_random_return(random_return)
        .with_parallelism(cfg.learner_threads(), crate::parallel::process_count())
        .save(run_dir)?;
    }
    let meta = RunMeta::fresh(
        algorithm,
        &env_id,
        obs_dim,
        space.dim(),
        &cfg,
        expert.as_ref(),
    );
    Ok(Opened {
        resume: None,
        meta,
        cfg,
        space,
        expert,
        _lock: lock,
    })
}

/// Opens the newest complete checkpoint of `run_dir`: reads `meta.json`, checks the format,
/// the task (id and dimensions of `make_env(0)`), the demonstrations (fingerprint) and the
/// budget (`interactions` may extend it), and cuts `metrics.csv` and `eval.csv` back to the
/// checkpoint (column 0 = iteration, column 1 = interactions).
pub(crate) fn open_latest<C: RunConfig, F>(
    make_env: &F,
    demos: Option<&Demonstrations>,
    run_dir: &Path,
    interactions: Option<usize>,
) -> Result<Opened<C>, AlgoError>
where
    F: Fn(usize) -> Result<Box<dyn Env>, AlgoError>,
{
    let lock = if crate::parallel::process_rank() == 0 {
        Some(crate::run::RunLock::acquire(run_dir)?)
    } else {
        None
    };
    let Some((dir, meta)) = newest_intact::<C>(run_dir)? else {
        return restart(make_env, demos, run_dir, interactions, lock);
    };
    let bad = |detail: String| ckpt_err(&dir, detail);
    let processes = crate::parallel::process_count();
    if meta.processes != processes {
        return Err(bad(format!(
            "the run was written by {} process(es) and this is {processes}: resume it with the \
             same count (`mpirun -np {}`, or without mpirun for 1)",
            meta.processes, meta.processes
        )));
    }
    let mut cfg = meta.config.clone();
    match interactions {
        Some(n) => *cfg.interactions_mut() = n,
        // A change of budget killed before its first checkpoint: `run.json` already says the
        // new budget (`rebudget`), so a plain resume goes on with it.
        None => {
            if let Ok(info) = crate::run::RunInfo::load(run_dir) {
                *cfg.interactions_mut() = info.interactions;
            }
        }
    }
    cfg.check()?;
    let probe = make_env(0)?;
    if probe.spec().id != meta.env
        || probe.observation_space().dim() != meta.obs_dim
        || probe.action_space().dim() != meta.act_dim
    {
        return Err(bad(format!(
            "the run was trained on {} ({} observations, {} actions), not on {} ({}, {})",
            meta.env,
            meta.obs_dim,
            meta.act_dim,
            probe.spec().id,
            probe.observation_space().dim(),
            probe.action_space().dim()
        )));
    }
    let expert = match demos {
        Some(d) => {
            d.check_env(probe.as_ref())?;
            Some(d.first(cfg.demos())?)
        }
        None => None,
    };
    if expert_fingerprint(expert.as_ref()) != meta.expert_fingerprint {
        return Err(bad(
            "the demonstrations differ from the ones the run was trained with".into(),
        ));
    }
    let space = probe.action_space().clone();
    drop(probe);
    if meta.iteration > cfg.iterations() {
        return Err(bad(format!(
            "the checkpoint is at {} interactions, beyond the budget of {}",
            meta.interactions,
            cfg.interactions()
        )));
    }
    // Rows written after the checkpoint are made again (by the one process that writes them).
    let (it, n) = (meta.iteration, meta.interactions);
    let col = |f: &[&str], k: usize| f.get(k).and_then(|v| v.parse::<usize>().ok());
    if crate::parallel::process_rank() == 0 {
        truncate_csv(&run_dir.join("metrics.csv"), |f| {
            col(f, 0).is_some_and(|v| v <= it)
        })?;
        truncate_csv(&run_dir.join("eval.csv"), |f| {
            col(f, 1).is_some_and(|v| v <= n)
        })?;
        let online = run_dir.join(ONLINE_EVAL_CSV);
        if online.exists() {
            truncate_csv(&online, |f| col(f, 1).is_some_and(|v| v <= n))?;
        }
    }
    let before = meta.config.interactions();
    if cfg.interactions() != before && crate::parallel::process_rank() == 0 {
        rebudget(run_dir, &cfg, before)?;
    }
    if let Some(note) = simd_change(meta.simd.as_deref(), crate::run::simd_level())
        && crate::parallel::process_rank() == 0
    {
        eprintln!("warning: {}: {note}", run_dir.display());
        append_resume_log(run_dir, &[note])?;
    }
    // The continued run's checkpoints say what writes them: this version's format (a
    // checkpoint of an older one that it reads is continued in its own) and this CPU.
    let mut continued = meta.clone();
    continued.config = cfg.clone();
    continued.format = C::FORMAT;
    continued.simd = Some(crate::run::simd_level().to_string());
    Ok(Opened {
        resume: Some(Resume { dir, meta }),
        meta: continued,
        cfg,
        space,
        expert,
        _lock: lock,
    })
}

/// Writes `run_dir/config.json` (pretty JSON) atomically.
fn save_config<C: RunConfig>(run_dir: &Path, cfg: &C) -> Result<(), AlgoError> {
    let json = serde_json::to_string_pretty(cfg).map_err(|e| io_err(run_dir, e))?;
    write_atomic(&run_dir.join("config.json"), json.as_bytes())
}

/// The files of a finished run's final policy (`actor` for SAM, `policy` for GAIL), which say
/// that the run reached its budget.
/// The online actor's evaluations beside `eval.csv` (runs that evaluate an average of the actor).
pub(crate) const ONLINE_EVAL_CSV: &str = "eval_online.csv";

const FINAL_POLICY_FILES: [&str; 5] = [
    "actor.mpk",
    "actor.json",
    "policy.mpk",
    "policy.json",
    "obs_norm.json",
];

/// A run resumed with another budget than its checkpoint's (`interactions` of the resume
/// functions): the final policy of the shorter budget is removed first, so that until the run
/// reaches the new budget its directory reads as an unfinished run (a process killed in
/// between leaves a run that a plain resume finishes at the old budget, and that can be
/// extended again); then `config.json` and `run.json` say the new budget (from then on a plain
/// resume goes on to it), and `resume.log` the change. The best policy (`*_best.*`) stays: its
/// evaluation is among the kept rows.
fn rebudget<C: RunConfig>(run_dir: &Path, cfg: &C, before: usize) -> Result<(), AlgoError> {
    for f in FINAL_POLICY_FILES {
        let p = run_dir.join(f);
        match std::fs::remove_file(&p) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io_err(&p, e)),
            _ => {}
        }
    }
    save_config(run_dir, cfg)?;
    let mut info = crate::run::RunInfo::load(run_dir)?;
    info.interactions = cfg.interactions();
    info.save(run_dir)?;
    append_resume_log(
        run_dir,
        &[format!(
            "budget changed from {before} to {} interactions",
            cfg.interactions()
        )],
    )
}

/// Why a checkpoint cannot be resumed from.
enum Unusable {
    /// Its files are damaged (unreadable `meta.json`, a file missing, cut or changed): an older
    /// checkpoint may still serve.
    Damaged(AlgoError),
    /// It is intact but cannot be read by this version (another format): no older checkpoint
    /// of the run can be either.
    Refused(AlgoError),
}

/// Reads a complete checkpoint's `meta.json` (format first) and checks every file it lists as
/// loading it will ([`read_file`]: present, of the listed size, checked before reading, and
/// checksum), one file at a time.
fn verify<C: RunConfig>(dir: &Path) -> Result<RunMeta<C>, Unusable> {
    let meta_path = dir.join("meta.json");
    let damaged = |e: AlgoError| Unusable::Damaged(e);
    let text = crate::files::read_text_bounded(&meta_path, crate::files::MAX_JSON_BYTES)
        .map_err(damaged)?;
    let unreadable =
        |e: serde_json::Error| Unusable::Damaged(ckpt_err(&meta_path, format!("unreadable ({e})")));
    #[derive(Deserialize)]
    struct Format {
        format: u32,
    }
    let format: Format = serde_json::from_str(&text).map_err(unreadable)?;
    if !(C::OLDEST_FORMAT..=C::FORMAT).contains(&format.format) {
        let (age, what_to_do) = if format.format > C::FORMAT {
            ("newer", "resume it with the version that wrote it")
        } else {
            ("older", C::FORMAT_CHANGE)
        };
        return Err(Unusable::Refused(ckpt_err(
            dir,
            format!(
                "checkpoint format {} is {age} than this version reads (formats {} to {}): \
                 {what_to_do}",
                format.format,
                C::OLDEST_FORMAT,
                C::FORMAT
            ),
        )));
    }
    let meta: RunMeta<C> = serde_json::from_str(&text).map_err(unreadable)?;
    for f in &meta.files {
        read_file(dir, &f.name, &meta.files).map_err(damaged)?;
    }
    Ok(meta)
}

/// The newest checkpoint of `run_dir` whose files are all intact, with its metadata, or `None`
/// when the run has no complete checkpoint. Damaged newer ones are moved aside to
/// `checkpoints/damaged-iter-<N>` (kept for inspection, out of the rotation) by the lead
/// process, and what happened is written to stderr and to `resume.log`.
///
/// # Errors
/// A checkpoint this version cannot read (another format), or damage in every checkpoint.
fn newest_intact<C: RunConfig>(run_dir: &Path) -> Result<Option<(PathBuf, RunMeta<C>)>, AlgoError> {
    let ckpts = CheckpointDir::new(run_dir);
    let all = ckpts.complete()?;
    if all.is_empty() {
        return Ok(None);
    }
    let lead = crate::parallel::process_rank() == 0;
    let mut damaged = Vec::new();
    for (it, dir) in all.into_iter().rev() {
        match verify::<C>(&dir) {
            Ok(meta) => {
                if lead {
                    let mut lines: Vec<String> = damaged
                        .iter()
                        .map(|(d, e): &(usize, AlgoError)| {
                            format!(
                                "checkpoint iter-{d:09} is damaged ({e}): moved to \
                                 checkpoints/damaged-iter-{d:09}; resuming from iter-{it:09}"
                            )
                        })
                        .collect();
                    for (d, _) in &damaged {
                        ckpts.set_aside(*d)?;
                    }
                    for l in &lines {
                        eprintln!("warning: {}: {l}", run_dir.display());
                    }
                    lines.push(format!(
                        "resumed from iter-{it:09} ({} interactions)",
                        meta.interactions
                    ));
                    append_resume_log(run_dir, &lines)?;
                }
                return Ok(Some((dir, meta)));
            }
            Err(Unusable::Refused(e)) => return Err(e),
            Err(Unusable::Damaged(e)) => damaged.push((it, e)),
        }
    }
    let list: Vec<String> = damaged
        .iter()
        .map(|(d, e)| format!("iter-{d:09}: {e}"))
        .collect();
    Err(ckpt_err(
        &ckpts.root,
        format!(
            "no intact checkpoint to resume from ({}); move checkpoints/ aside to start the run \
             again from its config.json",
            list.join("; ")
        ),
    ))
}

/// What to note when a checkpoint written at SIMD level `then` is resumed at level `now`:
/// nothing on the same level (or for a checkpoint that did not record its level).
fn simd_change(then: Option<&str>, now: &str) -> Option<String> {
    match then {
        Some(then) if then != now => Some(format!(
            "the checkpoint was written on a CPU whose kernels run at {then} and this one runs \
             them at {now}: the run goes on, but from here it is not bit-identical to an \
             uninterrupted run on either CPU (floating-point sums round differently)"
        )),
        _ => None,
    }
}

/// Appends `lines` to `run_dir/resume.log`, each stamped with the Unix time.
fn append_resume_log(run_dir: &Path, lines: &[String]) -> Result<(), AlgoError> {
    use std::io::Write;
    let path = run_dir.join("resume.log");
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let text: String = lines.iter().map(|l| format!("{now} {l}\n")).collect();
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .map_err(|e| io_err(&path, e))
}

/// A run that stopped before its first checkpoint starts again from its `config.json`: its
/// logs and any half-written checkpoint are removed first.
fn restart<C: RunConfig, F>(
    make_env: &F,
    demos: Option<&Demonstrations>,
    run_dir: &Path,
    interactions: Option<usize>,
    lock: Option<crate::run::RunLock>,
) -> Result<Opened<C>, AlgoError>
where
    F: Fn(usize) -> Result<Box<dyn Env>, AlgoError>,
{
    let path = run_dir.join("config.json");
    if !path.is_file() {
        return Err(ckpt_err(
            &run_dir.join("checkpoints"),
            "no complete checkpoint to resume from, and no config.json to start the run again \
             from: not a run directory",
        ));
    }
    let mut cfg: C = crate::files::load_config(&path)?;
    if let Some(n) = interactions {
        *cfg.interactions_mut() = n;
    }
    if crate::parallel::process_rank() == 0 {
        for f in ["metrics.csv", "eval.csv", ONLINE_EVAL_CSV] {
            match std::fs::remove_file(run_dir.join(f)) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(io_err(&run_dir.join(f), e));
                }
                _ => {}
            }
        }
        let ckpts = run_dir.join("checkpoints");
        if ckpts.exists() {
            std::fs::remove_dir_all(&ckpts).map_err(|e| io_err(&ckpts, e))?;
        }
    }
    open_fresh(make_env, demos, cfg, run_dir, lock)
}

/// The iteration of `run_dir`'s newest complete checkpoint, `None` if it has none (a resume
/// then starts the run again from its `config.json`).
///
/// # Errors
/// [`AlgoError::Io`] when the checkpoint directory cannot be listed.
pub fn latest_checkpoint(run_dir: &Path) -> Result<Option<usize>, AlgoError> {
    Ok(CheckpointDir::new(run_dir).latest()?.map(|(it, _)| it))
}

/// Test support: rewrites the complete checkpoint `dir` the way the format before the
/// discriminator's statistics file wrote it. For each `(state file, prefix)`, the statistics
/// of `{prefix}disc_norms.msgpack` go into the state file (`T`) through `put`, the statistics
/// file is removed, and `meta.json` lists the changed files under format `format`.
#[cfg(test)]
mod tests {
    use super::*;
    use crate::parallel::ThreadGroup;

    #[test]
    fn a_resume_on_another_simd_level_is_noted_and_the_same_level_is_not() {
        assert_eq!(simd_change(Some("x86-64-v3"), "x86-64-v3"), None);
        assert_eq!(
            simd_change(None, "x86-64-v4"),
            None,
            "checkpoint without a level"
        );
        let note = simd_change(Some("x86-64-v3"), "x86-64-v4").unwrap();
        assert!(
            note.contains("at x86-64-v3 and this one runs them at x86-64-v4")
                && note.contains("not bit-identical"),
            "{note}"
        );
    }

    /// Runs `open_in_turn` on a group of three threads, member `k` opening with `open(k)`
    /// (value `k`'s fingerprint is the value itself); returns each member's outcome as text.
    fn open_three(
        open: impl Fn(usize) -> Result<String, AlgoError> + Sync,
    ) -> Vec<Result<String, String>> {
        std::thread::scope(|s| {
            let open = &open;
            let handles: Vec<_> = ThreadGroup::new(3)
                .into_iter()
                .map(|g| {
                    s.spawn(move || {
                        let k = g.rank();
                        open_in_turn(&g, Path::new("run"), || open(k), Clone::clone)
                            .map_err(|e| e.to_string())
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        })
    }

    #[test]
    fn members_open_after_member_0_and_agree() {
        use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
        let done = AtomicBool::new(false);
        let early = AtomicUsize::new(0);
        let out = open_three(|k| {
            if k == 0 {
                std::thread::sleep(std::time::Duration::from_millis(50));
                done.store(true, Ordering::SeqCst);
            } else if !done.load(Ordering::SeqCst) {
                early.fetch_add(1, Ordering::SeqCst);
            }
            Ok("iteration 20".to_string())
        });
        assert_eq!(
            early.load(Ordering::SeqCst),
            0,
            "a member opened before member 0"
        );
        assert_eq!(out, vec![Ok("iteration 20".to_string()); 3]);
    }

    #[test]
    fn a_failure_of_member_0_stops_every_member_before_it_opens() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        let opened = AtomicUsize::new(0);
        let out = open_three(|k| {
            opened.fetch_add(1, Ordering::SeqCst);
            if k == 0 {
                Err(ckpt_err(Path::new("run"), "it already holds a run"))
            } else {
                Ok(String::new())
            }
        });
        assert_eq!(opened.load(Ordering::SeqCst), 1, "only member 0 opened");
        assert_eq!(
            out[0],
            Err("checkpoint run does not fit: it already holds a run".into())
        );
        for r in &out[1..] {
            assert_eq!(
                r,
                &Err(
                    "run: rank 0 could not open the run: checkpoint run does not fit: it \
                      already holds a run"
                        .into()
                )
            );
        }
    }

    #[test]
    fn a_failure_of_another_member_fails_every_member_with_its_message() {
        let out = open_three(|k| {
            if k == 2 {
                Err(ckpt_err(Path::new("run"), "disk gone"))
            } else {
                Ok("iteration 0".into())
            }
        });
        let own = "checkpoint run does not fit: disk gone";
        assert_eq!(out[2], Err(own.into()));
        for r in &out[..2] {
            assert_eq!(
                r,
                &Err(format!("run: rank 2 could not open the run: {own}"))
            );
        }
    }

    #[test]
    fn members_that_opened_different_things_all_fail() {
        let out = open_three(|k| {
            Ok(if k == 1 {
                "iteration 40".into()
            } else {
                "iteration 20".into()
            })
        });
        for r in &out {
            let why = r.as_ref().expect_err("a mismatch is an error");
            assert!(
                why.contains("rank 1 opened iteration 40 where rank 0 opened iteration 20"),
                "{why}"
            );
        }
    }

    #[test]
    fn every_member_learns_which_member_failed_and_why() {
        let reports: Vec<Option<(usize, String)>> = std::thread::scope(|s| {
            let handles: Vec<_> = ThreadGroup::new(3)
                .into_iter()
                .map(|g| {
                    s.spawn(move || {
                        let mine: Result<(), AlgoError> = if g.rank() == 0 {
                            Ok(())
                        } else {
                            Err(ckpt_err(
                                Path::new("x"),
                                format!("disk full on member {}", g.rank()),
                            ))
                        };
                        first_failure(&g, &mine)
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        for r in &reports {
            let (k, why) = r.as_ref().expect("a failure is reported");
            assert_eq!(*k, 1);
            assert!(why.ends_with("disk full on member 1"), "{why}");
        }
        let ok = first_failure(&crate::parallel::Single, &Ok::<(), AlgoError>(()));
        assert_eq!(ok, None);
    }
}
