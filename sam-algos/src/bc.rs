//! Behavioural cloning: supervised regression of expert actions, as a pre-training step for
//! GAIL and SAM and as a standalone baseline learner.

use crate::AlgoError;
use crate::files::{create_csv, io_err, write_atomic};
use crate::nn::GaussianPolicy;
use crate::nn::{tensor2, values};
use crate::normalize::ObsNormalizer;
use crate::optim::{adam, apply_averaged};
use crate::parallel::{AllReduce, Single};
use crate::run::Progress;
use burn::module::AutodiffModule;
use burn::optim::GradientsParams;
use burn::tensor::backend::AutodiffBackend;
use rand::seq::SliceRandom;
use rand::{SeedableRng, rngs::StdRng};
use sam_core::{Env, Policy};
use sam_data::Demonstrations;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Fits `policy` to expert actions by minibatch Adam on the mean squared error between its
/// action ([`Policy::act`]: a deterministic actor's output, a Gaussian policy's mean) and the
/// expert action, for `epochs` passes over `(obs, acts)`
/// (observations already normalised as the learner will see them). Every worker holds the same
/// data and shuffles it with the same generator (`seed`); gradients are still averaged over
/// `group`, so that the replicas stay identical. Returns the module and each epoch's mean loss.
///
/// # Errors
/// [`AlgoError::NonFinite`] if the loss diverges.
#[allow(clippy::too_many_arguments)]
pub fn behavioural_cloning<B, M, G>(
    mut module: M,
    obs: &[f32],
    acts: &[f32],
    dims: (usize, usize),
    epochs: usize,
    lr: f64,
    minibatch: usize,
    seed: u64,
    group: &G,
    device: &B::Device,
) -> Result<(M, Vec<f64>), AlgoError>
where
    B: AutodiffBackend,
    M: AutodiffModule<B> + Policy<B>,
    G: AllReduce + ?Sized,
{
    let (obs_dim, act_dim) = dims;
    let n = acts.len() / act_dim.max(1);
    let mut opt = adam::<B, M>();
    let mut order: Vec<usize> = (0..n).collect();
    let mut shuffle = StdRng::seed_from_u64(seed ^ 0xbc);
    let mut losses = Vec::with_capacity(epochs);
    for epoch in 0..epochs {
        order.shuffle(&mut shuffle);
        let (mut sum, mut count) = (0.0, 0usize);
        for mb in order.chunks(minibatch.max(1)) {
            let xo = crate::nn::gather_rows(obs, obs_dim, mb);
            let xa = crate::nn::gather_rows(acts, act_dim, mb);
            let pred = module.act(tensor2::<B>(&xo, obs_dim, device));
            let loss = (pred - tensor2::<B>(&xa, act_dim, device))
                .powi_scalar(2)
                .mean();
            let l = f64::from(values(loss.clone().inner().unsqueeze_dim::<2>(0))[0]);
            if !l.is_finite() {
                return Err(AlgoError::NonFinite {
                    what: "behavioural-cloning loss",
                    value: l,
                    update: epoch,
                });
            }
            sum += l;
            count += 1;
            let grads = GradientsParams::from_grads(loss.backward(), &module);
            module = apply_averaged(
                &mut opt,
                lr,
                module.clone(),
                &grads,
                f64::INFINITY,
                group,
                device,
            );
        }
        losses.push(sum / count.max(1) as f64);
    }
    Ok((module, losses))
}

/// The shared start of pre-training inside a learner: `Ok(false)` for zero epochs, an error
/// without demonstrations, and (with `normalize`) the expert observations merged once into the
/// learner's normaliser (every worker holds the same demonstrations, so only rank 0's count).
pub(crate) fn prepare_pretraining<G: AllReduce + ?Sized>(
    epochs: usize,
    expert_obs: &[f32],
    expert_act: &[f32],
    normalize: Option<&mut ObsNormalizer>,
    group: &G,
) -> Result<bool, AlgoError> {
    if epochs == 0 {
        return Ok(false);
    }
    if expert_act.is_empty() {
        return Err(AlgoError::Config {
            field: "bc_epochs",
            value: epochs.to_string(),
            expected: "expert demonstrations to clone",
        });
    }
    if let Some(norm) = normalize {
        let mine = if group.rank() == 0 { expert_obs } else { &[] };
        for rows in group.gather(mine) {
            norm.update(&rows);
        }
    }
    Ok(true)
}

/// The standalone behavioural-cloning baseline's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BcConfig {
    /// Seed (network initialisation, shuffling, evaluation resets).
    pub seed: u64,
    /// Expert trajectories used (the first N of the demonstration file) (4).
    pub demos: usize,
    /// Epochs over the demonstrations (200).
    pub epochs: usize,
    /// Adam learning rate (1e-3).
    pub lr: f64,
    /// Minibatch size (128).
    pub minibatch: usize,
    /// Policy hidden widths (100, 100: GAIL's policy, whose mean is cloned).
    pub hidden: Vec<usize>,
    /// Hidden activation (tanh).
    pub activation: crate::nn::Activation,
    /// Normalise observations with the demonstrations' statistics (true).
    pub normalize_obs: bool,
    /// Evaluate every this many epochs (20).
    pub eval_every: usize,
    /// Evaluation episodes (10).
    pub eval_episodes: usize,
    /// Write TensorBoard event files into `<run_dir>/tb/` (true; step = epoch).
    pub tensorboard: bool,
}

impl Default for BcConfig {
    fn default() -> Self {
        // GAIL's policy (`GailConfig`'s `policy_hidden`, `activation`, `minibatch`, `bc_lr`).
        Self {
            seed: 0,
            demos: 4,
            epochs: 200,
            lr: 1e-3,
            minibatch: 128,
            hidden: vec![100, 100],
            activation: crate::nn::Activation::Tanh,
            normalize_obs: true,
            eval_every: 20,
            eval_episodes: 10,
            tensorboard: true,
        }
    }
}

impl BcConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`AlgoError::Config`] naming the first bad field.
    pub fn validate(&self) -> Result<(), AlgoError> {
        for (field, v) in [
            ("demos", self.demos),
            ("epochs", self.epochs),
            ("minibatch", self.minibatch),
            ("eval_every", self.eval_every),
            ("eval_episodes", self.eval_episodes),
        ] {
            if v == 0 {
                return Err(AlgoError::Config {
                    field,
                    value: v.to_string(),
                    expected: "at least 1",
                });
            }
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(AlgoError::Config {
                field: "lr",
                value: self.lr.to_string(),
                expected: "a finite value > 0",
            });
        }
        if self.hidden.contains(&0) {
            return Err(AlgoError::Config {
                field: "hidden",
                value: format!("{:?}", self.hidden),
                expected: "widths of at least 1",
            });
        }
        Ok(())
    }
}

/// What [`train_bc`] produced.
#[derive(Debug, Clone, PartialEq)]
pub struct BcReport {
    /// `(epoch, mean eval return)` per evaluation.
    pub evaluations: Vec<(usize, f64)>,
    /// Each epoch's training loss.
    pub losses: Vec<f64>,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// The run directory.
    pub run_dir: PathBuf,
}

/// Trains the behavioural-cloning baseline: the mean of a [`GaussianPolicy`] regressed onto the
/// first `cfg.demos` expert trajectories, evaluated (mean action, clipped) every
/// `cfg.eval_every` epochs on `env`. BC never interacts while learning, so `eval.csv` reports
/// `interactions = 0` for every row (the epoch is in `metrics.csv`).
///
/// Writes `config.json`, `metrics.csv` (`epoch,loss,eval_return,wall_seconds`), `eval.csv`
/// (`seed,interactions,episode,return,length,epoch`), `policy.{mpk,json}` and `obs_norm.json`
/// (final), `policy_best.{mpk,json}` and `obs_norm_best.json` (best evaluation).
///
/// # Errors
/// [`AlgoError`] for bad configs, mismatched demonstrations, env or file failures;
/// [`AlgoError::RunExists`] when `run_dir` already holds a run (replace it explicitly with
/// [`crate::run::remove_run`]) and [`AlgoError::RunDirInUse`] while another process trains in it.
pub fn train_bc<B: AutodiffBackend>(
    env: &mut dyn Env,
    demos: &Demonstrations,
    cfg: BcConfig,
    run_dir: &Path,
    device: &B::Device,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<BcReport, AlgoError> {
    cfg.validate()?;
    demos.check_env(env)?;
    let obs_dim = env.observation_space().dim();
    let space = env.action_space().clone();
    let act_dim = space.dim();
    let used = demos.first(cfg.demos)?;
    let (obs, acts) = used.flat_obs_actions();
    let mut norm = ObsNormalizer::new(obs_dim);
    if cfg.normalize_obs {
        norm.stats.update(&obs);
    }
    let x = if cfg.normalize_obs {
        norm.normalized(&obs)
    } else {
        obs.clone()
    };
    // One run per directory, nothing overwritten (`run::remove_run` replaces a run).
    let _lock = crate::run::RunLock::acquire(run_dir)?;
    crate::run::ensure_no_run(run_dir)?;
    let cfg_json = serde_json::to_string_pretty(&cfg).map_err(|e| io_err(run_dir, e))?;
    write_atomic(&run_dir.join("config.json"), cfg_json.as_bytes())?;
    crate::run::RunInfo::new("bc", &env.spec().id.clone(), cfg.seed, 1, 0, Some(&used))?
        .with_random_return(env.spec().random_return)
        .with_parallelism(1, 1)
        .save(run_dir)?;
    const HEADER: &str = "epoch,loss,eval_return,wall_seconds";
    let mut metrics = create_csv(run_dir, "metrics.csv", HEADER)?;
    let mut tb =
        crate::run::tensorboard::TbLog::create_if(cfg.tensorboard, run_dir, HEADER, "epoch")?;
    let mut eval_csv = create_csv(
        run_dir,
        "eval.csv",
        "seed,interactions,episode,return,length,epoch",
    )?;
    let mut rng = StdRng::seed_from_u64(cfg.seed ^ 0x6a11_6a11);
    let mut policy = GaussianPolicy::<B>::with_rng(
        &GaussianPolicy::<B>::config(obs_dim, act_dim, &cfg.hidden, cfg.activation),
        0.0,
        device,
        &mut rng,
    );
    let start = Instant::now();
    let mut report = BcReport {
        evaluations: Vec::new(),
        losses: Vec::new(),
        seconds: 0.0,
        run_dir: run_dir.to_path_buf(),
    };
    // The policy (final, or best evaluation with suffix "_best") and its normaliser.
    let save = |p: &GaussianPolicy<B::InnerBackend>, suffix: &str| -> Result<(), AlgoError> {
        let stem = run_dir.join(format!("policy{suffix}"));
        crate::nn::save_policy(p, &stem, &cfg.hidden, cfg.activation, &space)?;
        crate::run::save_obs_norm(run_dir, suffix, cfg.normalize_obs.then_some(&norm))
    };
    let mut done = 0;
    let mut round = 0u64;
    while done < cfg.epochs {
        let chunk = cfg.eval_every.min(cfg.epochs - done);
        let (p, losses) = behavioural_cloning(
            policy,
            &x,
            &acts,
            (obs_dim, act_dim),
            chunk,
            cfg.lr,
            cfg.minibatch,
            cfg.seed.wrapping_add(done as u64),
            &Single,
            device,
        )?;
        policy = p;
        done += chunk;
        let acting = policy.valid();
        let act = |o: &[f32]| {
            let o = if cfg.normalize_obs {
                norm.normalized(o)
            } else {
                o.to_vec()
            };
            let mut a = values(acting.mean(tensor2(&o, obs_dim, device)));
            space.clip(&mut a);
            a
        };
        let seed = cfg.seed.wrapping_add(10_000_000 + round);
        round += 1;
        let episodes = crate::run::eval_episodes(env, &mut { act }, cfg.eval_episodes, seed)?;
        for (k, (ret, len)) in episodes.iter().enumerate() {
            eval_csv.row(format_args!("{},0,{k},{ret},{len},{done}", cfg.seed))?;
        }
        let mean = episodes.iter().map(|e| e.0).sum::<f64>() / episodes.len().max(1) as f64;
        let wall = start.elapsed().as_secs_f64();
        for (i, l) in losses.iter().enumerate() {
            let epoch = done - chunk + i + 1;
            let eval = if epoch == done {
                mean.to_string()
            } else {
                String::new()
            };
            let row = format!("{epoch},{l},{eval},{wall:.3}");
            metrics.row(format_args!("{row}"))?;
            if let Some(tb) = tb.as_mut() {
                tb.metrics_row(&row)?;
            }
        }
        if let Some(tb) = tb.as_mut() {
            let eps: Vec<(f64, f64)> = episodes.iter().map(|e| (e.0, e.1 as f64)).collect();
            tb.evaluation(done, &eps)?;
            tb.flush()?;
        }
        eval_csv.flush()?;
        metrics.flush()?;
        report.losses.extend(losses);
        if report.evaluations.iter().all(|e| mean > e.1) {
            save(&acting, "_best")?;
        }
        report.evaluations.push((done, mean));
        progress(&Progress {
            interactions: 0,
            total: 0,
            last_eval: Some(mean),
            wall_seconds: wall,
            eta_seconds: wall / done as f64 * (cfg.epochs - done) as f64,
            evaluated: true,
        });
    }
    save(&policy.valid(), "")?;
    report.seconds = start.elapsed().as_secs_f64();
    Ok(report)
}

use std::time::Instant;
