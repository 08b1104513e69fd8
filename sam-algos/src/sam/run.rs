//! Running SAM: collectors and learner threads, evaluation, the run directory.

use super::SamConfig;
use super::collector::Collector;
use super::learner::{SamActor, SamCritic, SamLearner, SamNetworks, SamParts};
use super::state::SamAgent;
use crate::AlgoError;
use crate::adversarial::RewardLearner;
use crate::nn::SavePolicy;
use crate::parallel::AllReduce;
use crate::run::checkpoint::RunConfig;
use crate::run::{Progress, RunLog, RunReport};
use burn::tensor::backend::AutodiffBackend;
use sam_core::Env;
use sam_data::Demonstrations;
use std::path::Path;
use std::time::Instant;

/// What [`train_sam`] produced.
pub type SamReport = RunReport;

/// Trains SAM: `cfg.workers` collectors feeding one learner (split over `cfg.threads` learner
/// threads; `demos` may be `None` only with `reward_source = Environment`). `make_env(rank)`
/// builds collector `rank`'s env (all on the calling thread, before training); the evaluation
/// env is `make_env(usize::MAX)`. Writes into `run_dir`: `config.json`, `run.json`,
/// `metrics.csv` (one row per iteration), `eval.csv` (`seed,interactions,episode,return,length`),
/// `actor.{mpk,json}` and `obs_norm.json` (the final noise-free actor and its observation
/// statistics), `actor_best.{mpk,json}` and `obs_norm_best.json` (the actor of the best mean
/// evaluation; load either with [`crate::TrainedPolicy`]) and `checkpoints/`. With
/// `policy_average > 0` the evaluated and saved actor is the slow average of the actor, and
/// `eval_online.csv` (`eval.csv`'s columns, the same episodes) has the online actor's
/// evaluations beside it. `progress`
/// receives a [`Progress`] after every iteration.
///
/// # Errors
/// [`AlgoError`] for bad configs, mismatched demonstrations, env or file failures;
/// [`AlgoError::RunExists`] when `run_dir` already holds a run (replace it explicitly with
/// [`crate::run::remove_run`]) and [`AlgoError::RunDirInUse`] while another process trains in it.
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
    let run = crate::run::checkpoint::open_everywhere(run_dir, || {
        crate::run::checkpoint::open_new(&make_env, demos, cfg, run_dir)
    })?;
    launch::<B, F, _>(&PaperParts, make_env, &run, run_dir, device, progress)
}

/// Continues a SAM run from the newest intact checkpoint in `run_dir/checkpoints` (a newer one
/// whose files fail their sizes or checksums is moved to `checkpoints/damaged-iter-<N>`, which
/// is said on stderr and in `resume.log`): networks,
/// target networks, Adam states, normalisers, Pop-Art statistics, noise and generator states,
/// replay memories, envs and counters are restored, `metrics.csv` and `eval.csv` are cut back to
/// the checkpoint, and training goes on to the configured budget. With the replay memories in
/// the checkpoint (the default) the result is bit-identical to an uninterrupted run. A run that
/// stopped before its first checkpoint starts again from its `config.json`
/// ([`crate::run::latest_checkpoint`] tells which case applies).
///
/// `interactions`, if given, replaces the budget (to extend a finished run); every other field
/// comes from the checkpoint. `make_env` and `demos` must be the ones the run was started with.
/// A changed budget is written to `config.json` and `run.json`, and the final policy of the
/// shorter budget is removed first, so the directory reads as unfinished until the run ends.
/// A finished run so extended is, when no schedule depends on the budget
/// ([`SamConfig::depends_on_budget`]), bit-identical to a run of the longer budget from the
/// start; its `eval.csv` has one round more if the shorter budget did not end on a multiple of
/// `eval_every` iterations (every run evaluates after its last iteration; evaluating changes
/// nothing else in a run).
///
/// # Errors
/// [`AlgoError::Checkpoint`] when there is neither a complete checkpoint nor a `config.json`,
/// when every checkpoint is damaged, when the newest is of an older format, or when the env or
/// the demonstrations do not match; [`AlgoError::RunDirInUse`] while another
/// process trains in `run_dir`.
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
    let run = crate::run::checkpoint::open_everywhere(run_dir, || {
        crate::run::checkpoint::open_latest(&make_env, demos, run_dir, interactions)
    })?;
    launch::<B, F, _>(&PaperParts, make_env, &run, run_dir, device, progress)
}

/// What a parts function of [`train_sam_with`] builds one learner's pieces from.
pub type PartsContext<'a, B> = crate::run::PartsContext<'a, B, SamConfig>;

impl<B: AutodiffBackend> crate::run::PartsContext<'_, B, SamConfig> {
    /// The networks' input width: the observation, plus DAC's absorbing-state indicator with
    /// `absorbing_states` ([`SamConfig::net_obs_dim`]).
    pub fn net_obs_dim(&self) -> usize {
        self.cfg.net_obs_dim(self.obs_dim)
    }

    /// The paper's pieces for this context: [`SamNetworks::into_parts`] of networks initialised
    /// from the config's seed (the actor, critic and reward [`train_sam`] runs without
    /// `twin_critic`). Replace one of them and keep the others to try a piece of one's own.
    pub fn paper_parts(
        &self,
    ) -> SamParts<crate::nn::DeterministicActor<B>, crate::nn::QNetwork<B>, StandardRewardOf<B>>
    {
        SamNetworks::<B>::new(self.obs_dim, self.action_space, self.cfg, self.device).into_parts(
            self.obs_dim,
            self.action_space.dim(),
            self.cfg,
        )
    }
}

type StandardRewardOf<B> = crate::adversarial::StandardReward<B>;

/// [`train_sam`] with pieces of one's own: `parts` builds each learner's actor, critic and
/// reward ([`SamParts`]; [`PartsContext::paper_parts`] gives the paper's), and everything else
/// is the run layer's, as for the paper's pieces: the run directory and its lock, `config.json`
/// and `run.json`, `metrics.csv`, `eval.csv`, TensorBoard events, the evaluation schedule, the
/// final and best policies (written by the actor's [`SavePolicy`]), checkpoints with bit-exact
/// resume ([`resume_sam_with`]), learner threads and MPI processes.
///
/// `parts` is called once per learner (thread or process), on its own thread, and again when
/// the run resumes: it must build the same initial values every time (initialise from
/// `ctx.cfg.seed`, as [`SamNetworks`] does). The pieces are checkpointed as follows: actor and
/// critic (online, target, Adam states) as burn records, the reward by its
/// [`RewardLearner::save_state`].
///
/// # Errors
/// As [`train_sam`], and whatever `parts` returns.
///
/// # Example
/// A critic of one's own beside the paper's actor and reward (see `tests/custom_parts.rs` for
/// a learned reward of one's own):
/// ```no_run
/// # use sam_algos::{AlgoError, CpuAutodiff, SamConfig};
/// # use sam_algos::sam::{SamParts, train_sam_with};
/// # use sam_core::Env;
/// # fn my_critic(ctx: &sam_algos::sam::PartsContext<'_, CpuAutodiff>) -> sam_algos::nn::QNetwork<CpuAutodiff> { ctx.paper_parts().critic }
/// # let (make_env, demos): (fn(usize) -> Result<Box<dyn Env>, AlgoError>, sam_data::Demonstrations) = todo!();
/// let report = train_sam_with::<CpuAutodiff, _, _, _, _, _>(
///     |ctx| {
///         let paper = ctx.paper_parts();
///         Ok(SamParts { critic: my_critic(ctx), ..paper })
///     },
///     make_env,
///     Some(&demos),
///     SamConfig::default(),
///     "runs/mine".as_ref(),
///     &Default::default(),
///     &|_| {},
/// )?;
/// # Ok::<(), AlgoError>(())
/// ```
pub fn train_sam_with<B, F, P, A, C, R>(
    parts: P,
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
    P: Fn(&PartsContext<'_, B>) -> Result<SamParts<A, C, R>, AlgoError> + Sync,
    A: SamActor<B>,
    A::InnerModule: SavePolicy,
    C: SamCritic<B>,
    R: RewardLearner<B>,
{
    let run = crate::run::checkpoint::open_everywhere(run_dir, || {
        crate::run::checkpoint::open_new(&make_env, demos, cfg, run_dir)
    })?;
    launch::<B, F, _>(&UserParts(parts), make_env, &run, run_dir, device, progress)
}

/// [`resume_sam`] for a run of [`train_sam_with`]: `parts` must be the function the run was
/// started with (the checkpoint is loaded into the pieces it builds).
///
/// # Errors
/// As [`resume_sam`], and whatever `parts` returns.
pub fn resume_sam_with<B, F, P, A, C, R>(
    parts: P,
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
    P: Fn(&PartsContext<'_, B>) -> Result<SamParts<A, C, R>, AlgoError> + Sync,
    A: SamActor<B>,
    A::InnerModule: SavePolicy,
    C: SamCritic<B>,
    R: RewardLearner<B>,
{
    let run = crate::run::checkpoint::open_everywhere(run_dir, || {
        crate::run::checkpoint::open_latest(&make_env, demos, run_dir, interactions)
    })?;
    launch::<B, F, _>(&UserParts(parts), make_env, &run, run_dir, device, progress)
}

/// How a run builds and runs each learner: with the paper's pieces ([`PaperParts`]) or a user's
/// ([`UserParts`]).
trait StartLearner<B: AutodiffBackend>: Sync {
    #[allow(clippy::too_many_arguments)]
    fn start<G: AllReduce>(
        &self,
        group: G,
        per: usize,
        envs: Vec<Box<dyn Env>>,
        eval_env: Option<Box<dyn Env>>,
        run: &Run,
        run_dir: &Path,
        device: &B::Device,
        progress: &(dyn Fn(&Progress) + Sync),
    ) -> Result<Option<SamReport>, AlgoError>;
}

/// The paper's pieces, with the critic the config names (`twin_critic`: TD3's `TwinQ`).
struct PaperParts;

impl<B: AutodiffBackend> StartLearner<B> for PaperParts {
    fn start<G: AllReduce>(
        &self,
        group: G,
        per: usize,
        envs: Vec<Box<dyn Env>>,
        eval_env: Option<Box<dyn Env>>,
        run: &Run,
        run_dir: &Path,
        device: &B::Device,
        progress: &(dyn Fn(&Progress) + Sync),
    ) -> Result<Option<SamReport>, AlgoError> {
        start_agent::<B, G>(group, per, envs, eval_env, run, run_dir, device, progress)
    }
}

/// A user's parts function.
struct UserParts<P>(P);

impl<B, P, A, C, R> StartLearner<B> for UserParts<P>
where
    B: AutodiffBackend,
    P: Fn(&PartsContext<'_, B>) -> Result<SamParts<A, C, R>, AlgoError> + Sync,
    A: SamActor<B>,
    A::InnerModule: SavePolicy,
    C: SamCritic<B>,
    R: RewardLearner<B>,
{
    fn start<G: AllReduce>(
        &self,
        group: G,
        per: usize,
        envs: Vec<Box<dyn Env>>,
        eval_env: Option<Box<dyn Env>>,
        run: &Run,
        run_dir: &Path,
        device: &B::Device,
        progress: &(dyn Fn(&Progress) + Sync),
    ) -> Result<Option<SamReport>, AlgoError> {
        let ctx = PartsContext {
            obs_dim: run.meta.obs_dim,
            action_space: &run.space,
            cfg: &run.cfg,
            device,
        };
        let parts = (self.0)(&ctx)?;
        run_learner(
            parts, group, per, envs, eval_env, run, run_dir, device, progress,
        )
    }
}

type Run = crate::run::checkpoint::Opened<SamConfig>;

fn launch<B, F, S>(
    start: &S,
    make_env: F,
    run: &Run,
    run_dir: &Path,
    device: &B::Device,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<SamReport, AlgoError>
where
    B: AutodiffBackend,
    F: Fn(usize) -> Result<Box<dyn Env>, AlgoError>,
    S: StartLearner<B>,
{
    let cfg = &run.cfg;
    #[cfg(feature = "mpi")]
    if let Some(group) = crate::parallel::mpi::MpiGroup::world() {
        // One learner per process over `workers / processes` collectors.
        let p = group.size();
        if cfg.threads != 1 || !cfg.workers.is_multiple_of(p) {
            return Err(AlgoError::Config {
                field: "workers",
                value: format!(
                    "{} workers, {} threads on {p} MPI processes",
                    cfg.workers, cfg.threads
                ),
                expected: "workers divisible by the process count, and threads = 1 under MPI",
            });
        }
        let per = cfg.workers / p;
        let report =
            crate::run::run_process(group, per, cfg.update_threads, make_env, |g, envs, eval| {
                start.start(g, per, envs, eval, run, run_dir, device, progress)
            })?;
        return Ok(
            report.unwrap_or_else(|| crate::RunReport::of_other_rank(cfg.interactions, run_dir))
        );
    }
    let per_thread = cfg.workers / cfg.threads;
    crate::run::run_groups(
        cfg.threads,
        per_thread,
        cfg.update_threads,
        make_env,
        |group, envs, eval_env| {
            start.start(
                group, per_thread, envs, eval_env, run, run_dir, device, progress,
            )
        },
    )
}

/// Builds the networks of learner `group.rank()` (from the seed: identical values in every
/// thread or process, but separate autodiff leaves) with the critic the config names, and runs
/// that learner ([`run_learner`]).
#[allow(clippy::too_many_arguments)]
fn start_agent<B: AutodiffBackend, G: AllReduce>(
    group: G,
    per: usize,
    envs: Vec<Box<dyn Env>>,
    eval_env: Option<Box<dyn Env>>,
    run: &Run,
    run_dir: &Path,
    device: &B::Device,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<Option<SamReport>, AlgoError> {
    let (cfg, space, obs_dim) = (&run.cfg, &run.space, run.meta.obs_dim);
    let nets = SamNetworks::<B>::new(obs_dim, space, cfg, device);
    // The critic type follows the config; everything else is the paper's.
    if cfg.twin_critic {
        let parts = nets.into_twin_parts(obs_dim, space, cfg, device);
        run_learner(
            parts, group, per, envs, eval_env, run, run_dir, device, progress,
        )
    } else {
        let parts = nets.into_parts(obs_dim, space.dim(), cfg);
        run_learner(
            parts, group, per, envs, eval_env, run, run_dir, device, progress,
        )
    }
}

/// Builds the learner of `parts` and its collectors (global ranks `rank * per ..`) and runs
/// them.
#[allow(clippy::too_many_arguments)]
fn run_learner<B, G, A, C, R>(
    parts: SamParts<A, C, R>,
    group: G,
    per: usize,
    envs: Vec<Box<dyn Env>>,
    eval_env: Option<Box<dyn Env>>,
    run: &Run,
    run_dir: &Path,
    device: &B::Device,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<Option<SamReport>, AlgoError>
where
    B: AutodiffBackend,
    G: AllReduce,
    A: SamActor<B>,
    A::InnerModule: SavePolicy,
    C: SamCritic<B>,
    R: RewardLearner<B>,
{
    let (cfg, space, obs_dim) = (&run.cfg, &run.space, run.meta.obs_dim);
    let expert = run.expert.as_ref();
    let learner =
        SamLearner::with_parts(parts, obs_dim, space, expert, cfg.clone(), group, device)?;
    let first = learner.group().rank() * per;
    let collectors = envs
        .into_iter()
        .enumerate()
        .map(|(k, env)| Collector::new(first + k, env, learner.policy().0, cfg, device))
        .collect::<Result<Vec<_>, _>>()?;
    let mut agent = SamAgent {
        learner,
        collectors,
        device: device.clone(),
    };
    run_agent(&mut agent, eval_env, run, run_dir, progress)
}

/// The columns of a SAM run's `metrics.csv` (one row per iteration; the episode columns are
/// empty when no exploration episode ended in the iteration).
pub const METRICS_HEADER: &str = "iteration,interactions,wall_seconds,critic_loss,actor_loss,\
    disc_loss,grad_penalty,d_expert,d_policy,acc_expert,acc_policy,q_mean,reward_mean,\
    param_noise_std,popart_mean,popart_std,episode_return,episode_length,updates_per_second,\
    env_steps_per_second";

fn run_agent<B, G, A, C, R>(
    agent: &mut SamAgent<B, G, A, C, R>,
    mut eval_env: Option<Box<dyn Env>>,
    run: &Run,
    run_dir: &Path,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<Option<SamReport>, AlgoError>
where
    B: AutodiffBackend,
    G: AllReduce,
    A: SamActor<B>,
    A::InnerModule: SavePolicy,
    C: SamCritic<B>,
    R: RewardLearner<B>,
{
    let cfg = &run.cfg;
    let iterations = cfg.iterations();
    let (mut log, resumed) = RunLog::open(agent, None, run_dir, run, progress, METRICS_HEADER)?;
    if resumed.is_none() {
        agent.learner.behavioural_cloning(cfg.bc_epochs)?;
        agent.learner.start(&mut agent.collectors)?;
    }
    let total = iterations * cfg.interactions_per_iteration();
    for it in log.first_iteration()..=iterations {
        // The budget's fraction spent before this iteration: the schedules' clock.
        agent.learner.set_progress(
            ((it - 1) * cfg.interactions_per_iteration()) as f64 / total.max(1) as f64,
        );
        // Every collector steps its env `rollout_steps` times; shared observation statistics.
        agent.learner.collect(&mut agent.collectors)?;
        // `train_steps` training steps of the one learner on all collectors' sub-batches.
        let t_train = Instant::now();
        for _ in 0..cfg.train_steps {
            agent.learner.train_step(&mut agent.collectors)?;
        }
        let train_secs = t_train.elapsed().as_secs_f64();
        let interactions = it * cfg.interactions_per_iteration();
        let s = agent.learner.stats();
        let wall = log.wall();
        let ups = (cfg.train_steps * (cfg.g_steps + cfg.d_steps)) as f64 / train_secs.max(1e-9);
        // Exploration episodes this process's collectors finished in this iteration.
        let episodes: Vec<(f64, usize)> = agent
            .collectors
            .iter_mut()
            .flat_map(|c| c.take_episodes())
            .collect();
        let (ep_return, ep_length) = if episodes.is_empty() {
            (String::new(), String::new())
        } else {
            let n = episodes.len() as f64;
            (
                (episodes.iter().map(|e| e.0).sum::<f64>() / n).to_string(),
                (episodes.iter().map(|e| e.1 as f64).sum::<f64>() / n).to_string(),
            )
        };
        log.metrics_row(format_args!(
            "{it},{interactions},{wall:.3},{},{},{},{},{},{},{},{},{},{},{},{},{},\
             {ep_return},{ep_length},{ups:.1},{:.1}",
            s.critic_loss,
            s.actor_loss,
            s.disc.loss,
            s.disc.penalty,
            s.disc.d_expert,
            s.disc.d_policy,
            s.disc.acc_expert,
            s.disc.acc_policy,
            s.q_mean,
            s.reward_mean,
            s.param_noise_std,
            s.popart_mean,
            s.popart_std,
            interactions as f64 / wall
        ))?;
        log.end_iteration(agent, eval_env.as_mut(), None, it, interactions)?;
    }
    if !log.lead() {
        return Ok(None);
    }
    crate::run::RunWorker::save_policy(agent, run_dir, "")?;
    Ok(Some(SamReport {
        seconds: log.wall(),
        evaluations: log.evaluations,
        interactions: total,
        run_dir: run_dir.to_path_buf(),
    }))
}

use crate::run::checkpoint::run_config_fields;

impl RunConfig for super::SamConfig {
    run_config_fields!();
    fn learner_threads(&self) -> usize {
        self.threads
    }
    /// Format 5 moved the discriminator's statistics from the learner's state file into
    /// its own `learner-disc_norms.msgpack`; format 4 is still read.
    const FORMAT: u32 = 5;
    const OLDEST_FORMAT: u32 = 4;
    const FORMAT_CHANGE: &'static str = "format 4 keeps each collector's discriminator \
        generator apart from its actor-critic one (formats 1-3 had one generator and are no \
        longer read); start the run again, or finish it with the version that wrote it";
    fn algorithm(&self) -> &'static str {
        match self.reward_source {
            crate::adversarial::RewardSource::Discriminator => "sam",
            crate::adversarial::RewardSource::Environment => "ddpg",
        }
    }
    fn interactions_per_iteration(&self) -> usize {
        self.workers * self.rollout_steps
    }
}
