//! The bookkeeping every training loop shares (SAM and GAIL): logs opened new or resumed, the
//! clock, evaluations into `eval.csv`, progress reports and collective checkpoints.
//!
//! The loops themselves stay in `sam_run` and `gail_run` and read like their algorithms; this
//! module holds what is the same in both.

use super::checkpoint::Schedule;
use crate::AlgoError;
use crate::files::CsvLog;
use crate::parallel::AllReduce;
use crate::run::checkpoint::{FileEntry, ONLINE_EVAL_CSV, Opened, RunConfig, RunMeta};
use sam_core::Env;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// A progress report from worker 0, sent after every iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Interactions of all workers so far.
    pub interactions: usize,
    /// Interactions the run will make.
    pub total: usize,
    /// Mean return of the latest evaluation, if any.
    pub last_eval: Option<f64>,
    /// Seconds since the start.
    pub wall_seconds: f64,
    /// Estimated seconds to the end.
    pub eta_seconds: f64,
    /// Whether an evaluation just finished (plain-text logs print only these).
    pub evaluated: bool,
}

impl std::fmt::Display for Progress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "interactions {:>8}/{}  eval return ",
            self.interactions, self.total
        )?;
        match self.last_eval {
            Some(r) => write!(f, "{r:9.2}")?,
            None => write!(f, "{:>9}", "-")?,
        }
        write!(
            f,
            "  wall {:7.1}s  eta {:7.1}s",
            self.wall_seconds, self.eta_seconds
        )
    }
}

/// What a training run ([`crate::train_sam`], [`crate::train_gail`], their `resume_*`) produced.
#[derive(Debug, Clone, PartialEq)]
pub struct RunReport {
    /// `(interactions, mean eval return)` per evaluation.
    pub evaluations: Vec<(usize, f64)>,
    /// Interactions of all workers at the end.
    pub interactions: usize,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// The run directory.
    pub run_dir: PathBuf,
}

impl RunReport {
    /// What a process other than rank 0 of an MPI run reports: it neither evaluates nor times.
    #[cfg(feature = "mpi")]
    pub(crate) fn of_other_rank(interactions: usize, run_dir: &Path) -> Self {
        Self {
            evaluations: Vec::new(),
            interactions,
            seconds: 0.0,
            run_dir: run_dir.to_path_buf(),
        }
    }
}

/// A worker a run loop drives: its whole training state can be written into and read back from
/// a checkpoint, and it acts without noise for evaluations.
pub(crate) trait RunWorker {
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
    /// The noise-free action evaluations use.
    fn act_eval(&self, obs: &[f32]) -> Vec<f32>;
    /// Whether a second policy (SAM's online actor beside its evaluated average) is evaluated
    /// too, on the same episodes, into `eval_online.csv`.
    fn evaluates_online(&self) -> bool {
        false
    }
    /// That second policy's noise-free action (only called when
    /// [`RunWorker::evaluates_online`]).
    fn act_online(&self, obs: &[f32]) -> Vec<f32> {
        self.act_eval(obs)
    }
    /// Writes the evaluated policy and its observation normaliser into `run_dir`, the file
    /// names ending in `suffix` (`""` for the final policy, `"_best"` for the best one).
    fn save_policy(&self, run_dir: &Path, suffix: &str) -> Result<(), AlgoError>;
}

/// What a loop logs, when it evaluates and checkpoints, and what its progress counts to.
#[derive(Debug, Clone, Copy)]
struct RunPlan {
    /// The `metrics.csv` header (one column per value the loop writes).
    metrics_header: &'static str,
    /// Iterations of the whole run.
    iterations: usize,
    /// Interactions of the whole run (for progress).
    total: usize,
    /// The run's seed (eval seeds are `seed + 10_000_000 + round`; the `eval.csv` seed column).
    seed: u64,
    /// Evaluations and checkpoints.
    schedule: Schedule,
}

/// One worker's side of a run: its logs (worker 0 only), clock, evaluations and checkpoints.
pub(crate) struct RunLog<'a, C> {
    run_dir: &'a Path,
    lead: bool,
    /// `metrics.csv`, open on worker 0 only.
    pub metrics: Option<CsvLog>,
    eval_csv: Option<CsvLog>,
    /// `eval_online.csv` (worker 0, when the worker evaluates a second policy).
    online_csv: Option<CsvLog>,
    /// TensorBoard events (worker 0, when the config asks for them).
    tb: Option<crate::run::tensorboard::TbLog>,
    start: Instant,
    /// When this process last wrote a checkpoint (or started).
    last_checkpoint: Instant,
    wall_offset: f64,
    eval_round: u64,
    /// `(interactions, mean return)` of every evaluation so far (resumed ones included).
    pub evaluations: Vec<(usize, f64)>,
    best: f64,
    first: usize,
    interactions: usize,
    meta: &'a RunMeta<C>,
    progress: &'a (dyn Fn(&Progress) + Sync),
    plan: RunPlan,
}

impl<'a, C: RunConfig> RunLog<'a, C> {
    /// Opens the logs of `run` (new, or appended to when resuming), `metrics.csv` with the
    /// columns `metrics_header`. When resuming, also restores the worker's state and (when
    /// given) its env from the checkpoint and returns the observation to go on from (empty
    /// without an env: a worker that owns its envs restores them itself); a fresh run returns
    /// `None` and the caller starts its episodes.
    pub(crate) fn open<W: RunWorker>(
        worker: &mut W,
        env: Option<&mut dyn Env>,
        run_dir: &'a Path,
        run: &'a Opened<C>,
        progress: &'a (dyn Fn(&Progress) + Sync),
        metrics_header: &'static str,
    ) -> Result<(Self, Option<Vec<f32>>), AlgoError> {
        let (meta, resume) = (&run.meta, run.resume.as_ref());
        let iterations = run.cfg.iterations();
        let plan = RunPlan {
            metrics_header,
            iterations,
            total: iterations * run.cfg.interactions_per_iteration(),
            seed: run.cfg.seed(),
            schedule: run.cfg.schedule(),
        };
        let lead = worker.rank() == 0;
        let (metrics, eval_csv) =
            crate::files::open_logs(run_dir, lead, resume.is_some(), plan.metrics_header)?;
        let online_csv = if lead && worker.evaluates_online() {
            Some(crate::files::open_eval_log(
                run_dir,
                ONLINE_EVAL_CSV,
                resume.is_some(),
            )?)
        } else {
            None
        };
        let tb = if lead && plan.schedule.tensorboard {
            use crate::run::tensorboard::TbLog;
            let (header, step) = (plan.metrics_header, "interactions");
            Some(match resume {
                Some(_) => TbLog::rebuild(run_dir, header, step)?,
                None => TbLog::create(run_dir, header, step)?,
            })
        } else {
            None
        };
        let mut log = Self {
            run_dir,
            lead,
            metrics,
            eval_csv,
            online_csv,
            tb,
            start: Instant::now(),
            last_checkpoint: Instant::now(),
            wall_offset: 0.0,
            eval_round: 0,
            evaluations: Vec::new(),
            best: f64::NEG_INFINITY,
            first: 1,
            interactions: 0,
            meta,
            progress,
            plan,
        };
        let obs = match resume {
            None => None,
            Some(r) => {
                worker.load_state(&r.dir, &r.meta.files)?;
                // A worker that owns its envs restored them in `load_state`.
                let obs = match env {
                    Some(env) => crate::run::checkpoint::load_run_state(
                        &r.dir,
                        worker.rank(),
                        &r.meta.files,
                        env,
                    )?,
                    None => Vec::new(),
                };
                log.evaluations = r.meta.evaluations.clone();
                log.best = log
                    .evaluations
                    .iter()
                    .map(|e| e.1)
                    .fold(f64::NEG_INFINITY, f64::max);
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
        let Some(m) = self.metrics.as_mut() else {
            return Ok(());
        };
        let line = row.to_string();
        m.row(format_args!("{line}"))?;
        match self.tb.as_mut() {
            Some(tb) => tb.metrics_row(&line),
            None => Ok(()),
        }
    }

    /// Runs the schedule's evaluation episodes of the worker's noise-free actor on `eval_env`
    /// (worker 0; a no-op without an eval env), seeded `seed + 10_000_000 + round`, writes one
    /// `eval.csv` row per episode, flushes the logs and records the mean; a mean above every
    /// earlier one saves the policy as the run's best (`*_best.*`).
    pub(crate) fn evaluate<W: RunWorker>(
        &mut self,
        worker: &W,
        eval_env: Option<&mut Box<dyn Env>>,
        interactions: usize,
    ) -> Result<(), AlgoError> {
        let Some(eval) = eval_env else {
            return Ok(());
        };
        let seed = self.plan.seed;
        let round_seed = seed.wrapping_add(10_000_000 + self.eval_round);
        self.eval_round += 1;
        let done = crate::run::eval_episodes(
            eval.as_mut(),
            &mut |o| worker.act_eval(o),
            self.plan.schedule.eval_episodes,
            round_seed,
        )?;
        if let Some(f) = self.eval_csv.as_mut() {
            eval_rows(f, seed, interactions, &done)?;
        }
        // The second policy on the same episodes (the same env seed): a paired comparison.
        if let Some(f) = self.online_csv.as_mut() {
            let online = crate::run::eval_episodes(
                eval.as_mut(),
                &mut |o| worker.act_online(o),
                self.plan.schedule.eval_episodes,
                round_seed,
            )?;
            eval_rows(f, seed, interactions, &online)?;
        }
        let mean = done.iter().map(|e| e.0).sum::<f64>() / done.len().max(1) as f64;
        if let Some(tb) = self.tb.as_mut() {
            let episodes: Vec<(f64, f64)> = done.iter().map(|e| (e.0, e.1 as f64)).collect();
            tb.evaluation(interactions, &episodes)?;
        }
        self.evaluations.push((interactions, mean));
        if mean > self.best {
            self.best = mean;
            worker.save_policy(self.run_dir, "_best")?;
        }
        self.flush()
    }

    /// Ends iteration `it`: evaluates when due (worker 0), reports progress, and writes a
    /// checkpoint when due.
    pub(crate) fn end_iteration<W: RunWorker>(
        &mut self,
        worker: &W,
        eval_env: Option<&mut Box<dyn Env>>,
        env_obs: Option<(&dyn Env, &[f32])>,
        it: usize,
        interactions: usize,
    ) -> Result<(), AlgoError> {
        let s = self.plan;
        let evaluated =
            self.lead && (it.is_multiple_of(s.schedule.eval_every) || it == s.iterations);
        if evaluated {
            self.evaluate(worker, eval_env, interactions)?;
        }
        self.report_progress(it, interactions, evaluated);
        self.checkpoint_if_due(worker, env_obs, it, interactions)
    }

    /// Whether `checkpoint_minutes` have passed since the last checkpoint, on worker 0's clock:
    /// members' clocks differ, and a checkpoint is collective, so worker 0 decides and every
    /// member learns its answer (one small exchange per iteration, only in groups of several
    /// and when timed checkpoints are on).
    fn time_for_checkpoint<G: AllReduce + ?Sized>(&self, group: &G) -> bool {
        let minutes = self.plan.schedule.checkpoint_minutes;
        if minutes <= 0.0 {
            return false;
        }
        let mine = self.last_checkpoint.elapsed().as_secs_f64() >= minutes * 60.0;
        if group.size() == 1 {
            return mine;
        }
        let mut flag = [if mine { 1.0 } else { 0.0 }];
        group.broadcast(&mut flag);
        flag[0] > 0.5
    }

    fn flush(&mut self) -> Result<(), AlgoError> {
        for f in [
            self.metrics.as_mut(),
            self.eval_csv.as_mut(),
            self.online_csv.as_mut(),
        ]
        .into_iter()
        .flatten()
        {
            f.flush()?;
        }
        if let Some(tb) = self.tb.as_mut() {
            tb.flush()?;
        }
        Ok(())
    }

    /// Sends a [`Progress`] report after iteration `it` (worker 0 only).
    fn report_progress(&self, it: usize, interactions: usize, evaluated: bool) {
        if !self.lead {
            return;
        }
        let wall = self.wall();
        let done = (it + 1 - self.first) as f64;
        (self.progress)(&Progress {
            interactions,
            total: self.plan.total,
            last_eval: self.evaluations.last().map(|e| e.1),
            wall_seconds: wall,
            eta_seconds: (wall - self.wall_offset) / done * (self.plan.iterations - it) as f64,
            evaluated,
        });
    }

    /// Writes a checkpoint after iteration `it` when it is due (every `checkpoint_every`
    /// iterations, 0 = never; when `checkpoint_minutes` of wall time have passed since the last
    /// one, as worker 0's clock says for the whole group; and always after the last iteration):
    /// the logs are flushed, every worker stages its state (and, when given, its env snapshot
    /// and observation), and worker 0 commits, keeping the last `keep_checkpoints`.
    fn checkpoint_if_due<W: RunWorker>(
        &mut self,
        worker: &W,
        env_obs: Option<(&dyn Env, &[f32])>,
        it: usize,
        interactions: usize,
    ) -> Result<(), AlgoError> {
        let (every, keep) = (
            self.plan.schedule.checkpoint_every,
            self.plan.schedule.keep_checkpoints,
        );
        let due = every > 0 && it.is_multiple_of(every);
        let timed = self.time_for_checkpoint(worker.group());
        if !(due || timed || it == self.plan.iterations) {
            return Ok(());
        }
        self.last_checkpoint = Instant::now();
        self.flush()?;
        let meta = RunMeta {
            iteration: it,
            interactions,
            eval_round: self.eval_round,
            evaluations: self.evaluations.clone(),
            wall_seconds: self.wall(),
            ..self.meta.clone()
        };
        crate::run::checkpoint::write_collective(worker.group(), self.run_dir, &meta, keep, |dir| {
            worker.save_state(dir)?;
            match env_obs {
                Some((env, obs)) => {
                    crate::run::checkpoint::save_run_state(dir, worker.rank(), env, obs)
                }
                None => Ok(()),
            }
        })
    }
}

/// One `eval.csv`-style row per episode `(return, length)` of an evaluation round.
fn eval_rows(
    f: &mut CsvLog,
    seed: u64,
    interactions: usize,
    episodes: &[(f64, usize)],
) -> Result<(), AlgoError> {
    for (k, (ret, len)) in episodes.iter().enumerate() {
        f.row(format_args!("{seed},{interactions},{k},{ret},{len}"))?;
    }
    Ok(())
}
