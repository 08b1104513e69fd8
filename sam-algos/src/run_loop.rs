//! The bookkeeping every training loop shares (SAM and GAIL): logs opened new or resumed, the
//! clock, evaluations into `eval.csv`, progress reports and collective checkpoints.
//!
//! The loops themselves stay in `sam_run` and `gail_run` and read like their algorithms; this
//! module holds what is the same in both.

use crate::checkpoint::{FileEntry, RunMeta};
use crate::files::io_err;
use crate::sam_run::Progress;
use crate::{AlgoError, AllReduce};
use sam_core::Env;
use serde::Serialize;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// A worker whose whole training state can be written into and read back from a checkpoint.
pub(crate) trait Checkpointed {
    /// The worker group it averages with.
    type Group: AllReduce + ?Sized;
    /// Its group (checkpoints are written collectively).
    fn group(&self) -> &Self::Group;
    /// Its rank in the group.
    fn rank(&self) -> usize {
        self.group().rank()
    }
    /// Writes this worker's files into the staging directory `dir`.
    fn save_state(&self, dir: &Path) -> Result<(), AlgoError>;
    /// Restores this worker's files from a committed checkpoint, checking their checksums.
    fn load_state(&mut self, dir: &Path, files: &[FileEntry]) -> Result<(), AlgoError>;
}

/// Where a resumed run starts: the checkpoint directory and its metadata.
pub(crate) struct Resume<C> {
    pub dir: PathBuf,
    pub meta: RunMeta<C>,
}

/// One worker's side of a run: its logs (worker 0 only), clock, evaluations and checkpoints.
pub(crate) struct RunLog<'a, C> {
    run_dir: &'a Path,
    lead: bool,
    /// `metrics.csv`, open on worker 0 only.
    pub metrics: Option<File>,
    eval_csv: Option<File>,
    start: Instant,
    wall_offset: f64,
    eval_round: u64,
    /// `(interactions, mean return)` of every evaluation so far (resumed ones included).
    pub evaluations: Vec<(usize, f64)>,
    first: usize,
    interactions: usize,
    meta: &'a RunMeta<C>,
    progress: &'a (dyn Fn(&Progress) + Sync),
}

impl<'a, C: Serialize + Clone> RunLog<'a, C> {
    /// Opens the logs (new, or appended to when resuming). When resuming, also restores the
    /// worker's state and its env from the checkpoint and returns the observation to go on from;
    /// a fresh run returns `None` and the caller starts its episodes.
    pub(crate) fn open<W: Checkpointed>(
        worker: &mut W,
        env: &mut dyn Env,
        run_dir: &'a Path,
        metrics_header: &str,
        meta: &'a RunMeta<C>,
        resume: Option<&Resume<C>>,
        progress: &'a (dyn Fn(&Progress) + Sync),
    ) -> Result<(Self, Option<Vec<f32>>), AlgoError> {
        let lead = worker.rank() == 0;
        let (metrics, eval_csv) =
            crate::files::open_logs(run_dir, lead, resume.is_some(), metrics_header)?;
        let mut log = Self {
            run_dir,
            lead,
            metrics,
            eval_csv,
            start: Instant::now(),
            wall_offset: 0.0,
            eval_round: 0,
            evaluations: Vec::new(),
            first: 1,
            interactions: 0,
            meta,
            progress,
        };
        let obs = match resume {
            None => None,
            Some(r) => {
                worker.load_state(&r.dir, &r.meta.files)?;
                let obs =
                    crate::checkpoint::load_run_state(&r.dir, worker.rank(), &r.meta.files, env)?;
                log.evaluations = r.meta.evaluations.clone();
                log.eval_round = r.meta.eval_round;
                log.wall_offset = r.meta.wall_seconds;
                log.first = r.meta.iteration + 1;
                log.interactions = r.meta.interactions;
                Some(obs)
            }
        };
        Ok((log, obs))
    }

    /// The first iteration to run (1, or the one after the checkpoint).
    pub(crate) fn first_iteration(&self) -> usize {
        self.first
    }

    /// Interactions made before this process started (0 for a fresh run).
    pub(crate) fn resumed_interactions(&self) -> usize {
        self.interactions
    }

    /// Whether this is worker 0 (the one that logs and evaluates).
    pub(crate) fn lead(&self) -> bool {
        self.lead
    }

    /// Seconds of training so far, resumed time included.
    pub(crate) fn wall(&self) -> f64 {
        self.wall_offset + self.start.elapsed().as_secs_f64()
    }

    /// Writes a `metrics.csv` row (worker 0 only).
    pub(crate) fn metrics_row(&mut self, row: std::fmt::Arguments<'_>) -> Result<(), AlgoError> {
        if let Some(m) = self.metrics.as_mut() {
            m.write_fmt(row)
                .and_then(|()| m.write_all(b"\n"))
                .map_err(|e| io_err(self.run_dir, e))?;
        }
        Ok(())
    }

    /// Runs `episodes` evaluation episodes of `act` on `eval_env` (worker 0; a no-op without an
    /// eval env), seeded `seed + 10_000_000 + round`, writes one `eval.csv` row per episode,
    /// flushes the logs and records the mean.
    pub(crate) fn evaluate(
        &mut self,
        eval_env: Option<&mut Box<dyn Env>>,
        act: &mut dyn FnMut(&[f32]) -> Vec<f32>,
        episodes: usize,
        seed: u64,
        interactions: usize,
    ) -> Result<(), AlgoError> {
        let Some(eval) = eval_env else {
            return Ok(());
        };
        let round_seed = seed.wrapping_add(10_000_000 + self.eval_round);
        self.eval_round += 1;
        let done = crate::runner::eval_episodes(eval.as_mut(), act, episodes, round_seed)?;
        if let Some(f) = self.eval_csv.as_mut() {
            for (k, (ret, len)) in done.iter().enumerate() {
                writeln!(f, "{seed},{interactions},{k},{ret},{len}")
                    .map_err(|e| io_err(self.run_dir, e))?;
            }
        }
        let mean = done.iter().map(|e| e.0).sum::<f64>() / done.len().max(1) as f64;
        self.evaluations.push((interactions, mean));
        self.flush()
    }

    fn flush(&mut self) -> Result<(), AlgoError> {
        for f in [self.metrics.as_mut(), self.eval_csv.as_mut()]
            .into_iter()
            .flatten()
        {
            f.flush().map_err(|e| io_err(self.run_dir, e))?;
        }
        Ok(())
    }

    /// Sends a [`Progress`] report after iteration `it` of `iterations` (worker 0 only).
    pub(crate) fn report_progress(
        &self,
        it: usize,
        iterations: usize,
        interactions: usize,
        total: usize,
        evaluated: bool,
    ) {
        if !self.lead {
            return;
        }
        let wall = self.wall();
        let done = (it + 1 - self.first) as f64;
        (self.progress)(&Progress {
            interactions,
            total,
            last_eval: self.evaluations.last().map(|e| e.1),
            wall_seconds: wall,
            eta_seconds: (wall - self.wall_offset) / done * (iterations - it) as f64,
            evaluated,
        });
    }

    /// Writes a checkpoint after iteration `it` when it is due (every `every` iterations, 0 =
    /// never, and always after the last one): the logs are flushed, every worker stages its
    /// state, env snapshot and observation, and worker 0 commits, keeping the last `keep`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn checkpoint_if_due<W: Checkpointed>(
        &mut self,
        worker: &W,
        env: &dyn Env,
        obs: &[f32],
        it: usize,
        iterations: usize,
        every: usize,
        keep: usize,
        interactions: usize,
    ) -> Result<(), AlgoError> {
        let due = every > 0 && it.is_multiple_of(every);
        if !(due || it == iterations) {
            return Ok(());
        }
        self.flush()?;
        let meta = RunMeta {
            iteration: it,
            interactions,
            eval_round: self.eval_round,
            evaluations: self.evaluations.clone(),
            wall_seconds: self.wall(),
            ..self.meta.clone()
        };
        crate::checkpoint::write_collective(worker.group(), self.run_dir, &meta, keep, |dir| {
            worker.save_state(dir)?;
            crate::checkpoint::save_run_state(dir, worker.rank(), env, obs)
        })
    }
}
