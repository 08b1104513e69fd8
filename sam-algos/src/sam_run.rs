//! Running SAM: worker threads, evaluation, run directory.

use crate::checkpoint::RunConfig;
use crate::run_loop::{RunLog, RunWorker};
use crate::{AlgoError, AllReduce, SamConfig, SamNetworks, SamWorker};
use burn::tensor::backend::AutodiffBackend;
use sam_core::{Env, EnvError};
use sam_data::{Demonstrations, Transition};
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

/// What [`train_sam`] produced.
pub type SamReport = RunReport;

/// What a training run ([`train_sam`], [`crate::train_gail`], their `resume_*`) produced.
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

/// Trains SAM with `cfg.workers` worker threads (`demos` may be `None` only with
/// `reward_source = Environment`). `make_env(rank)` builds each worker's env (all
/// on the calling thread, before training); worker 0 also evaluates on `make_env(usize::MAX)`. Writes into `run_dir`: `config.json`,
/// `metrics.csv` (one row per iteration), `eval.csv` (`seed,interactions,episode,return,length`),
/// `actor.{mpk,json}` and `obs_norm.json` (the final noise-free actor and its observation
/// statistics), `actor_best.{mpk,json}` and `obs_norm_best.json` (the actor of the best mean
/// evaluation; load either with [`crate::TrainedPolicy`]). `progress` receives a [`Progress`] from worker 0 after every iteration.
///
/// # Errors
/// [`AlgoError`] for bad configs, mismatched demonstrations, env or file failures.
pub fn train_sam<B, F>(
    make_env: F,
    demos: Option<&Demonstrations>,
    cfg: SamConfig,
    run_dir: &Path,
    device: &B::Device,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<SamReport, AlgoError>
where
    B: AutodiffBackend,
    F: Fn(usize) -> Result<Box<dyn Env>, AlgoError>,
{
    let run = crate::checkpoint::open_new(&make_env, demos, cfg, run_dir)?;
    launch::<B, F>(make_env, &run, run_dir, device, progress)
}

/// Continues a SAM run from the newest complete checkpoint in `run_dir/checkpoints`: networks,
/// target networks, Adam states, normalisers, Pop-Art statistics, noise and generator states,
/// replay memories, envs and counters are restored, `metrics.csv` and `eval.csv` are cut back to
/// the checkpoint, and training goes on to the configured budget. With the replay memories in
/// the checkpoint (the default) the result is bit-identical to an uninterrupted run.
///
/// `interactions`, if given, replaces the budget (to extend a finished run); every other field
/// comes from the checkpoint. `make_env` and `demos` must be the ones the run was started with.
///
/// # Errors
/// [`AlgoError::Checkpoint`] when there is no complete checkpoint, when it is damaged (a file
/// fails its checksum), or when the env, the demonstrations or the worker count do not match.
pub fn resume_sam<B, F>(
    make_env: F,
    demos: Option<&Demonstrations>,
    run_dir: &Path,
    interactions: Option<usize>,
    device: &B::Device,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<SamReport, AlgoError>
where
    B: AutodiffBackend,
    F: Fn(usize) -> Result<Box<dyn Env>, AlgoError>,
{
    let run = crate::checkpoint::open_latest(&make_env, demos, run_dir, interactions)?;
    launch::<B, F>(make_env, &run, run_dir, device, progress)
}

type Run = crate::checkpoint::Opened<SamConfig>;

fn launch<B, F>(
    make_env: F,
    run: &Run,
    run_dir: &Path,
    device: &B::Device,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<SamReport, AlgoError>
where
    B: AutodiffBackend,
    F: Fn(usize) -> Result<Box<dyn Env>, AlgoError>,
{
    let (cfg, space, obs_dim) = (&run.cfg, &run.space, run.meta.obs_dim);
    crate::runner::run_workers(cfg.workers, make_env, |group, mut env, eval_env| {
        // Each worker builds its own replica from the same seed: identical values, but separate
        // autodiff leaves (shared leaves would join the workers' autodiff graphs across threads).
        let nets = SamNetworks::<B>::new(obs_dim, space, cfg, device);
        let mut worker = SamWorker::<B, _>::new(
            nets,
            obs_dim,
            space,
            run.expert.as_ref(),
            cfg.clone(),
            group,
            device,
        )?;
        run_worker(&mut worker, env.as_mut(), eval_env, run, run_dir, progress)
    })
}

fn reset_env(env: &mut dyn Env, seed: Option<u64>) -> Result<Vec<f32>, AlgoError> {
    Ok(env.reset(seed)?)
}

fn run_worker<B: AutodiffBackend, G: AllReduce>(
    worker: &mut SamWorker<B, G>,
    env: &mut dyn Env,
    mut eval_env: Option<Box<dyn Env>>,
    run: &Run,
    run_dir: &Path,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<Option<SamReport>, AlgoError> {
    let cfg = &run.cfg;
    let iterations = cfg.iterations();
    let (mut log, restored) = RunLog::open(
        worker,
        env,
        run_dir,
        run,
        progress,
        "iteration,interactions,wall_seconds,critic_loss,actor_loss,disc_loss,grad_penalty,d_expert,d_policy,q_mean,reward_mean,param_noise_std,updates_per_second,env_steps_per_second",
    )?;
    let mut obs = match restored {
        Some(obs) => obs,
        None => {
            worker.behavioural_cloning(cfg.bc_epochs)?;
            let obs = reset_env(env, Some(worker.worker_seed()))?;
            worker.reset_noise();
            obs
        }
    };
    let total = iterations * cfg.workers * cfg.rollout_steps;
    for it in log.first_iteration()..=iterations {
        let mut new_obs = Vec::with_capacity(cfg.rollout_steps * obs.len());
        for _ in 0..cfg.rollout_steps {
            let action = worker.act_explore(&obs);
            let step = match env.step(&action) {
                Ok(s) => s,
                Err(EnvError::Unstable { .. }) => {
                    // A diverged simulation ends the episode; nothing of it is stored.
                    obs = reset_env(env, None)?;
                    worker.reset_noise();
                    continue;
                }
                Err(e) => return Err(e.into()),
            };
            worker.observe(Transition {
                obs: &obs,
                action: &action,
                reward: step.reward as f32,
                next_obs: &step.obs,
                terminated: step.terminated,
                truncated: step.truncated,
            })?;
            new_obs.extend_from_slice(&obs);
            obs = if step.done() {
                worker.reset_noise();
                reset_env(env, None)?
            } else {
                step.obs
            };
        }
        worker.update_obs_stats(&new_obs);
        let t_train = Instant::now();
        for _ in 0..cfg.train_steps {
            worker.train_step()?;
        }
        let train_secs = t_train.elapsed().as_secs_f64();
        let interactions = it * cfg.workers * cfg.rollout_steps;
        let s = worker.stats();
        let wall = log.wall();
        let ups = (cfg.train_steps * (cfg.g_steps + cfg.d_steps)) as f64 / train_secs.max(1e-9);
        log.metrics_row(format_args!(
            "{it},{interactions},{wall:.3},{},{},{},{},{},{},{},{},{},{ups:.1},{:.1}",
            s.critic_loss,
            s.actor_loss,
            s.disc.loss,
            s.disc.penalty,
            s.disc.d_expert,
            s.disc.d_policy,
            s.q_mean,
            s.reward_mean,
            s.param_noise_std,
            interactions as f64 / wall
        ))?;
        log.end_iteration(worker, eval_env.as_mut(), env, &obs, it, interactions)?;
    }
    if !log.lead() {
        return Ok(None);
    }
    worker.save_policy(run_dir, "")?;
    Ok(Some(SamReport {
        seconds: log.wall(),
        evaluations: log.evaluations,
        interactions: total,
        run_dir: run_dir.to_path_buf(),
    }))
}
