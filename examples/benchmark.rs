//! The benchmark grid: tasks x algorithms x seeds, run in parallel, then a summary table (CSV and
//! markdown, on the normalised score `(R - R_random) / (R_expert - R_random)`, 0 for a uniformly
//! random policy and 1 for the demonstrations: interactions to 0.9, best, mean of the last ten
//! evaluations, final; final return; wall time) and the figures.
//!
//! ```text
//! cargo run --release --example benchmark -- --envs InvertedPendulum-v5 \
//!     --algos sam,gail-trpo,gail-ppo,bc --seeds 3 --interactions 10000 --gail-interactions 100000
//! ```
//!
//! Every run goes to `<out>/<algo>/<env>-s<seed>` (a complete run directory is reused, not
//! re-run, and an unfinished SAM or GAIL run is resumed from its newest checkpoint, so an
//! interrupted grid continues where it stopped; unfinished BC runs start over); the summary goes to
//! `<out>/summary.{csv,md}` and the figures to `<out>/figures/`.
//!
//! Harder demonstrations: `--subsample 20` keeps every 20th transition of each trajectory (GAIL's
//! and DAC's setting), `--demo-dir data/demos-noisy` takes the stochastic expert's recordings.
//! `--summary-only` starts nothing and summarises the complete runs under `--out` (e.g. a folder
//! of links to runs of several invocations). `--extend` continues complete runs of a smaller
//! budget than asked for from their final checkpoints (a grid's 200 000-interaction runs to
//! 500 000 without running the first 200 000 again).
//!
//! Ablations: give the variant as a preset (`--sam-preset rescore`) or a config file, and its
//! own folder, e.g.
//! `--algos sam --sam-config nstep1.toml --out runs/ablation-nstep1` with `nstep = 1` in the
//! file; `--example plot` then draws the folders side by side.
//!
//! A SAM run with a slow average of its actor as the evaluated policy (`policy_average` in the
//! config) gives two rows, `sam` (its online actor, `eval_online.csv`: the run without the
//! average) and `sam-avg` (the average, `eval.csv`), evaluated on the same episodes.

#[path = "common/alloc.rs"]
mod alloc;

#[path = "common/failure.rs"]
mod failure;
use clap::Parser;
use failure::Failure;
use sam::algos::gail::PolicyOptimizer;
use sam::algos::{
    AlgoError, BcConfig, CpuAutodiff, GailConfig, SamConfig, load_config, resume_gail, resume_sam,
    train_bc, train_gail, train_sam,
};
use sam::data::Demonstrations;
use sam::plot::{PlotOptions, RunData, ScoreSummary, plot_grid, plot_task};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Run a grid of tasks x algorithms x seeds and summarise it.
#[derive(Parser)]
struct Args {
    /// Comma-separated task ids.
    #[arg(long, value_delimiter = ',', default_value = "InvertedPendulum-v5")]
    envs: Vec<String>,
    /// Comma-separated algorithms: sam, gail-trpo, gail-ppo, bc.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "sam,gail-trpo,gail-ppo,bc"
    )]
    algos: Vec<String>,
    /// Seeds 0..N.
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// First seed.
    #[arg(long, default_value_t = 0)]
    first_seed: u64,
    /// SAM's interaction budget (and GAIL's unless --gail-interactions is given).
    #[arg(long, default_value_t = 10_000)]
    interactions: usize,
    /// GAIL's interaction budget (on-policy learners need far more).
    #[arg(long)]
    gail_interactions: Option<usize>,
    /// Number of expert trajectories.
    #[arg(long, default_value_t = 4)]
    demos: usize,
    /// Worker threads per SAM/GAIL run.
    #[arg(long, default_value_t = 4)]
    workers: usize,
    /// Runs in parallel (default: available cores / 2, at least 1).
    #[arg(long)]
    jobs: Option<usize>,
    /// Behavioural-cloning epochs of the BC baseline.
    #[arg(long, default_value_t = 200)]
    bc_epochs: usize,
    /// Output folder.
    #[arg(long, default_value = "runs/benchmark")]
    out: PathBuf,
    /// SAM config file (TOML or JSON, any subset of the fields) every SAM run starts from, e.g.
    /// for an ablation grid into its own `--out`; seed, workers, interactions and demos still
    /// come from the flags.
    #[arg(long, conflicts_with = "sam_preset")]
    sam_config: Option<PathBuf>,
    /// SAM preset every SAM run starts from (`paper`, the default, `rescore`, `td3`, `dac`,
    /// `entropy`, `locomotion`, TD3's changes with a slow average of the actor, `reaching`, the
    /// best for Reacher without a behavioural-cloning term, `td3bc`, `locomotion` with TD3+BC's
    /// term in the actor's loss, or `reachingbc`, `reaching` with that term, the best for
    /// Reacher); seed, workers, interactions and demos still come from the flags.
    #[arg(long)]
    sam_preset: Option<sam::algos::sam::SamPreset>,
    /// GAIL config file every GAIL run starts from (the optimiser comes from the algorithm name;
    /// seed, workers, interactions and demos from the flags).
    #[arg(long)]
    gail_config: Option<PathBuf>,
    /// Folder of the demonstrations, one `<task>.npz` (or Minari/D4RL `.hdf5`) per task, e.g.
    /// the stochastic expert's recordings of `--example record_demos -- --action-noise`.
    #[arg(long, default_value = "data/demos")]
    demo_dir: PathBuf,
    /// Keep every K-th transition of each demonstration, from a random offset per trajectory
    /// drawn from the run's seed (GAIL's and DAC's setting is 20; 1 keeps whole trajectories).
    #[arg(long, default_value_t = 1)]
    subsample: usize,
    /// Start no run: summarise and plot the complete runs already under `--out`.
    #[arg(long)]
    summary_only: bool,
    /// Continue complete SAM and GAIL runs whose budget is below the one asked for
    /// (`--interactions`, `--gail-interactions`) from their final checkpoint to it, instead of
    /// reusing them as they are: bit-identical to runs of the longer budget from the start.
    /// Refused for a run whose schedules depend on the budget (a linear `lr_schedule` or
    /// `noise_schedule`, GAIL-PPO's default `ppo_lr_schedule`).
    #[arg(long)]
    extend: bool,
}

/// The demonstrations of `env` in `args.demo_dir` (`<env>.npz`, else `<env>.hdf5`), subsampled
/// for `seed` if asked.
fn load_demos(
    args: &Args,
    env: &str,
    seed: u64,
) -> Result<Demonstrations, Box<dyn std::error::Error + Send + Sync>> {
    let (npz, h5) = (format!("{env}.npz"), format!("{env}.hdf5"));
    let path = [&npz, &h5]
        .into_iter()
        .map(|name| args.demo_dir.join(name))
        .find(|path| path.is_file())
        .ok_or_else(|| {
            format!(
                "no demonstrations of {env} (looked for {npz} and {h5}); the shipped ones are \
                 in data/demos of the repository, so run from its root or pass --demo-dir"
            )
        })?;
    let demos = Demonstrations::load(&path)?;
    Ok(if args.subsample > 1 {
        demos.subsample(args.subsample, seed)?
    } else {
        demos
    })
}

/// The base configs of the grid's SAM and GAIL runs.
struct Bases {
    sam: SamConfig,
    gail: GailConfig,
}

impl Bases {
    fn load(args: &Args) -> Result<Self, AlgoError> {
        Ok(Self {
            sam: match &args.sam_config {
                Some(p) => load_config(p)?,
                None => SamConfig::preset(args.sam_preset.unwrap_or_default()),
            },
            gail: match &args.gail_config {
                Some(p) => load_config(p)?,
                None => GailConfig::default(),
            },
        })
    }
}

#[derive(Debug, Clone)]
struct Job {
    env: String,
    algo: String,
    seed: u64,
    dir: PathBuf,
    /// With `--extend`, the budget this complete run of a smaller one is continued to.
    extend_to: Option<usize>,
}

/// Compiling MuJoCo models concurrently is not reproducible: one at a time.
static ENV_LOCK: Mutex<()> = Mutex::new(());

fn make_env(id: &str) -> Result<Box<dyn sam::core::Env>, AlgoError> {
    let _guard = ENV_LOCK.lock().unwrap_or_else(|p| p.into_inner());
    let env = sam::envs::make(id).map_err(|e| AlgoError::Io {
        path: id.to_string(),
        message: e.to_string(),
    })?;
    Ok(Box::new(env))
}

/// The online actor's evaluations of a SAM run with a policy average.
const ONLINE_EVALS: &str = "eval_online.csv";
/// The summary's name for the average's evaluations of such a run.
const AVERAGED: &str = "sam-avg";

fn complete(dir: &Path) -> bool {
    dir.join("run.json").is_file()
        && dir.join("eval.csv").is_file()
        && (dir.join("actor.mpk").is_file() || dir.join("policy.mpk").is_file())
}

/// GAIL's budget: `--gail-interactions`, else `--interactions`.
fn gail_budget(args: &Args) -> usize {
    args.gail_interactions.unwrap_or(args.interactions)
}

/// The budget `args` asks of `job` (none for BC, which counts epochs).
fn budget(job: &Job, args: &Args) -> Option<usize> {
    match job.algo.as_str() {
        "sam" => Some(args.interactions),
        "gail-trpo" | "gail-ppo" => Some(gail_budget(args)),
        _ => None,
    }
}

/// The budget of a complete run below the one `args` asks of it: `Some((run's, asked))`.
fn short(job: &Job, args: &Args) -> Option<(usize, usize)> {
    let asked = budget(job, args)?;
    if !complete(&job.dir) {
        return None;
    }
    let had = sam::algos::run::RunInfo::load(&job.dir).ok()?.interactions;
    (had < asked).then_some((had, asked))
}

fn run_job(
    job: &Job,
    args: &Args,
    bases: &Bases,
) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let demos = load_demos(args, &job.env, job.seed)?;
    let device = Default::default();
    let quiet = |_: &sam::algos::run::Progress| {};
    // An unfinished run of an earlier invocation continues from its newest checkpoint (or
    // starts again from its config if it wrote none); with --extend a complete one of a
    // smaller budget continues from its final checkpoint to the one asked for.
    let started = job.dir.join("config.json").is_file();
    let extend = job.extend_to;
    if extend.is_some() {
        let config = job.dir.join("config.json");
        let scheduled = if job.algo == "sam" {
            load_config::<SamConfig>(&config)?.depends_on_budget()
        } else {
            load_config::<GailConfig>(&config)?.depends_on_budget()
        };
        if scheduled {
            return Err(format!(
                "{}: its schedules depend on the budget, so an extension would not be the run of \
                 the longer budget; start that run in another --out",
                job.dir.display()
            )
            .into());
        }
    }
    match job.algo.as_str() {
        "sam" => {
            let cfg = SamConfig {
                seed: job.seed,
                workers: args.workers,
                interactions: args.interactions,
                demos: args.demos,
                ..bases.sam.clone()
            };
            if started {
                resume_sam::<CpuAutodiff, _>(
                    |_| make_env(&job.env),
                    Some(&demos),
                    &job.dir,
                    extend,
                    &device,
                    &quiet,
                )?;
            } else {
                train_sam::<CpuAutodiff, _>(
                    |_| make_env(&job.env),
                    Some(&demos),
                    cfg,
                    &job.dir,
                    &device,
                    &quiet,
                )?;
            }
        }
        "gail-trpo" | "gail-ppo" => {
            let cfg = GailConfig {
                seed: job.seed,
                workers: args.workers,
                interactions: gail_budget(args),
                demos: args.demos,
                optimizer: if job.algo == "gail-trpo" {
                    PolicyOptimizer::Trpo
                } else {
                    PolicyOptimizer::Ppo
                },
                ..bases.gail.clone()
            };
            if started {
                resume_gail::<CpuAutodiff, _>(
                    |_| make_env(&job.env),
                    Some(&demos),
                    &job.dir,
                    extend,
                    &device,
                    &quiet,
                )?;
            } else {
                train_gail::<CpuAutodiff, _>(
                    |_| make_env(&job.env),
                    Some(&demos),
                    cfg,
                    &job.dir,
                    &device,
                    &quiet,
                )?;
            }
        }
        "bc" => {
            let cfg = BcConfig {
                seed: job.seed,
                demos: args.demos,
                epochs: args.bc_epochs,
                ..BcConfig::default()
            };
            // BC has no checkpoints (it takes seconds): an unfinished run starts over.
            sam::algos::run::remove_run(&job.dir)?;
            let mut env = make_env(&job.env)?;
            train_bc::<CpuAutodiff>(env.as_mut(), &demos, cfg, &job.dir, &device, &quiet)?;
        }
        other => {
            return Err(
                format!("unknown algorithm `{other}`: use sam, gail-trpo, gail-ppo or bc").into(),
            );
        }
    }
    Ok(())
}

/// Per seed, on the normalised score `(R - R_random) / (R_expert - R_random)` (R_random: the
/// task's measured random-policy return): first evaluation at 0.9, best, mean of the last ten,
/// final; and the final mean return. The score is `None` for a run without one (no expert).
/// `random` is the task's random-policy return, for runs whose `run.json` predates it.
fn seed_summary(run: &RunData, random: Option<f64>) -> (Option<ScoreSummary>, f64) {
    let score = run.scores(random).and_then(|s| ScoreSummary::of(&s));
    let last = run.rounds().last().map_or(f64::NAN, |r| r.1);
    (score, last)
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let m = v.iter().sum::<f64>() / v.len().max(1) as f64;
    let s = (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len().max(1) as f64).sqrt();
    (m, s)
}

fn main() -> Result<(), Failure> {
    let args = Args::parse();
    for a in &args.algos {
        if !["sam", "gail-trpo", "gail-ppo", "bc"].contains(&a.as_str()) {
            return Err(
                format!("unknown algorithm `{a}`: use sam, gail-trpo, gail-ppo or bc").into(),
            );
        }
    }
    for e in &args.envs {
        if !sam::envs::ENV_IDS.contains(&e.as_str()) {
            return Err(format!("unknown task `{e}`: one of {:?}", sam::envs::ENV_IDS).into());
        }
    }
    if args.subsample == 0 {
        return Err(
            "--subsample 0: give a period of at least 1 (1 keeps whole trajectories)".into(),
        );
    }
    for env in &args.envs {
        load_demos(&args, env, args.first_seed)
            .map_err(|e| format!("--demo-dir {}: {e}", args.demo_dir.display()))?;
    }
    let bases = Bases::load(&args)?;
    for (name, cfg) in [
        ("sam", bases.sam.validate()),
        ("gail", bases.gail.validate()),
    ] {
        cfg.map_err(|e| format!("--{name}-config: {e}"))?;
    }
    let mut jobs = Vec::new();
    for env in &args.envs {
        for algo in &args.algos {
            for seed in args.first_seed..args.first_seed + args.seeds {
                jobs.push(Job {
                    env: env.clone(),
                    algo: algo.clone(),
                    seed,
                    dir: args.out.join(algo).join(format!("{env}-s{seed}")),
                    extend_to: None,
                });
            }
        }
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let parallel = args.jobs.unwrap_or((cores / 2).max(1)).max(1);
    for j in &mut jobs {
        let Some((had, asked)) = short(j, &args) else {
            continue;
        };
        if args.extend {
            j.extend_to = Some(asked);
        }
        if !args.extend || args.summary_only {
            eprintln!(
                "note: {} is a complete run of {had} interactions, below the {asked} asked for: \
                 summarised as it is (--extend continues it)",
                j.dir.display()
            );
        }
    }
    let todo: Vec<Job> = if args.summary_only {
        Vec::new()
    } else {
        jobs.iter()
            .filter(|j| !complete(&j.dir) || j.extend_to.is_some())
            .cloned()
            .collect()
    };
    let done = jobs
        .iter()
        .filter(|j| complete(&j.dir) && j.extend_to.is_none())
        .count();
    if args.summary_only {
        println!(
            "summary only: {done} of {} runs complete in {}",
            jobs.len(),
            args.out.display()
        );
    } else {
        println!(
            "{} runs ({done} already complete), {parallel} at a time -> {}",
            jobs.len(),
            args.out.display()
        );
    }
    let queue = Mutex::new(todo.into_iter());
    let failures = Mutex::new(Vec::new());
    let started = std::time::Instant::now();
    std::thread::scope(|s| {
        for _ in 0..parallel {
            s.spawn(|| {
                loop {
                    let next = queue.lock().unwrap_or_else(|p| p.into_inner()).next();
                    let Some(job) = next else { break };
                    let t = std::time::Instant::now();
                    match run_job(&job, &args, &bases) {
                        Ok(()) => println!(
                            "[{:7.0}s] {} {} seed {}: done in {:.0} s",
                            started.elapsed().as_secs_f64(),
                            job.env,
                            job.algo,
                            job.seed,
                            t.elapsed().as_secs_f64()
                        ),
                        Err(e) => {
                            eprintln!("{} {} seed {}: {e}", job.env, job.algo, job.seed);
                            failures
                                .lock()
                                .unwrap_or_else(|p| p.into_inner())
                                .push(format!("{} {} seed {}: {e}", job.env, job.algo, job.seed));
                        }
                    }
                }
            });
        }
    });
    // A SAM run with a policy average (`policy_average > 0`) gives two rows: `sam` from its
    // online actor's evaluations (`eval_online.csv`: the run its training is, without the
    // average) and `sam-avg` from the average's (`eval.csv`), the same episodes.
    let mut runs: Vec<RunData> = Vec::new();
    for j in jobs.iter().filter(|j| complete(&j.dir)) {
        if j.algo == "sam" && j.dir.join(ONLINE_EVALS).is_file() {
            runs.push(RunData::load_evals(&j.dir, ONLINE_EVALS)?);
            let mut avg = RunData::load(&j.dir)?;
            avg.info.algorithm = AVERAGED.into();
            runs.push(avg);
        } else {
            runs.push(RunData::load(&j.dir)?);
        }
    }
    let mut algos = args.algos.clone();
    if runs.iter().any(|r| r.info.algorithm == AVERAGED) {
        let at = algos.iter().position(|a| a == "sam").map_or(0, |k| k + 1);
        algos.insert(at, AVERAGED.into());
    }
    let command = format!(
        "cargo run --release --example benchmark -- {}",
        std::env::args().skip(1).collect::<Vec<_>>().join(" ")
    );
    let mut csv = String::from(
        "env,algorithm,seeds,reached_0.9,interactions_to_0.9_median,interactions_to_0.9_per_seed,\
         best_score_per_seed,last10_score_per_seed,final_score_per_seed,last10_score_mean,\
         final_return_mean,final_return_std,expert_mean,random_return,wall_seconds_mean\n",
    );
    let mut md = format!(
        "Produced by `{command}` (working directory: the repository root). Scores are normalised: \
         (R - R_random) / (R_expert - R_random).\n\n| task | algorithm | seeds | reached 0.9 | \
         interactions to 0.9 (median; per seed) | last-ten score (mean; per seed) | best score \
         per seed | final return (mean +- sd) | expert / random | wall time per run |\n| --- | \
         --- | --- | --- | --- | --- | --- | --- | --- | --- |\n"
    );
    let join = |v: &[String], sep: &str| v.join(sep);
    for env in &args.envs {
        let random = sam::envs::make(env)
            .ok()
            .and_then(|e| e.spec().random_return);
        for algo in &algos {
            let mine: Vec<&RunData> = runs
                .iter()
                .filter(|r| &r.info.env == env && &r.info.algorithm == algo)
                .collect();
            if mine.is_empty() {
                continue;
            }
            let per: Vec<(Option<ScoreSummary>, f64)> =
                mine.iter().map(|r| seed_summary(r, random)).collect();
            let scores: Vec<Option<&ScoreSummary>> = per.iter().map(|p| p.0.as_ref()).collect();
            let mut reached: Vec<usize> = scores
                .iter()
                .filter_map(|s| s.and_then(|s| s.first_at_0_9))
                .collect();
            reached.sort_unstable();
            // The median over all seeds, a seed that never reached 0.9 counting as later than
            // any that did (the upper median for an even count): `never` unless more than half
            // of the seeds reached it.
            let median = reached.get(scores.len() / 2).copied();
            let column = |f: &dyn Fn(&ScoreSummary) -> String| -> Vec<String> {
                scores
                    .iter()
                    .map(|s| s.map_or("-".to_string(), f))
                    .collect()
            };
            let to_09 = column(&|s| s.first_at_0_9.map_or("never".into(), |x| x.to_string()));
            let best = column(&|s| format!("{:.3}", s.best));
            let last10 = column(&|s| format!("{:.3}", s.last10));
            let last = column(&|s| format!("{:.3}", s.last));
            let l10: Vec<f64> = scores.iter().filter_map(|s| s.map(|s| s.last10)).collect();
            let (l10m, _) = mean_std(&l10);
            let finals: Vec<f64> = per.iter().map(|p| p.1).collect();
            let (fm, fs) = mean_std(&finals);
            let expert = mine[0]
                .info
                .expert
                .as_ref()
                .map_or(f64::NAN, |e| e.return_mean);
            let random_shown = random.unwrap_or(f64::NAN);
            let walls: Vec<f64> = mine.iter().filter_map(|r| wall_seconds(&r.dir)).collect();
            // Runs kept without their metrics (or not started) have no wall time: say so.
            let (wall_csv, wall_md) = if walls.is_empty() {
                (String::new(), "-".to_string())
            } else {
                let (wm, _) = mean_std(&walls);
                (format!("{wm:.0}"), format!("{wm:.0} s"))
            };
            let median = median.map_or("never".to_string(), |m| m.to_string());
            csv.push_str(&format!(
                "{env},{algo},{},{},{median},{},{},{},{},{l10m:.3},{fm:.1},{fs:.1},{expert:.1},{random_shown:.3},{wall_csv}\n",
                mine.len(),
                reached.len(),
                join(&to_09, " "),
                join(&best, " "),
                join(&last10, " "),
                join(&last, " "),
            ));
            md.push_str(&format!(
                "| {env} | {algo} | {} | {}/{} | {} ({}) | {l10m:.3} ({}) | {} | {fm:.1} +- {fs:.1} | {expert:.1} / {random_shown:.1} | {wall_md} |\n",
                mine.len(),
                reached.len(),
                mine.len(),
                median,
                join(&to_09, ", "),
                join(&last10, ", "),
                join(&best, ", "),
            ));
        }
    }
    std::fs::create_dir_all(&args.out)?;
    std::fs::write(args.out.join("summary.csv"), csv)?;
    std::fs::write(args.out.join("summary.md"), &md)?;
    println!("{md}");
    let figures = args.out.join("figures");
    let opts = PlotOptions::default();
    for env in &args.envs {
        let mine: Vec<RunData> = runs
            .iter()
            .filter(|r| &r.info.env == env)
            .cloned()
            .collect();
        if mine.is_empty() {
            continue;
        }
        for ext in ["svg", "png"] {
            plot_task(&mine, &figures.join(format!("{env}.{ext}")), &opts)?;
        }
    }
    if args.envs.len() > 1 && !runs.is_empty() {
        for ext in ["svg", "png"] {
            plot_grid(&runs, &figures.join(format!("all-tasks.{ext}")), &opts)?;
        }
    }
    println!("summary and figures in {}", args.out.display());
    let failures = failures.into_inner().unwrap_or_else(|p| p.into_inner());
    if !failures.is_empty() {
        return Err(format!("{} run(s) failed:\n{}", failures.len(), failures.join("\n")).into());
    }
    Ok(())
}

/// The wall time of a run: the last `wall_seconds` of its metrics.csv.
fn wall_seconds(dir: &Path) -> Option<f64> {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).ok()?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next()?.split(',').collect();
    let col = header.iter().position(|h| *h == "wall_seconds")?;
    lines
        .filter_map(|l| l.split(',').nth(col).and_then(|v| v.parse().ok()))
        .next_back()
}
