//! The learners' seams, used the way a crate depending on `sam` would: a critic, a reward model
//! and a value function defined here (nowhere in the library) against the public traits, trained
//! through the public learner APIs on InvertedPendulum.
//!
//! - SAM with a twin-Q critic that takes the minimum of its heads and a hand-written reward
//!   (uprightness `1 - theta^2`, which never looks at the environment's reward), within the
//!   budget of the library's own env-reward test (2 collectors, 1 600 interactions).
//! - GAIL-PPO imitating four demonstrations with a value function of burn `Linear` layers.

use burn::module::{Module, Param};
use burn::nn::Linear;
use burn::tensor::{Tensor, TensorData, activation, backend::Backend};
use rand::{Rng, SeedableRng, rngs::StdRng};
use sam::algos::adversarial::FixedReward;
use sam::algos::gail::{GailParts, GailWorker, PolicyOptimizer};
use sam::algos::nn::{Activation, Init, QNetwork};
use sam::algos::parallel::{Single, in_pool};
use sam::algos::sam::{Collector, SamLearner, SamNetworks, SamParts};
use sam::algos::{CpuAutodiff, GailConfig, SamConfig};
use sam::core::{Critic, Env, RewardModel, Transitions, ValueFunction};
use sam::data::Demonstrations;
use std::path::Path;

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

/// Mean return of the noise-free policy `act` over `episodes` evaluation episodes.
fn evaluate(env: &mut dyn Env, act: &dyn Fn(&[f32]) -> Vec<f32>, episodes: u64) -> f64 {
    let mut total = 0.0;
    for e in 0..episodes {
        let mut obs = env.reset(Some(10_000_000 + e)).unwrap();
        loop {
            let step = env.step(&act(&obs)).unwrap();
            total += step.reward;
            if step.done() {
                break;
            }
            obs = step.obs;
        }
    }
    total / episodes as f64
}

/// SAM's learner with a user critic and a user reward: the library's actor, the twin critic
/// (both heads from the seed's generator), and the fixed uprightness reward (no
/// demonstrations). Returns the evaluations `(interactions, mean return)`.
fn sam_with_user_parts(seed: u64) -> Vec<(usize, f64)> {
    let cfg = SamConfig {
        workers: 2,
        interactions: 1600,
        seed,
        ..SamConfig::default()
    };
    let dev = Default::default();
    let id = "InvertedPendulum-v5";
    let mut eval_env = sam::envs::make(id).unwrap();
    let obs_dim = eval_env.observation_space().dim();
    let space = eval_env.action_space().clone();
    in_pool(cfg.update_threads, || {
        let nets = SamNetworks::<B>::new(obs_dim, &space, &cfg, &dev);
        let mut rng = StdRng::seed_from_u64(seed ^ 0x2);
        let act = Activation::LeakyRelu(cfg.leaky_slope);
        let head = |rng: &mut StdRng| {
            QNetwork::with_rng(
                obs_dim,
                space.dim(),
                &cfg.critic_hidden,
                act,
                cfg.layer_norm,
                Init::HeNormal,
                &dev,
                rng,
            )
        };
        let parts = SamParts {
            actor: nets.actor,
            critic: MinOfTwo {
                q1: head(&mut rng),
                q2: head(&mut rng),
            },
            reward: FixedReward(Uprightness),
        };
        let mut learner =
            SamLearner::with_parts(parts, obs_dim, &space, None, cfg.clone(), Single, &dev)
                .unwrap();
        let mut collectors: Vec<_> = (0..cfg.workers)
            .map(|rank| {
                let env: Box<dyn Env> = Box::new(sam::envs::make(id).unwrap());
                Collector::new(rank, env, learner.policy().0, &cfg, &dev).unwrap()
            })
            .collect();
        learner.start(&mut collectors).unwrap();
        let per_iteration = cfg.workers * cfg.rollout_steps;
        let mut evals = Vec::new();
        for it in 1..=cfg.interactions / per_iteration {
            learner.collect(&mut collectors).unwrap();
            for _ in 0..cfg.train_steps {
                learner.train_step(&mut collectors).unwrap();
            }
            if it % 25 == 0 {
                let ret = evaluate(&mut eval_env, &|o| learner.act_eval(o), 2);
                evals.push((it * per_iteration, ret));
            }
        }
        evals
    })
    .unwrap()
}

/// Measured (2 collectors, evaluations every 200 interactions; build of 2026-12-18, actor loss
/// in return units): with this seed 1000 first at 1 000 and at 2 of the 3 evaluations after;
/// seeds 1, 3, 4 and 5 first reach 1000 at 1 600, 1 200, 800 and 1 200, seed 2 not within
/// 1 600 (best 90), as the library's own critic with the env reward (tests/sam_runs.rs).
#[test]
fn sam_trains_with_a_user_twin_critic_and_a_user_reward() {
    let evals = sam_with_user_parts(0);
    eprintln!("evaluations {evals:?}");
    let best = evals.iter().map(|e| e.1).fold(f64::MIN, f64::max);
    assert!(best >= 900.0, "evaluations {evals:?}");
}

/// GAIL-PPO (1 worker) with the library's policy and discriminator and the user's value
/// function, driven through `GailWorker::generator_step` / `disc_step`.
fn gail_with_user_value(seed: u64, interactions_budget: usize) -> Vec<(usize, f64)> {
    let cfg = GailConfig {
        workers: 1,
        seed,
        interactions: interactions_budget,
        optimizer: PolicyOptimizer::Ppo,
        ..GailConfig::default()
    };
    let dev = Default::default();
    let id = "InvertedPendulum-v5";
    let demos = Demonstrations::load(
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("data/demos/{id}.npz")),
    )
    .unwrap()
    .first(cfg.demos)
    .unwrap();
    let mut env = sam::envs::make(id).unwrap();
    let mut eval_env = sam::envs::make(id).unwrap();
    let obs_dim = env.observation_space().dim();
    let space = env.action_space().clone();
    let paper = GailParts::<B, _, _>::new(&cfg, obs_dim, &space, &dev);
    let parts = GailParts {
        policy: paper.policy,
        value: LinearValue::<B>::new(obs_dim, seed, &dev),
        reward: paper.reward,
    };
    let mut worker = GailWorker::with_parts(
        parts,
        cfg.clone(),
        obs_dim,
        &space,
        Some(demos.flat_obs_actions()),
        Single,
        &dev,
    )
    .unwrap();
    let mut obs = env.reset(Some(seed)).unwrap();
    let mut evals = Vec::new();
    let mut interactions = 0;
    for _ in 1..=interactions_budget / (cfg.rollout_steps * cfg.g_steps) {
        for g in 0..cfg.g_steps {
            let r = worker.generator_step(&mut env, &mut obs).unwrap();
            interactions += cfg.rollout_steps;
            if g + 1 == cfg.g_steps {
                worker.disc_step(&r).unwrap();
            }
        }
        // Evaluate the policy mean after every iteration.
        let ret = evaluate(&mut eval_env, &|o| worker.act_eval(o), 2);
        evals.push((interactions, ret));
    }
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
