//! Running SAM: worker threads, evaluation, run directory.

use crate::checkpoint::{CheckpointDir, FileEntry};
use crate::files::{create_csv, io_err, write_atomic};
use crate::{AlgoError, AllReduce, SamConfig, SamNetworks, SamWorker};
use burn::tensor::backend::AutodiffBackend;
use sam_core::{Env, EnvError, EnvSnapshot};
use sam_data::{Demonstrations, Transition};
use serde::{Deserialize, Serialize};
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
    let meta = SamMeta::fresh(&env_id, obs_dim, space.dim(), &cfg, expert.as_ref());
    launch::<B, F>(
        make_env,
        expert.as_ref(),
        cfg,
        &space,
        obs_dim,
        run_dir,
        device,
        progress,
        meta,
        None,
    )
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
    let ckpts = CheckpointDir::new(run_dir);
    let (_, dir) = ckpts.latest()?.ok_or_else(|| AlgoError::Checkpoint {
        path: run_dir.join("checkpoints").display().to_string(),
        detail: "no complete checkpoint to resume from (the run wrote none yet)".into(),
    })?;
    let meta_path = dir.join("meta.json");
    let text = std::fs::read_to_string(&meta_path).map_err(|e| io_err(&meta_path, e))?;
    let meta: SamMeta = serde_json::from_str(&text).map_err(|e| AlgoError::Checkpoint {
        path: meta_path.display().to_string(),
        detail: format!("unreadable ({e}); resume from an older checkpoint (delete this one)"),
    })?;
    let bad = |detail: String| AlgoError::Checkpoint {
        path: dir.display().to_string(),
        detail,
    };
    if meta.format != crate::checkpoint::FORMAT {
        return Err(bad(format!(
            "checkpoint format {} but this version reads format {}",
            meta.format,
            crate::checkpoint::FORMAT
        )));
    }
    let mut cfg = meta.config.clone();
    if let Some(n) = interactions {
        cfg.interactions = n;
    }
    cfg.validate()?;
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
            Some(d.first(cfg.demos)?)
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
    if meta.iteration > cfg.interactions.div_ceil(cfg.workers * cfg.rollout_steps) {
        return Err(bad(format!(
            "the checkpoint is at {} interactions, beyond the budget of {}",
            meta.interactions, cfg.interactions
        )));
    }
    // Rows written after the checkpoint are made again.
    let (it, n) = (meta.iteration, meta.interactions);
    crate::checkpoint::truncate_csv(&run_dir.join("metrics.csv"), |f| {
        f.first()
            .and_then(|v| v.parse::<usize>().ok())
            .is_some_and(|v| v <= it)
    })?;
    crate::checkpoint::truncate_csv(&run_dir.join("eval.csv"), |f| {
        f.get(1)
            .and_then(|v| v.parse::<usize>().ok())
            .is_some_and(|v| v <= n)
    })?;
    let resume = Resume {
        dir,
        meta: meta.clone(),
    };
    let mut meta = meta;
    meta.config = cfg.clone();
    launch::<B, F>(
        make_env,
        expert.as_ref(),
        cfg,
        &space,
        resume.meta.obs_dim,
        run_dir,
        device,
        progress,
        meta,
        Some(&resume),
    )
}

/// A checkpoint's description (`meta.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct SamMeta {
    format: u32,
    algorithm: String,
    env: String,
    obs_dim: usize,
    act_dim: usize,
    iteration: usize,
    interactions: usize,
    eval_round: u64,
    evaluations: Vec<(usize, f64)>,
    wall_seconds: f64,
    expert_fingerprint: u64,
    config: SamConfig,
    files: Vec<FileEntry>,
}

impl SamMeta {
    fn fresh(
        env: &str,
        obs_dim: usize,
        act_dim: usize,
        cfg: &SamConfig,
        expert: Option<&Demonstrations>,
    ) -> Self {
        Self {
            format: crate::checkpoint::FORMAT,
            algorithm: "sam".into(),
            env: env.to_string(),
            obs_dim,
            act_dim,
            iteration: 0,
            interactions: 0,
            eval_round: 0,
            evaluations: Vec::new(),
            wall_seconds: 0.0,
            expert_fingerprint: expert_fingerprint(expert),
            config: cfg.clone(),
            files: Vec::new(),
        }
    }
}

/// Where a resumed run starts.
struct Resume {
    dir: PathBuf,
    meta: SamMeta,
}

/// A worker's env and current observation in a checkpoint.
#[derive(Serialize, Deserialize)]
struct RunState {
    obs: Vec<f32>,
    env: EnvSnapshot,
}

fn expert_fingerprint(d: Option<&Demonstrations>) -> u64 {
    match d {
        None => 0,
        Some(d) => {
            let (o, a) = d.flat_obs_actions();
            let bytes: Vec<u8> = o.iter().chain(&a).flat_map(|x| x.to_le_bytes()).collect();
            crate::checkpoint::fnv1a(&bytes)
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn launch<B, F>(
    make_env: F,
    expert: Option<&Demonstrations>,
    cfg: SamConfig,
    space: &sam_core::BoxSpace,
    obs_dim: usize,
    run_dir: &Path,
    device: &B::Device,
    progress: &(dyn Fn(&Progress) + Sync),
    meta: SamMeta,
    resume: Option<&Resume>,
) -> Result<SamReport, AlgoError>
where
    B: AutodiffBackend,
    F: Fn(usize) -> Result<Box<dyn Env>, AlgoError>,
{
    let per_iter = cfg.workers * cfg.rollout_steps;
    let iterations = cfg.interactions.div_ceil(per_iter);
    crate::runner::run_workers(cfg.workers, make_env, |group, mut env, eval_env| {
        // Each worker builds its own replica from the same seed: identical values, but separate
        // autodiff leaves (shared leaves would join the workers' autodiff graphs across threads).
        let nets = SamNetworks::<B>::new(obs_dim, space, &cfg, device);
        let mut worker =
            SamWorker::<B, _>::new(nets, obs_dim, space, expert, cfg.clone(), group, device)?;
        run_worker(
            &mut worker,
            env.as_mut(),
            eval_env,
            &cfg,
            iterations,
            run_dir,
            progress,
            &meta,
            resume,
        )
    })
}

/// All workers write their state into the staging directory; worker 0 then lists and
/// checksums every file, writes `meta.json` and renames the directory into place.
#[allow(clippy::too_many_arguments)]
fn write_checkpoint<B: AutodiffBackend, G: AllReduce>(
    worker: &SamWorker<B, G>,
    env: &dyn Env,
    obs: &[f32],
    cfg: &SamConfig,
    run_dir: &Path,
    meta: &SamMeta,
) -> Result<(), AlgoError> {
    let ckpts = CheckpointDir::new(run_dir);
    let it = meta.iteration;
    let rank = worker.rank();
    let written = ckpts.staging(it).and_then(|dir| {
        worker.save_state(&dir, cfg.checkpoint_replay)?;
        let state = RunState {
            obs: obs.to_vec(),
            env: env.snapshot()?,
        };
        crate::checkpoint::write_file(
            &dir,
            &format!("w{rank}-run.msgpack"),
            &crate::checkpoint::to_msgpack(&state)?,
        )?;
        Ok(dir)
    });
    let ok = worker.group_gather(&[f32::from(u8::from(written.is_ok()))]);
    let dir = written?;
    if let Some(k) = ok.iter().position(|v| v[0] == 0.0) {
        return Err(AlgoError::Checkpoint {
            path: dir.display().to_string(),
            detail: format!("worker {k} could not write its part"),
        });
    }
    let committed = if rank == 0 {
        commit_checkpoint(&ckpts, &dir, cfg, meta)
    } else {
        Ok(())
    };
    // Nobody starts the next iteration's collective calls before the commit, and every worker
    // learns whether it succeeded.
    let ok = worker.group_gather(&[f32::from(u8::from(committed.is_ok()))]);
    committed?;
    if ok[0][0] == 0.0 {
        return Err(AlgoError::Checkpoint {
            path: dir.display().to_string(),
            detail: "worker 0 could not commit the checkpoint".into(),
        });
    }
    Ok(())
}

/// Lists and checksums the staged files, writes `meta.json`, renames the directory into place.
fn commit_checkpoint(
    ckpts: &CheckpointDir,
    dir: &Path,
    cfg: &SamConfig,
    meta: &SamMeta,
) -> Result<(), AlgoError> {
    let mut files = Vec::new();
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map_err(|e| io_err(dir, e))?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != "meta.json")
        .collect();
    names.sort();
    for name in names {
        let p = dir.join(&name);
        let bytes = std::fs::read(&p).map_err(|e| io_err(&p, e))?;
        files.push(FileEntry {
            name,
            bytes: bytes.len() as u64,
            fnv1a: crate::checkpoint::fnv1a(&bytes),
        });
    }
    let meta = SamMeta {
        files,
        ..meta.clone()
    };
    let json = serde_json::to_string_pretty(&meta).map_err(|e| io_err(dir, e))?;
    write_atomic(&dir.join("meta.json"), json.as_bytes())?;
    ckpts.commit(dir, meta.iteration, cfg.keep_checkpoints)?;
    Ok(())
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
    meta: &SamMeta,
    resume: Option<&Resume>,
) -> Result<Option<SamReport>, AlgoError> {
    let rank = worker.rank();
    let lead = rank == 0;
    let open = |name: &str, header: &str| match resume {
        None => create_csv(run_dir, name, header),
        Some(_) => {
            let p = run_dir.join(name);
            std::fs::OpenOptions::new()
                .append(true)
                .open(&p)
                .map_err(|e| io_err(&p, e))
        }
    };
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
    let mut report = SamReport {
        evaluations: Vec::new(),
        interactions: 0,
        seconds: 0.0,
        run_dir: run_dir.to_path_buf(),
    };
    let (mut obs, first, mut eval_round, wall_offset) = match resume {
        None => {
            worker.behavioural_cloning(cfg.bc_epochs)?;
            let obs = reset_env(env, Some(worker.worker_seed()))?;
            worker.reset_noise();
            (obs, 1, 0u64, 0.0)
        }
        Some(r) => {
            worker.load_state(&r.dir, &r.meta.files)?;
            let name = format!("w{rank}-run.msgpack");
            let bytes = crate::checkpoint::read_file(&r.dir, &name, &r.meta.files)?;
            let state: RunState = crate::checkpoint::from_msgpack(&bytes, &r.dir.join(&name))?;
            env.restore(&state.env)?;
            report.evaluations = r.meta.evaluations.clone();
            (
                state.obs,
                r.meta.iteration + 1,
                r.meta.eval_round,
                r.meta.wall_seconds,
            )
        }
    };
    for it in first..=iterations {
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
            let wall = wall_offset + start.elapsed().as_secs_f64();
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
        let wall = wall_offset + start.elapsed().as_secs_f64();
        if lead {
            let done = (it + 1 - first) as f64;
            progress(&Progress {
                interactions,
                total: iterations * cfg.workers * cfg.rollout_steps,
                last_eval: report.evaluations.last().map(|e| e.1),
                wall_seconds: wall,
                eta_seconds: (wall - wall_offset) / done * (iterations - it) as f64,
                evaluated,
            });
        }
        let due = cfg.checkpoint_every > 0 && it.is_multiple_of(cfg.checkpoint_every);
        if due || it == iterations {
            for f in [metrics.as_mut(), eval_csv.as_mut()].into_iter().flatten() {
                f.flush().map_err(|e| io_err(run_dir, e))?;
            }
            let m = SamMeta {
                iteration: it,
                interactions,
                eval_round,
                evaluations: report.evaluations.clone(),
                wall_seconds: wall,
                ..meta.clone()
            };
            write_checkpoint(worker, env, &obs, cfg, run_dir, &m)?;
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
    report.seconds = wall_offset + start.elapsed().as_secs_f64();
    Ok(Some(report))
}
