//! Running GAIL: worker threads, rollouts with GAE, evaluation, run directory.

use crate::AlgoError;
use crate::adversarial::RewardLearner;
use crate::gail::{GailConfig, GailParts, GailValue, GailWorker};
use crate::parallel::AllReduce;
use crate::run::Progress;
use crate::run::checkpoint::RunConfig;
use crate::run::{RunLog, RunWorker};
use burn::tensor::backend::AutodiffBackend;
use sam_core::Env;
use sam_data::Demonstrations;
use std::path::Path;

/// What [`train_gail`] produced.
pub type GailReport = crate::RunReport;

/// Trains GAIL (or, with `reward_source = Environment`, plain TRPO/PPO) with `cfg.workers`
/// worker threads. `make_env(rank)` builds each worker's env on the calling thread; worker 0
/// also evaluates the mean action on `make_env(usize::MAX)`. With `bc_epochs > 0` the policy is
/// first cloned from the demonstrations (evaluated once before any interaction, at
/// `interactions = 0`).
///
/// Writes into `run_dir`: `config.json`, `metrics.csv` (one row per generator step),
/// `eval.csv` (`seed,interactions,episode,return,length`), `policy.{mpk,json}` and
/// `obs_norm.json` (final), `policy_best.{mpk,json}` and `obs_norm_best.json` (the best mean
/// evaluation; load either with [`crate::TrainedPolicy`]).
///
/// # Errors
/// [`AlgoError`] for bad configs, mismatched demonstrations, env or file failures;
/// [`AlgoError::RunExists`] when `run_dir` already holds a run (replace it explicitly with
/// [`crate::run::remove_run`]) and [`AlgoError::RunDirInUse`] while another process trains in it.
pub fn train_gail<B, F>(
    make_env: F,
    demos: Option<&Demonstrations>,
    cfg: GailConfig,
    run_dir: &Path,
    device: &B::Device,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<GailReport, AlgoError>
where
    B: AutodiffBackend,
    F: Fn(usize) -> Result<Box<dyn Env>, AlgoError>,
{
    let run = crate::run::checkpoint::open_everywhere(run_dir, || {
        crate::run::checkpoint::open_new(&make_env, demos, cfg, run_dir)
    })?;
    launch::<B, F, _>(&PaperParts, make_env, &run, run_dir, device, progress)
}

/// Continues a GAIL run from the newest intact checkpoint in `run_dir/checkpoints` (written
/// every `checkpoint_every` iterations, every `checkpoint_minutes` and at the end; damaged newer
/// ones are set aside as [`crate::resume_sam`] does): policy, value function, discriminator,
/// their Adam states, normalisers, generator positions, envs and counters are restored,
/// `metrics.csv` and `eval.csv` are cut back to the checkpoint, and training goes on —
/// bit-identically to an uninterrupted run. `interactions`, if given, replaces the budget (to
/// extend a finished run; as [`crate::resume_sam`], bit-identical to a run of the longer
/// budget from the start unless [`GailConfig::depends_on_budget`]). A run that stopped before
/// its first checkpoint starts again from its `config.json`.
///
/// # Errors
/// [`AlgoError::Checkpoint`] when there is neither a complete checkpoint nor a `config.json`,
/// when every checkpoint is damaged, or when the env or the demonstrations do not match the
/// run's;
/// [`AlgoError::RunDirInUse`] while another process trains in `run_dir`.
pub fn resume_gail<B, F>(
    make_env: F,
    demos: Option<&Demonstrations>,
    run_dir: &Path,
    interactions: Option<usize>,
    device: &B::Device,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<GailReport, AlgoError>
where
    B: AutodiffBackend,
    F: Fn(usize) -> Result<Box<dyn Env>, AlgoError>,
{
    let run = crate::run::checkpoint::open_everywhere(run_dir, || {
        crate::run::checkpoint::open_latest(&make_env, demos, run_dir, interactions)
    })?;
    launch::<B, F, _>(&PaperParts, make_env, &run, run_dir, device, progress)
}

/// What a parts function of [`train_gail_with`] builds one worker's pieces from.
pub type GailPartsContext<'a, B> = crate::run::PartsContext<'a, B, GailConfig>;

impl<B: AutodiffBackend> crate::run::PartsContext<'_, B, GailConfig> {
    /// The paper's pieces for this context ([`GailParts::new`]: the Gaussian policy, the value
    /// network and the reward `reward_source` names, from the config's seed).
    pub fn paper_parts(
        &self,
    ) -> GailParts<B, crate::nn::ValueNet<B>, crate::adversarial::StandardReward<B>> {
        GailParts::new(self.cfg, self.obs_dim, self.action_space, self.device)
    }
}

/// [`train_gail`] with a value function and a reward of one's own: `parts` builds each worker's
/// [`GailParts`] (the policy stays the `GaussianPolicy`, whose parameterisation TRPO's
/// Fisher-vector products work on; [`crate::run::PartsContext::paper_parts`] gives the paper's
/// pieces), and the run layer does the rest as for the paper's pieces: run directory and lock,
/// logs, TensorBoard, evaluations, best and final policies, checkpoints with bit-exact resume
/// ([`resume_gail_with`]) and MPI. `parts` is called once per worker and again on resume, and
/// must build the same initial values every time (initialise from `ctx.cfg.seed`; the workers
/// take worker 0's parameters after it). The reward is checkpointed by its
/// [`RewardLearner::save_state`], the value function and its Adam state as burn records.
///
/// # Errors
/// As [`train_gail`], and whatever `parts` returns.
pub fn train_gail_with<B, F, P, V, R>(
    parts: P,
    make_env: F,
    demos: Option<&Demonstrations>,
    cfg: GailConfig,
    run_dir: &Path,
    device: &B::Device,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<GailReport, AlgoError>
where
    B: AutodiffBackend,
    F: Fn(usize) -> Result<Box<dyn Env>, AlgoError>,
    P: Fn(&GailPartsContext<'_, B>) -> Result<GailParts<B, V, R>, AlgoError> + Sync,
    V: GailValue<B>,
    R: RewardLearner<B>,
{
    let run = crate::run::checkpoint::open_everywhere(run_dir, || {
        crate::run::checkpoint::open_new(&make_env, demos, cfg, run_dir)
    })?;
    launch::<B, F, _>(&UserParts(parts), make_env, &run, run_dir, device, progress)
}

/// [`resume_gail`] for a run of [`train_gail_with`]; `parts` must be the function the run was
/// started with.
///
/// # Errors
/// As [`resume_gail`], and whatever `parts` returns.
pub fn resume_gail_with<B, F, P, V, R>(
    parts: P,
    make_env: F,
    demos: Option<&Demonstrations>,
    run_dir: &Path,
    interactions: Option<usize>,
    device: &B::Device,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<GailReport, AlgoError>
where
    B: AutodiffBackend,
    F: Fn(usize) -> Result<Box<dyn Env>, AlgoError>,
    P: Fn(&GailPartsContext<'_, B>) -> Result<GailParts<B, V, R>, AlgoError> + Sync,
    V: GailValue<B>,
    R: RewardLearner<B>,
{
    let run = crate::run::checkpoint::open_everywhere(run_dir, || {
        crate::run::checkpoint::open_latest(&make_env, demos, run_dir, interactions)
    })?;
    launch::<B, F, _>(&UserParts(parts), make_env, &run, run_dir, device, progress)
}

/// How a run builds each worker: the paper's pieces or a user's.
trait StartWorker<B: AutodiffBackend>: Sync {
    fn start<G: AllReduce>(
        &self,
        group: G,
        env: Box<dyn Env>,
        eval_env: Option<Box<dyn Env>>,
        ctx: &Ctx<'_>,
        device: &B::Device,
    ) -> Result<Option<GailReport>, AlgoError>;
}

/// The paper's pieces ([`GailParts::new`]).
struct PaperParts;

impl<B: AutodiffBackend> StartWorker<B> for PaperParts {
    fn start<G: AllReduce>(
        &self,
        group: G,
        env: Box<dyn Env>,
        eval_env: Option<Box<dyn Env>>,
        ctx: &Ctx<'_>,
        device: &B::Device,
    ) -> Result<Option<GailReport>, AlgoError> {
        let run = ctx.run;
        let parts = GailParts::<B, _, _>::new(&run.cfg, run.meta.obs_dim, &run.space, device);
        start_worker(parts, group, env, eval_env, ctx, device)
    }
}

/// A user's parts function.
struct UserParts<P>(P);

impl<B, P, V, R> StartWorker<B> for UserParts<P>
where
    B: AutodiffBackend,
    P: Fn(&GailPartsContext<'_, B>) -> Result<GailParts<B, V, R>, AlgoError> + Sync,
    V: GailValue<B>,
    R: RewardLearner<B>,
{
    fn start<G: AllReduce>(
        &self,
        group: G,
        env: Box<dyn Env>,
        eval_env: Option<Box<dyn Env>>,
        ctx: &Ctx<'_>,
        device: &B::Device,
    ) -> Result<Option<GailReport>, AlgoError> {
        let run = ctx.run;
        let pc = GailPartsContext {
            obs_dim: run.meta.obs_dim,
            action_space: &run.space,
            cfg: &run.cfg,
            device,
        };
        let parts = (self.0)(&pc)?;
        start_worker(parts, group, env, eval_env, ctx, device)
    }
}

type Run = crate::run::checkpoint::Opened<GailConfig>;

fn launch<B, F, S>(
    start: &S,
    make_env: F,
    run: &Run,
    run_dir: &Path,
    device: &B::Device,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<GailReport, AlgoError>
where
    B: AutodiffBackend,
    F: Fn(usize) -> Result<Box<dyn Env>, AlgoError>,
    S: StartWorker<B>,
{
    let cfg = &run.cfg;
    let expert = run.expert.as_ref().map(|d| d.flat_obs_actions());
    let ctx = Ctx {
        run,
        run_dir,
        expert: &expert,
        progress,
    };
    #[cfg(feature = "mpi")]
    if let Some(group) = crate::parallel::mpi::MpiGroup::world() {
        // One GAIL worker per process.
        if cfg.workers != group.size() {
            return Err(AlgoError::Config {
                field: "workers",
                value: format!("{} workers on {} MPI processes", cfg.workers, group.size()),
                expected: "one GAIL worker per MPI process (--workers = the process count)",
            });
        }
        let report =
            crate::run::run_process(group, 1, 1, make_env, |g, mut envs, eval| {
                match envs.pop() {
                    Some(env) => start.start(g, env, eval, &ctx, device),
                    None => Ok(None),
                }
            })?;
        return Ok(
            report.unwrap_or_else(|| crate::RunReport::of_other_rank(cfg.interactions, run_dir))
        );
    }
    crate::run::run_workers(cfg.workers, make_env, |group, env, eval| {
        start.start(group, env, eval, &ctx, device)
    })
}

/// What every worker of a run shares.
struct Ctx<'a> {
    run: &'a Run,
    run_dir: &'a Path,
    expert: &'a Option<(Vec<f32>, Vec<f32>)>,
    progress: &'a (dyn Fn(&Progress) + Sync),
}

/// Builds worker `group.rank()` of `parts` (which take rank 0's parameters) and runs it.
fn start_worker<B, G, V, R>(
    parts: GailParts<B, V, R>,
    group: G,
    mut env: Box<dyn Env>,
    eval_env: Option<Box<dyn Env>>,
    ctx: &Ctx<'_>,
    device: &B::Device,
) -> Result<Option<GailReport>, AlgoError>
where
    B: AutodiffBackend,
    G: AllReduce,
    V: GailValue<B>,
    R: RewardLearner<B>,
{
    let run = ctx.run;
    let mut worker = GailWorker::with_parts(
        parts,
        run.cfg.clone(),
        run.meta.obs_dim,
        &run.space,
        ctx.expert.clone(),
        group,
        device,
    )?;
    if let (true, Some(d)) = (run.cfg.absorbing_states, run.expert.as_ref()) {
        worker.set_discriminator_expert(crate::absorbing::expert_rows(d))?;
    }
    run_worker(
        &mut worker,
        env.as_mut(),
        eval_env,
        run,
        ctx.run_dir,
        ctx.progress,
    )
}

/// The columns of a GAIL run's `metrics.csv` (one row per generator step).
pub const METRICS_HEADER: &str = "iteration,g_step,interactions,wall_seconds,surrogate,kl,\
    step_info,clip_fraction,value_loss,entropy,policy_std,reward_mean,env_reward_mean,disc_loss,\
    grad_penalty,d_expert,d_policy,acc_expert,acc_policy,env_steps_per_second";

fn run_worker<B, G, V, R>(
    worker: &mut GailWorker<B, G, V, R>,
    env: &mut dyn Env,
    mut eval_env: Option<Box<dyn Env>>,
    run: &Run,
    run_dir: &Path,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<Option<GailReport>, AlgoError>
where
    B: AutodiffBackend,
    G: AllReduce,
    V: GailValue<B>,
    R: RewardLearner<B>,
{
    let cfg = &run.cfg;
    let iterations = cfg.iterations();
    let (mut log, restored) = RunLog::open(
        worker,
        Some(&mut *env),
        run_dir,
        run,
        progress,
        METRICS_HEADER,
    )?;
    let mut interactions = log.resumed_interactions();
    let mut obs = match restored {
        Some(obs) => obs,
        None => {
            if cfg.bc_epochs > 0 {
                worker.behavioural_cloning(cfg.bc_epochs)?;
                log.evaluate(worker, eval_env.as_mut(), 0)?;
            }
            env.reset(Some(worker.worker_seed()))?
        }
    };
    for it in log.first_iteration()..=iterations {
        let mut last = None;
        for g in 0..cfg.g_steps {
            // Rollout, rewards from the reward model, GAE, policy step and value fit (at the
            // learning rate its schedule gives at this point of the budget).
            worker.set_progress(interactions as f64 / cfg.interactions.max(1) as f64);
            let r = worker.generator_step(env, &mut obs)?;
            interactions += cfg.workers * cfg.rollout_steps;
            if g + 1 == cfg.g_steps {
                // The discriminator trains on the last rollout, after the generator steps
                // (a no-op for the environment's reward).
                worker.disc_step(&r)?;
            }
            let s = worker.stats();
            let wall = log.wall();
            let env_mean = r.env_rewards.iter().map(|&x| f64::from(x)).sum::<f64>()
                / r.env_rewards.len() as f64;
            log.metrics_row(format_args!(
                "{it},{g},{interactions},{wall:.3},{},{},{},{},{},{},{},{},{env_mean},{},{},{},{},{},{},{:.1}",
                s.surrogate,
                s.kl,
                s.step_info,
                s.clip_fraction,
                s.value_loss,
                s.entropy,
                s.policy_std,
                s.reward_mean,
                s.disc.loss,
                s.disc.penalty,
                s.disc.d_expert,
                s.disc.d_policy,
                s.disc.acc_expert,
                s.disc.acc_policy,
                interactions as f64 / wall.max(1e-9)
            ))?;
            last = Some(r);
        }
        drop(last);
        log.end_iteration(
            worker,
            eval_env.as_mut(),
            Some((&*env, &obs)),
            it,
            interactions,
        )?;
    }
    if !log.lead() {
        return Ok(None);
    }
    worker.save_policy(run_dir, "")?;
    Ok(Some(crate::RunReport {
        seconds: log.wall(),
        evaluations: log.evaluations,
        interactions,
        run_dir: run_dir.to_path_buf(),
    }))
}

use crate::run::checkpoint::run_config_fields;

impl RunConfig for GailConfig {
    run_config_fields!();
    fn learner_threads(&self) -> usize {
        self.workers / crate::parallel::process_count()
    }
    /// Format 2 moved the discriminator's statistics from each worker's state file into its
    /// own `w{rank}-disc_norms.msgpack`; format 1 is still read.
    const FORMAT: u32 = 2;
    const OLDEST_FORMAT: u32 = 1;
    const FORMAT_CHANGE: &'static str = "format 1 was the first";
    fn algorithm(&self) -> &'static str {
        use super::PolicyOptimizer as O;
        use crate::adversarial::RewardSource as R;
        match (self.reward_source, self.optimizer) {
            (R::Discriminator, O::Trpo) => "gail-trpo",
            (R::Discriminator, O::Ppo) => "gail-ppo",
            (R::Environment, O::Trpo) => "trpo",
            (R::Environment, O::Ppo) => "ppo",
        }
    }
    fn interactions_per_iteration(&self) -> usize {
        GailConfig::interactions_per_iteration(self)
    }
}
