//! The learners' seams, used the way a crate depending on `sam` would: a critic, a reward model
//! and a value function defined here (nowhere in the library) against the public traits, trained
//! through the public entry points on InvertedPendulum.
//!
//! - SAM through the run layer (`train_sam_with`) with a twin-Q critic that takes the minimum of
//!   its heads and a hand-written reward (uprightness `1 - theta^2`, which never looks at the
//!   environment's reward), within the budget of the library's own env-reward test (2
//!   collectors, 1 600 interactions); and with a learned logistic reward of its own, killed and
//!   resumed bit-exactly.
//! - GAIL-PPO through the run layer (`train_gail_with`) imitating four demonstrations with a
//!   value function of burn `Linear` layers.

use burn::module::{AutodiffModule, Module, Param};
use burn::nn::Linear;
use burn::optim::{Adam, AdamConfig, GradientsParams, adaptor::OptimizerAdaptor};
use burn::tensor::backend::AutodiffBackend;
use burn::tensor::{Tensor, TensorData, activation, backend::Backend};
use rand::{Rng, SeedableRng, rngs::StdRng};
use sam::algos::adversarial::{DiscPart, DiscStats, DiscTraining, FixedReward, RewardLearner};
use sam::algos::gail::{GailParts, GailPartsContext, PolicyOptimizer, train_gail_with};
use sam::algos::nn::{Activation, Init, QNetwork, load_actor};
use sam::algos::optim::{apply_averaged, broadcast_module, flat_params};
use sam::algos::parallel::AllReduce;
use sam::algos::records::{StateReader, StateWriter};
use sam::algos::run::evaluate;
use sam::algos::sam::{PartsContext, SamParts, resume_sam_with, train_sam_with};
use sam::algos::{AlgoError, Cpu, CpuAutodiff, GailConfig, SamConfig, Saved, TrainedPolicy};
use sam::core::{Actor, Critic, Env, RewardModel, Transitions, ValueFunction};
use sam::data::Demonstrations;
use std::path::{Path, PathBuf};

type B = CpuAutodiff;

/// Clipped double-Q as a user would write it: two Q networks, the smaller value.
#[derive(Module, Debug)]
struct MinOfTwo<B: Backend> {
    q1: QNetwork<B>,
    q2: QNetwork<B>,
}

impl<B: Backend> Critic<B> for MinOfTwo<B> {
    fn q_value(&self, obs: Tensor<B, 2>, action: Tensor<B, 2>) -> Tensor<B, 2> {
        let a = self.q1.q_value(obs.clone(), action.clone());
        a.min_pair(self.q2.q_value(obs, action))
    }

    fn rescale_output(self, old: (f64, f64), new: (f64, f64)) -> Self {
        Self {
            q1: self.q1.rescale_output(old, new),
            q2: self.q2.rescale_output(old, new),
        }
    }

    fn weight_penalty(&self) -> Option<Tensor<B, 1>> {
        Some(self.q1.weight_penalty()? + self.q2.weight_penalty()?)
    }
}

/// A reward of the state alone: `1 - theta^2` for the pole angle `theta` (observation 1).
#[derive(Debug, Clone, Copy)]
struct Uprightness;

impl<B: Backend> RewardModel<B> for Uprightness {
    fn reward(&self, t: &Transitions<B>) -> Tensor<B, 2> {
        let theta = t.obs.clone().slice([0..t.obs.dims()[0], 1..2]);
        theta.powi_scalar(2).neg().add_scalar(1.0)
    }
}

/// A tanh MLP value function of burn `Linear` layers, initialised from our own generator.
#[derive(Module, Debug)]
struct LinearValue<B: Backend> {
    hidden: Vec<Linear<B>>,
    out: Linear<B>,
}

fn linear<B: Backend>(d_in: usize, d_out: usize, rng: &mut StdRng, dev: &B::Device) -> Linear<B> {
    let bound = 1.0 / (d_in as f32).sqrt();
    let w: Vec<f32> = (0..d_in * d_out)
        .map(|_| rng.random_range(-bound..bound))
        .collect();
    Linear {
        weight: Param::from_tensor(Tensor::from_data(TensorData::new(w, [d_in, d_out]), dev)),
        bias: Some(Param::from_tensor(Tensor::zeros([d_out], dev))),
    }
}

impl<B: Backend> LinearValue<B> {
    fn new(obs_dim: usize, seed: u64, dev: &B::Device) -> Self {
        let mut rng = StdRng::seed_from_u64(seed);
        Self {
            hidden: vec![
                linear(obs_dim, 64, &mut rng, dev),
                linear(64, 64, &mut rng, dev),
            ],
            out: linear(64, 1, &mut rng, dev),
        }
    }
}

impl<B: Backend> ValueFunction<B> for LinearValue<B> {
    fn value(&self, obs: Tensor<B, 2>) -> Tensor<B, 2> {
        let x = self
            .hidden
            .iter()
            .fold(obs, |x, l| activation::tanh(l.forward(x)));
        self.out.forward(x)
    }
}

/// The library's [`QNetwork`] head as a user builds one: same architecture as the paper's
/// critic, its own generator.
fn head(ctx: &PartsContext<'_, B>, rng: &mut StdRng) -> QNetwork<B> {
    QNetwork::with_rng(
        ctx.net_obs_dim(),
        ctx.action_space.dim(),
        &ctx.cfg.critic_hidden,
        Activation::LeakyRelu(ctx.cfg.leaky_slope),
        ctx.cfg.layer_norm,
        Init::HeNormal,
        ctx.device,
        rng,
    )
}

/// The user critic: two heads from a generator of the run's seed (every learner thread and
/// every resume builds the same values).
fn min_of_two(ctx: &PartsContext<'_, B>) -> MinOfTwo<B> {
    let mut rng = StdRng::seed_from_u64(ctx.cfg.seed ^ 0x2);
    MinOfTwo {
        q1: head(ctx, &mut rng),
        q2: head(ctx, &mut rng),
    }
}

/// A learned reward of the user's: a logistic discriminator `D = sigmoid(w . [s, a] + b)`
/// (one burn `Linear`), trained with its own Adam on the logistic loss (expert = 1), scored as
/// `-log(1 - D)` = `softplus(logit)`.
#[derive(Module, Debug)]
struct Logistic<B: Backend> {
    lin: Linear<B>,
}

impl<B: Backend> Logistic<B> {
    fn logits(&self, obs: Tensor<B, 2>, act: Tensor<B, 2>) -> Tensor<B, 2> {
        self.lin.forward(Tensor::cat(vec![obs, act], 1))
    }
}

impl<B: Backend> RewardModel<B> for Logistic<B> {
    fn reward(&self, t: &Transitions<B>) -> Tensor<B, 2> {
        activation::softplus(self.logits(t.obs.clone(), t.action.clone()), 1.0)
    }
}

struct LogisticReward {
    d: Logistic<B>,
    opt: OptimizerAdaptor<Adam, Logistic<B>, B>,
    obs_dim: usize,
    act_dim: usize,
    /// Training steps so far (saved with the state: a counter the resumed run must continue).
    steps: u64,
}

impl LogisticReward {
    fn new(ctx: &PartsContext<'_, B>) -> Self {
        let mut rng = StdRng::seed_from_u64(ctx.cfg.seed ^ 0x3);
        let (obs_dim, act_dim) = (ctx.net_obs_dim(), ctx.action_space.dim());
        Self {
            d: Logistic {
                lin: linear(obs_dim + act_dim, 1, &mut rng, ctx.device),
            },
            opt: AdamConfig::new().init(),
            obs_dim,
            act_dim,
            steps: 0,
        }
    }
}

impl RewardLearner<B> for LogisticReward {
    type Scorer = Logistic<<B as AutodiffBackend>::InnerBackend>;

    fn scorer(&self) -> Self::Scorer {
        self.d.valid()
    }

    fn is_learned(&self) -> bool {
        true
    }

    fn train<G: AllReduce + ?Sized, Q: Rng + ?Sized>(
        &mut self,
        parts: &mut [DiscPart<'_, Q>],
        cfg: &DiscTraining,
        group: &G,
        _update_index: usize,
        device: &<B as burn::tensor::backend::BackendTypes>::Device,
    ) -> Result<DiscStats, AlgoError> {
        let (mut obs, mut act, mut label) = (Vec::new(), Vec::new(), Vec::new());
        for p in parts.iter() {
            for (o, a, y) in [
                (p.policy_obs, p.policy_act, 0.0),
                (p.expert_obs, p.expert_act, 1.0),
            ] {
                obs.extend_from_slice(o);
                act.extend_from_slice(a);
                label.extend(std::iter::repeat_n(y, o.len() / self.obs_dim));
            }
        }
        let n = label.len();
        let t =
            |v: Vec<f32>, d: usize| Tensor::<B, 2>::from_data(TensorData::new(v, [n, d]), device);
        let (o, a, y) = (t(obs, self.obs_dim), t(act, self.act_dim), t(label, 1));
        let logits = self.d.logits(o, a);
        let loss = (activation::softplus(logits.clone(), 1.0) - logits * y).mean();
        let value = f64::from(loss.clone().into_scalar());
        let grads = GradientsParams::from_grads(loss.backward(), &self.d);
        self.d = apply_averaged(
            &mut self.opt,
            cfg.lr,
            self.d.clone(),
            &grads,
            cfg.clip_norm,
            group,
            device,
        );
        self.steps += 1;
        Ok(DiscStats {
            loss: value,
            ..DiscStats::default()
        })
    }

    fn broadcast<G: AllReduce + ?Sized>(&mut self, group: &G) {
        self.d = broadcast_module(group, self.d.clone());
    }

    fn save_state(&self, out: &StateWriter<'_>) -> Result<(), AlgoError> {
        out.write_module("logistic.mpk", &self.d)?;
        out.write_optimizer::<B, Logistic<B>, _>("logistic_opt.mpk", &self.opt)?;
        out.write_value("logistic_steps.msgpack", &self.steps)
    }

    fn load_state(
        &mut self,
        input: &StateReader<'_>,
        device: &<B as burn::tensor::backend::BackendTypes>::Device,
    ) -> Result<(), AlgoError> {
        self.d = input.read_module("logistic.mpk", self.d.clone(), device)?;
        self.opt = input.read_optimizer::<B, Logistic<B>, _>(
            "logistic_opt.mpk",
            self.opt.clone(),
            device,
        )?;
        self.steps = input.read_value("logistic_steps.msgpack")?;
        Ok(())
    }
}

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("sam-custom-parts-{name}-{}", std::process::id()))
}

fn ip_env(rank: usize) -> Result<Box<dyn Env>, AlgoError> {
    sam::env_factory("InvertedPendulum-v5")(rank)
}

fn ip_demos() -> Demonstrations {
    Demonstrations::load(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("data/demos/InvertedPendulum-v5.npz"),
    )
    .unwrap()
}

/// Mean return per evaluation round of a run directory's `eval.csv`
/// (`seed,interactions,episode,return,length`), as `(interactions, mean)`.
fn eval_means(dir: &Path) -> Vec<(usize, f64)> {
    let text = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    let mut rounds: Vec<(usize, f64, usize)> = Vec::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (at, ret): (usize, f64) = (f[1].parse().unwrap(), f[3].parse().unwrap());
        match rounds.last_mut() {
            Some(r) if r.0 == at => {
                r.1 += ret;
                r.2 += 1;
            }
            _ => rounds.push((at, ret, 1)),
        }
    }
    rounds
        .into_iter()
        .map(|(at, s, n)| (at, s / n as f64))
        .collect()
}

/// SAM through the public entry point with a user critic (the twin-Q minimum) and a user reward
/// that needs no demonstrations (uprightness), within the budget of the library's own
/// env-reward test (2 collectors, 1 600 interactions): the run layer writes its run directory
/// and the policy learns to balance.
///
/// Measured (2 collectors, evaluations every 200 interactions): with this seed 1000 reached
/// within the budget (see the assertion's message for the evaluations).
#[test]
fn sam_trains_with_a_user_twin_critic_and_a_user_reward_through_the_run_layer() {
    let cfg = SamConfig {
        workers: 2,
        interactions: 1600,
        eval_every: 25,
        eval_episodes: 2,
        ..SamConfig::default()
    };
    let dir = tmp("upright");
    let parts = |ctx: &PartsContext<'_, B>| {
        let paper = ctx.paper_parts();
        Ok(SamParts {
            actor: paper.actor,
            critic: min_of_two(ctx),
            reward: FixedReward(Uprightness),
        })
    };
    train_sam_with::<B, _, _, _, _, _>(
        parts,
        ip_env,
        None,
        cfg,
        &dir,
        &Default::default(),
        &|_| {},
    )
    .unwrap();
    let evals = eval_means(&dir);
    eprintln!("evaluations {evals:?}");
    let best = evals.iter().map(|e| e.1).fold(f64::MIN, f64::max);
    assert!(best >= 900.0, "evaluations {evals:?}");
    // The library loads the policy back from the run directory.
    let mut policy = TrainedPolicy::<Cpu>::load(&dir, Saved::Final, &Default::default()).unwrap();
    let mut env = sam::envs::make("InvertedPendulum-v5").unwrap();
    let ret = evaluate(&mut env, &mut |o| policy.act(o).unwrap(), 1, 99).unwrap();
    assert!(ret[0].0.is_finite());
    std::fs::remove_dir_all(&dir).ok();
}

/// A user critic and a user *learned* reward through `train_sam_with`: the run directory has
/// the usual files and TensorBoard events, the reward's files are in every checkpoint, and a
/// run resumed from its middle checkpoint ends byte-identical to the uninterrupted one.
#[test]
fn a_user_critic_and_learned_reward_checkpoint_and_resume_bit_exactly() {
    let cfg = SamConfig {
        workers: 2,
        seed: 5,
        interactions: 2 * 4 * 8, // 8 iterations
        train_steps: 2,
        buffer_size: 500,
        nstep: 5,
        eval_every: 3,
        eval_episodes: 2,
        param_noise_adapt_every: 3,
        checkpoint_every: 4,
        keep_checkpoints: 2,
        ..SamConfig::default()
    };
    let parts = |ctx: &PartsContext<'_, B>| {
        let paper = ctx.paper_parts();
        Ok(SamParts {
            actor: paper.actor,
            critic: min_of_two(ctx),
            reward: LogisticReward::new(ctx),
        })
    };
    let demos = ip_demos();
    let dev = Default::default();
    let (a, b) = (tmp("learned-a"), tmp("learned-b"));
    for d in [&a, &b] {
        std::fs::remove_dir_all(d).ok();
        train_sam_with::<B, _, _, _, _, _>(
            parts,
            ip_env,
            Some(&demos),
            cfg.clone(),
            d,
            &dev,
            &|_| {},
        )
        .unwrap();
    }
    for f in [
        "config.json",
        "run.json",
        "metrics.csv",
        "eval.csv",
        "actor.mpk",
        "actor.json",
        "obs_norm.json",
        "actor_best.mpk",
    ] {
        assert!(a.join(f).is_file(), "{f} missing");
    }
    let tb: Vec<_> = std::fs::read_dir(a.join("tb")).unwrap().collect();
    assert!(!tb.is_empty(), "TensorBoard events written");
    let ck = b.join("checkpoints");
    let mid = ck.join("iter-000000004");
    assert!(
        mid.join("learner-logistic.mpk").is_file()
            && mid.join("learner-logistic_opt.mpk").is_file()
    );
    // Kill after the middle checkpoint: the later one and the final policy are gone.
    std::fs::remove_dir_all(ck.join("iter-000000008")).unwrap();
    std::fs::remove_file(b.join("actor.mpk")).unwrap();
    resume_sam_with::<B, _, _, _, _, _>(parts, ip_env, Some(&demos), &b, None, &dev, &|_| {})
        .unwrap();
    let read = |d: &Path, f: &str| std::fs::read(d.join(f)).unwrap();
    assert_eq!(read(&a, "eval.csv"), read(&b, "eval.csv"));
    // burn gives every parameter a random id in the record: compare the values.
    let actor = |d: &Path| {
        let (actor, _) = load_actor::<Cpu>(&d.join("actor"), &dev).unwrap();
        flat_params(&actor)
    };
    assert!(actor(&a) == actor(&b), "final actor identical");
    let losses = |d: &Path| -> Vec<String> {
        let text = String::from_utf8(read(d, "metrics.csv")).unwrap();
        // Everything but the wall-clock columns (2: wall_seconds; the last two: speeds).
        text.lines()
            .map(|l| {
                let mut f: Vec<&str> = l.split(',').collect();
                f.remove(2);
                f.truncate(f.len() - 2);
                f.join(",")
            })
            .collect()
    };
    assert_eq!(losses(&a), losses(&b));
    for d in [a, b] {
        std::fs::remove_dir_all(d).ok();
    }
}

/// GAIL-PPO (1 worker) through the run layer (`train_gail_with`) with the library's policy and
/// discriminator and the user's value function, evaluated after every iteration; the
/// evaluations `(interactions, mean return)` from the run's `eval.csv`.
fn gail_with_user_value(seed: u64, interactions_budget: usize) -> Vec<(usize, f64)> {
    let cfg = GailConfig {
        workers: 1,
        seed,
        interactions: interactions_budget,
        optimizer: PolicyOptimizer::Ppo,
        eval_every: 1,
        eval_episodes: 2,
        ..GailConfig::default()
    };
    let dir = tmp(&format!("gail-value-{seed}"));
    std::fs::remove_dir_all(&dir).ok();
    let parts = |ctx: &GailPartsContext<'_, B>| {
        let paper = ctx.paper_parts();
        Ok(GailParts {
            policy: paper.policy,
            value: LinearValue::<B>::new(ctx.obs_dim, ctx.cfg.seed, ctx.device),
            reward: paper.reward,
        })
    };
    let demos = ip_demos();
    train_gail_with::<B, _, _, _, _>(
        parts,
        ip_env,
        Some(&demos),
        cfg,
        &dir,
        &Default::default(),
        &|_| {},
    )
    .unwrap();
    let evals = eval_means(&dir);
    std::fs::remove_dir_all(&dir).ok();
    evals
}

/// Measured (evaluations every iteration, 3 072 interactions): with this seed 1000 first at
/// 9 216 and at every evaluation after; seeds 0, 2 and 3 first at 9 216, 12 288 and 9 216.
#[test]
fn gail_trains_with_a_user_value_function() {
    let evals = gail_with_user_value(1, 30_720);
    eprintln!("evaluations {evals:?}");
    let best = evals.iter().map(|e| e.1).fold(f64::MIN, f64::max);
    assert!(best >= 900.0, "evaluations {evals:?}");
}
