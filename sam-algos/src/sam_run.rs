//! Running SAM: worker threads, evaluation, run directory.

use crate::files::{create_csv, io_err, write_atomic};
use crate::{AlgoError, AllReduce, SamConfig, SamNetworks, SamWorker};
use burn::tensor::backend::AutodiffBackend;
use sam_core::{Env, EnvError};
use sam_data::{Demonstrations, Transition};
use std::io::Write;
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
#[derive(Debug, Clone, PartialEq)]
pub struct SamReport {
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
/// statistics). `progress` receives a [`Progress`] from worker 0 after every iteration.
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
    cfg.validate()?;
    let probe = make_env(0)?;
    let expert = match demos {
        Some(d) => {
            d.check_env(probe.as_ref())?;
            Some(d.first(cfg.demos)?)
        }
        None => None,
    };
    let obs_dim = probe.observation_space().dim();
    let env_id = probe.spec().id.clone();
    let space = probe.action_space().clone();
    drop(probe);
    std::fs::create_dir_all(run_dir).map_err(|e| io_err(run_dir, e))?;
    let cfg_json = serde_json::to_string_pretty(&cfg).map_err(|e| io_err(run_dir, e))?;
    write_atomic(&run_dir.join("config.json"), cfg_json.as_bytes())?;
    let algorithm = match cfg.reward_source {
        crate::RewardSource::Discriminator => "sam",
        crate::RewardSource::Environment => "ddpg",
    };
    crate::RunInfo::new(
        algorithm,
        &env_id,
        cfg.seed,
        cfg.workers,
        cfg.interactions,
        expert.as_ref(),
    )?
    .save(run_dir)?;
    let per_iter = cfg.workers * cfg.rollout_steps;
    let iterations = cfg.interactions.div_ceil(per_iter);
    let report = crate::runner::run_workers(cfg.workers, make_env, |group, mut env, eval_env| {
        // Each worker builds its own replica from the same seed: identical values, but separate
        // autodiff leaves (shared leaves would join the workers' autodiff graphs across threads).
        let nets = SamNetworks::<B>::new(obs_dim, &space, &cfg, device);
        let mut worker = SamWorker::<B, _>::new(
            nets,
            obs_dim,
            &space,
            expert.as_ref(),
            cfg.clone(),
            group,
            device,
        )?;
        run_worker(
            &mut worker,
            env.as_mut(),
            eval_env,
            &cfg,
            iterations,
            run_dir,
            progress,
        )
    })?;
    Ok(report)
}

fn reset_env(env: &mut dyn Env, seed: Option<u64>) -> Result<Vec<f32>, AlgoError> {
    Ok(env.reset(seed)?)
}

#[allow(clippy::too_many_arguments)]
fn run_worker<B: AutodiffBackend, G: AllReduce>(
    worker: &mut SamWorker<B, G>,
    env: &mut dyn Env,
    mut eval_env: Option<Box<dyn Env>>,
    cfg: &SamConfig,
    iterations: usize,
    run_dir: &Path,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<Option<SamReport>, AlgoError> {
    let rank = worker.rank();
    let lead = rank == 0;
    let open = |name: &str, header: &str| create_csv(run_dir, name, header);
    let (mut metrics, mut eval_csv) = if lead {
        (
            Some(open(
                "metrics.csv",
                "iteration,interactions,wall_seconds,critic_loss,actor_loss,disc_loss,grad_penalty,d_expert,d_policy,q_mean,reward_mean,param_noise_std,updates_per_second,env_steps_per_second",
            )?),
            Some(open("eval.csv", "seed,interactions,episode,return,length")?),
        )
    } else {
        (None, None)
    };
    let start = Instant::now();
    worker.behavioural_cloning(cfg.bc_epochs)?;
    let mut obs = reset_env(env, Some(worker.worker_seed()))?;
    worker.reset_noise();
    let mut report = SamReport {
        evaluations: Vec::new(),
        interactions: 0,
        seconds: 0.0,
        run_dir: run_dir.to_path_buf(),
    };
    let mut eval_round = 0u64;
    for it in 1..=iterations {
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
        let mut evaluated = false;
        if let (Some(m), true) = (metrics.as_mut(), lead) {
            let s = worker.stats();
            let wall = start.elapsed().as_secs_f64();
            let ups = (cfg.train_steps * (cfg.g_steps + cfg.d_steps)) as f64 / train_secs.max(1e-9);
            writeln!(
                m,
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
            )
            .map_err(|e| io_err(run_dir, e))?;
        }
        if lead && (it.is_multiple_of(cfg.eval_every) || it == iterations) {
            let eval = eval_env.as_mut().expect("worker 0 has an eval env");
            let seed = cfg.seed.wrapping_add(10_000_000 + eval_round);
            let episodes = crate::runner::eval_episodes(
                eval.as_mut(),
                &mut |o| worker.act_eval(o),
                cfg.eval_episodes,
                seed,
            )?;
            let mut rets = Vec::with_capacity(episodes.len());
            for (k, (ret, len)) in episodes.into_iter().enumerate() {
                if let Some(f) = eval_csv.as_mut() {
                    writeln!(f, "{},{interactions},{k},{ret},{len}", cfg.seed)
                        .map_err(|e| io_err(run_dir, e))?;
                }
                rets.push(ret);
            }
            eval_round += 1;
            let mean = rets.iter().sum::<f64>() / rets.len() as f64;
            report.evaluations.push((interactions, mean));
            if let Some(f) = eval_csv.as_mut() {
                f.flush().map_err(|e| io_err(run_dir, e))?;
            }
            if let Some(m) = metrics.as_mut() {
                m.flush().map_err(|e| io_err(run_dir, e))?;
            }
            evaluated = true;
        }
        if lead {
            let wall = start.elapsed().as_secs_f64();
            progress(&Progress {
                interactions,
                total: iterations * cfg.workers * cfg.rollout_steps,
                last_eval: report.evaluations.last().map(|e| e.1),
                wall_seconds: wall,
                eta_seconds: wall / it as f64 * (iterations - it) as f64,
                evaluated,
            });
        }
    }
    if !lead {
        return Ok(None);
    }
    let (actor, norm) = worker.policy();
    let spec = crate::ActorSpec {
        obs_dim: norm.stats.dim(),
        action_low: actor
            .mid
            .iter()
            .zip(&actor.half_range)
            .map(|(m, h)| m - h)
            .collect(),
        action_high: actor
            .mid
            .iter()
            .zip(&actor.half_range)
            .map(|(m, h)| m + h)
            .collect(),
        hidden: cfg.actor_hidden.clone(),
        activation: crate::Activation::LeakyRelu(cfg.leaky_slope),
        layer_norm: cfg.layer_norm,
    };
    crate::save_actor(actor, &run_dir.join("actor"), &spec)?;
    let norm_json = serde_json::to_string(norm).map_err(|e| io_err(run_dir, e))?;
    write_atomic(&run_dir.join("obs_norm.json"), norm_json.as_bytes())?;
    report.interactions = iterations * cfg.workers * cfg.rollout_steps;
    report.seconds = start.elapsed().as_secs_f64();
    Ok(Some(report))
}
