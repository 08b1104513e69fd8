//! Flags and helpers shared by the training examples.

use clap::Args;
use sam::algos::AlgoError;
use sam::algos::run::Progress;
use std::io::IsTerminal;
use std::path::PathBuf;

/// The flags every trainer takes.
#[derive(Args, Debug)]
pub struct CommonArgs {
    /// Task id (InvertedPendulum-v5, InvertedDoublePendulum-v5, Reacher-v5, Hopper-v5, Walker2d-v5).
    #[arg(long)]
    pub env: Option<String>,
    /// Number of expert trajectories used (the first N of the file).
    #[arg(long)]
    pub demos: Option<usize>,
    /// Seed of everything the run draws (networks, noise, replay sampling, environments).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Workers (collectors, each with its own environment, replay and noise).
    #[arg(long)]
    pub workers: Option<usize>,
    /// Budget in environment interactions (steps), summed over all workers.
    #[arg(long)]
    pub interactions: Option<usize>,
    /// Run directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Config file, TOML (`.toml`) or JSON (`.json`), with any subset of the config's fields;
    /// flags override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Demonstrations: an .npz file, a Minari dataset directory (or its main_data.hdf5) or a
    /// D4RL-style HDF5 file.
    #[arg(long)]
    pub demo_file: Option<PathBuf>,
    /// Behavioural-cloning epochs (passes over the demonstrations) before training; 0: none.
    #[arg(long)]
    pub bc_epochs: Option<usize>,
    /// Replace the run already in the run directory (deletes that directory first). Without
    /// it, a new run refuses a directory that holds one.
    #[arg(long)]
    pub overwrite: bool,
    /// Set one config field, e.g. `--set nstep=10 --set actor_lr=3e-4 --set
    /// reward_source=environment` (repeatable; values in TOML syntax, bare words as strings;
    /// applied after the config file and the other flags, checked like a config file).
    #[arg(long = "set", value_name = "FIELD=VALUE")]
    pub set: Vec<String>,
}

/// The config fields the common flags set. `workers` and `interactions` are `None` for a
/// trainer that has no such field (behavioural cloning).
pub struct Fields<'a> {
    /// Expert trajectories.
    pub demos: &'a mut usize,
    /// Seed.
    pub seed: &'a mut u64,
    /// Behavioural-cloning epochs.
    pub bc_epochs: &'a mut usize,
    /// Worker threads.
    pub workers: Option<&'a mut usize>,
    /// Interaction budget.
    pub interactions: Option<&'a mut usize>,
}

/// A trainer config the common flags override.
pub trait FlagTarget: serde::de::DeserializeOwned + serde::Serialize {
    /// The fields the flags set.
    fn fields(&mut self) -> Fields<'_>;
}

/// SAM and GAIL configs have every field under the same name.
macro_rules! flag_target {
    ($($ty:ty),*) => {$(
        impl FlagTarget for $ty {
            fn fields(&mut self) -> Fields<'_> {
                Fields {
                    demos: &mut self.demos,
                    seed: &mut self.seed,
                    bc_epochs: &mut self.bc_epochs,
                    workers: Some(&mut self.workers),
                    interactions: Some(&mut self.interactions),
                }
            }
        }
    )*};
}
flag_target!(sam::algos::SamConfig, sam::algos::GailConfig);

impl FlagTarget for sam::algos::BcConfig {
    fn fields(&mut self) -> Fields<'_> {
        Fields {
            demos: &mut self.demos,
            seed: &mut self.seed,
            bc_epochs: &mut self.epochs,
            workers: None,
            interactions: None,
        }
    }
}

/// Applies `--set FIELD=VALUE` overrides to `cfg`: each value is read as TOML (`10`, `3e-4`,
/// `true`, `[64, 64]`, `"x"`), a bare word as a string; the result is read back as the config,
/// so an unknown field or a value of the wrong type is refused naming the `--set` it came from.
fn apply_sets<C: FlagTarget>(cfg: C, sets: &[String]) -> Result<C, AlgoError> {
    if sets.is_empty() {
        return Ok(cfg);
    }
    let bad = |set: &str, message: String| AlgoError::ConfigFile {
        path: format!("--set {set}"),
        message,
    };
    let mut json = serde_json::to_value(&cfg).map_err(|e| bad("", e.to_string()))?;
    for set in sets {
        let Some((field, value)) = set.split_once('=') else {
            return Err(bad(set, "expected FIELD=VALUE".into()));
        };
        let field = field.trim();
        let parse = |v: &str| toml::from_str::<toml::Table>(&format!("v = {v}"));
        let value = parse(value.trim())
            .or_else(|_| parse(&format!("{:?}", value.trim())))
            .map_err(|e| bad(set, e.to_string()))?
            .remove("v")
            .ok_or_else(|| bad(set, "no value".into()))?;
        let value = serde_json::to_value(value).map_err(|e| bad(set, e.to_string()))?;
        match json.as_object_mut() {
            Some(map) => {
                map.insert(field.to_string(), value);
            }
            None => return Err(bad(set, "this config has no fields".into())),
        }
        // Checked one at a time, so that the error names the `--set` at fault.
        serde_json::from_value::<C>(json.clone()).map_err(|e| bad(set, e.to_string()))?;
    }
    serde_json::from_value(json).map_err(|e| bad("", e.to_string()))
}

/// Parses the command line of `A`, with the default of each flag named in `defaults` appended to
/// its help (`[default: ...]`). The trainers' flags are options, so that a flag overrides a
/// config file only when it is given; the defaults shown are those of the config the trainer
/// starts from.
pub fn parse_with_defaults<A: clap::Parser>(defaults: &[(&str, String)]) -> A {
    let mut cmd = A::command();
    for (id, value) in defaults {
        if cmd.get_arguments().any(|a| a.get_id() == id) {
            cmd = cmd.mut_arg(*id, |a| {
                let help = a.get_help().map(ToString::to_string).unwrap_or_default();
                let long = a.get_long_help().map(ToString::to_string);
                let a = a.help(format!("{help} [default: {value}]"));
                match long {
                    Some(long) => a.long_help(format!("{long}\n\n[default: {value}]")),
                    None => a,
                }
            });
        }
    }
    let mut matches = cmd.get_matches();
    A::from_arg_matches_mut(&mut matches).unwrap_or_else(|e| e.exit())
}

impl CommonArgs {
    /// The defaults of the common flags for a trainer whose run directories are
    /// `runs/<algo>/...`, whose task is `env` and whose config starts as `cfg`: what `--help`
    /// shows (`parse_with_defaults`).
    pub fn defaults<C: FlagTarget>(
        mut cfg: C,
        algo: &str,
        env: &str,
    ) -> Vec<(&'static str, String)> {
        let f = cfg.fields();
        let mut out = vec![
            ("env", env.to_string()),
            ("demos", f.demos.to_string()),
            ("seed", f.seed.to_string()),
            ("bc_epochs", f.bc_epochs.to_string()),
            ("out", format!("runs/{algo}/<env>-s<seed>")),
            ("demo_file", "data/demos/<env>.npz".to_string()),
        ];
        if let Some(w) = f.workers {
            out.push(("workers", w.to_string()));
        }
        if let Some(i) = f.interactions {
            out.push(("interactions", i.to_string()));
        }
        out
    }
}

impl CommonArgs {
    /// The config: `--config FILE` (any subset of the fields; the rest are the defaults), else
    /// `default`; then every flag given overrides its field. Flags the trainer has no field for
    /// are reported on stderr and ignored. The caller validates the result.
    ///
    /// # Errors
    /// The config file cannot be read or parsed.
    pub fn config<C: FlagTarget>(&self, default: C) -> Result<C, AlgoError> {
        let mut cfg = match &self.config {
            Some(p) => sam::algos::load_config(p)?,
            None => default,
        };
        let f = cfg.fields();
        let set = |field: &mut usize, flag: Option<usize>| {
            if let Some(v) = flag {
                *field = v;
            }
        };
        set(f.demos, self.demos);
        set(f.bc_epochs, self.bc_epochs);
        if let Some(v) = self.seed {
            *f.seed = v;
        }
        for (field, flag, name) in [
            (f.workers, self.workers, "--workers"),
            (f.interactions, self.interactions, "--interactions"),
        ] {
            match (field, flag) {
                (Some(field), flag) => set(field, flag),
                (None, Some(_)) => {
                    eprintln!("note: this trainer has no {name} setting; the flag is ignored")
                }
                (None, None) => {}
            }
        }
        apply_sets(cfg, &self.set)
    }

    /// The task id, or `default`.
    pub fn env_id(&self, default: &str) -> String {
        self.env.clone().unwrap_or_else(|| default.to_string())
    }

    /// The demonstration file for `env_id`.
    pub fn demo_path(&self, env_id: &str) -> PathBuf {
        self.demo_file
            .clone()
            .unwrap_or_else(|| PathBuf::from(format!("data/demos/{env_id}.npz")))
    }

    /// The demonstrations for `env_id` (a known task id) from `--demo-file` or the shipped file.
    ///
    /// # Errors
    /// An unknown task id, a missing file (with what to do about it) or a bad file.
    pub fn demos_for(
        &self,
        env_id: &str,
    ) -> Result<sam::data::Demonstrations, Box<dyn std::error::Error>> {
        if !sam::envs::ENV_IDS.contains(&env_id) {
            return Err(format!(
                "unknown task `{env_id}`: use one of {}",
                sam::envs::ENV_IDS.join(", ")
            )
            .into());
        }
        let path = self.demo_path(env_id);
        if !path.exists() {
            return Err(format!(
                "no demonstrations at {}: pass --demo-file FILE, or record them from an expert actor with \
                 `cargo run --release --example record_demos -- --env {env_id} --policy ACTOR.mpk`",
                path.display()
            )
            .into());
        }
        Ok(sam::data::Demonstrations::load(&path)?)
    }

    /// Everything a new run checks before anything is printed or created: the demonstrations
    /// against the task, `--demos n` against the file, and the run directory (with
    /// `--overwrite`, the run in it is deleted now). Returns the statistics of the `n`
    /// trajectories used.
    ///
    /// # Errors
    /// Each names the flag or file to change.
    pub fn check_new_run(
        &self,
        env_id: &str,
        demos: &sam::data::Demonstrations,
        n: usize,
        out: &std::path::Path,
    ) -> Result<sam::data::DemoStats, Box<dyn std::error::Error>> {
        let file = self.demo_path(env_id);
        let env = sam::envs::make(env_id)?;
        demos
            .check_env(&env)
            .map_err(|e| format!("--demo-file {}: {e}", file.display()))?;
        let used = demos.first(n).map_err(|_| {
            format!(
                "--demos {n}: {} holds {} trajectories",
                file.display(),
                demos.trajectories.len()
            )
        })?;
        // Under MPI only rank 0 looks at the run directory: the others would race with its
        // removal (`--overwrite`) or with the new run's first files. Its refusal ends the job.
        let lead = sam::algos::parallel::process_rank() == 0;
        if lead && self.overwrite {
            sam::algos::run::remove_run(out)?;
        } else if lead {
            sam::algos::run::ensure_no_run(out)?;
        }
        Ok(used.stats()?)
    }

    /// The run directory.
    pub fn out_dir(&self, algo: &str, env_id: &str, seed: u64) -> PathBuf {
        self.out
            .clone()
            .unwrap_or_else(|| PathBuf::from(format!("runs/{algo}/{env_id}-s{seed}")))
    }
}

/// Runs `train` as the program's one use of MPI (feature `mpi`; without it, just `train()`):
/// MPI is initialised first (only under a launcher), and an error on one of several processes
/// ends the whole job ([`sam::algos::parallel::mpi::MpiSession::finish`]), since the others may
/// be waiting for this one in a collective.
#[cfg(feature = "mpi")]
#[allow(dead_code)] // not every example uses it
pub fn with_mpi(
    train: impl FnOnce() -> Result<(), Box<dyn std::error::Error>>,
) -> Result<(), Box<dyn std::error::Error>> {
    sam::algos::parallel::mpi::init()?.finish(train())
}

/// Runs `train` (without the feature `mpi` there is nothing to set up).
#[cfg(not(feature = "mpi"))]
#[allow(dead_code)] // not every example uses it
pub fn with_mpi(
    train: impl FnOnce() -> Result<(), Box<dyn std::error::Error>>,
) -> Result<(), Box<dyn std::error::Error>> {
    train()
}

/// A factory of `env_id` environments for the trainers ([`sam::env_factory`]).
#[allow(dead_code)] // not every example uses it
pub fn env_factory(
    env_id: &str,
) -> impl Fn(usize) -> Result<Box<dyn sam::core::Env>, AlgoError> + '_ {
    sam::env_factory(env_id)
}

/// Prints where a finished run's outputs are: the files `dir` holds (checkpoints aside), so the
/// list is what this run wrote (`obs_norm*.json` only with normalised observations, say).
#[allow(dead_code)] // not every example uses it
pub fn print_outputs(what: &str, seconds: f64, dir: &std::path::Path) {
    let mut files: Vec<String> = std::fs::read_dir(dir)
        .map(|entries| {
            entries
                .filter_map(|e| e.ok())
                .filter(|e| e.path().is_file())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    files.sort();
    println!(
        "done: {what} in {seconds:.0} s; outputs in {}: {}",
        dir.display(),
        files.join(", ")
    );
    let tb = dir.join(sam::algos::run::tensorboard::TB_DIR);
    if tb.is_dir() {
        println!("TensorBoard: tensorboard --logdir {}", tb.display());
    }
}

/// `--resume DIR` for a trainer: loads the run's `run.json`, finds its task's demonstrations,
/// says what it resumes, calls `resume(env_id, demos, interactions)` (the trainer's `resume_*`)
/// and prints the outputs.
#[allow(dead_code)] // not every example uses it
pub fn resume_run(
    args: &CommonArgs,
    dir: &std::path::Path,
    resume: impl FnOnce(
        &str,
        &sam::data::Demonstrations,
        Option<usize>,
    ) -> Result<sam::algos::RunReport, AlgoError>,
) -> Result<(), Box<dyn std::error::Error>> {
    let info = sam::algos::run::RunInfo::load(dir)?;
    let demos = args.demos_for(&info.env)?;
    // Under MPI, rank 0 prints.
    let lead = sam::algos::parallel::process_rank() == 0;
    if lead {
        match sam::algos::run::latest_checkpoint(dir)? {
            Some(it) => println!(
                "resuming {} on {} from {} (newest checkpoint: iteration {it})",
                info.algorithm,
                info.env,
                dir.display()
            ),
            None => println!(
                "{} has no checkpoint yet: starting its {} run on {} again from its config.json",
                dir.display(),
                info.algorithm,
                info.env
            ),
        }
    }
    let report = resume(&info.env, &demos, args.interactions)?;
    if lead {
        print_outputs(
            &format!("{} interactions (all sessions)", report.interactions),
            report.seconds,
            dir,
        );
    }
    Ok(())
}

/// A live progress bar (`indicatif`: rate, ETA, latest evaluation) on a terminal, with one
/// permanent line per evaluation above it; one plain line per evaluation otherwise (logs, CI).
/// Under an MPI launcher only rank 0 reports, in plain lines: the launcher forwards every
/// rank's output through a terminal of its own even when the job's output is a file, so a bar
/// would write its escapes into the file.
pub fn progress_printer() -> impl Fn(&Progress) + Sync {
    let under_mpi =
        sam::algos::parallel::launched_by_mpi(|name| std::env::var(name).ok()).unwrap_or(false);
    let bar = (!under_mpi && std::io::stdout().is_terminal()).then(|| {
        let bar =
            indicatif::ProgressBar::with_draw_target(None, indicatif::ProgressDrawTarget::stdout());
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{wide_bar} {human_pos}/{human_len} interactions  {per_sec}  eta {eta}  {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    });
    // A resumed run starts part-way: its first position is not progress made at this rate.
    let started = std::sync::atomic::AtomicBool::new(false);
    move |p: &Progress| match &bar {
        // The rank is read when training reports (MPI is initialised by then).
        _ if under_mpi && sam::algos::parallel::process_rank() != 0 => {}
        Some(bar) => {
            bar.set_length(p.total as u64);
            bar.set_position(p.interactions as u64);
            if !started.swap(true, std::sync::atomic::Ordering::Relaxed) {
                bar.reset_eta();
            }
            if let Some(r) = p.last_eval {
                bar.set_message(format!("eval return {r:.2}"));
            }
            if p.evaluated {
                bar.println(p.to_string());
            }
            if p.interactions >= p.total {
                bar.finish_and_clear();
            }
        }
        None => {
            if p.evaluated {
                println!("{p}");
            }
        }
    }
}
