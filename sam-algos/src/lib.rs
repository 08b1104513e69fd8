//! The learners of `sam`: **SAM** (Blondé & Kalousis, AISTATS 2019), an off-policy adversarial
//! imitation learner; its baseline **GAIL** with TRPO or PPO; **behavioural cloning**; and the TD3
//! trainer that made the shipped experts.
//!
//! Start from a config and its `train_*` function: [`SamConfig`] + [`train_sam`] /
//! [`resume_sam`], [`GailConfig`] + [`train_gail`] / [`resume_gail`], [`BcConfig`] +
//! [`train_bc`], [`Td3Config`] + [`train_td3`]. Every config's `Default` is the paper's setting;
//! every run writes a run directory (`config.json`, `run.json`, `metrics.csv`, `eval.csv`,
//! checkpoints, the final and best policies) that [`TrainedPolicy`] loads back.
//!
//! The pieces, one module per concern (dependencies run one way: building blocks, then
//! adversarial pieces, then learners, which use the run infrastructure):
//!
//! | module | what it holds |
//! | --- | --- |
//! | [`nn`] | `Mlp`, SAM's actor and critic, GAIL's Gaussian policy and value network |
//! | [`optim`] | Adam, flat gradients (averaging, clipping), Polyak averaging |
//! | [`normalize`] | running statistics, observation normaliser, Pop-Art |
//! | [`noise`] | Gaussian, Ornstein-Uhlenbeck and adaptive parameter noise |
//! | [`adversarial`] | the discriminator, its reward variants and gradient penalty, the reward seam |
//! | [`sam`] | SAM: config, collectors, the learner (generic over actor, critic, reward), runs |
//! | [`gail`] | GAIL: config, worker (generic over value function, reward), TRPO, runs |
//! | [`bc`] | behavioural cloning (pre-training and baseline) |
//! | [`td3`] | the TD3 expert trainer |
//! | [`run`] | run directories, evaluation, checkpoints, trained policies |
//! | [`parallel`] | the collective seam (`AllReduce`), thread groups, rayon pools |
//!
//! The learners are generic over `sam_core`'s traits: SAM's [`sam::SamLearner`] over any actor
//! ([`sam::SamActor`]), critic ([`sam::SamCritic`]) and reward
//! ([`adversarial::RewardLearner`]); GAIL's [`gail::GailWorker`] over any value function and
//! reward; [`bc::behavioural_cloning`] over any `Policy`.
//!
//! # Example
//!
//! SAM, GAIL and BC imitating a scripted expert on a point mass (the tasks of the paper are in
//! `sam-envs`; `cargo run --release --example hopper_sam` runs one).
//! ```
//! use sam_algos::{AlgoError, BcConfig, CpuAutodiff, GailConfig, SamConfig};
//! use sam_algos::{train_bc, train_gail, train_sam};
//! use sam_core::{Env, TimeLimit, testing::PointEnv};
//!
//! // A point mass to bring to the origin, in 50-step episodes.
//! let point = || TimeLimit::new(PointEnv::new(), 50);
//! // Four demonstrations of a proportional controller.
//! let mut expert = |o: &[f32]| vec![(-2.0 * o[0] - 3.0 * o[1]).clamp(-1.0, 1.0)];
//! let demos = sam_data::record(&mut point(), &mut expert, 4, 0)?;
//! let make = |_rank: usize| -> Result<Box<dyn Env>, AlgoError> { Ok(Box::new(point())) };
//! let dir = std::env::temp_dir().join(format!("sam-algos-doc-{}", std::process::id()));
//! let device = Default::default();
//!
//! // SAM with the paper's settings, on a tiny budget.
//! let sam = SamConfig { workers: 2, interactions: 64, eval_every: 4, eval_episodes: 1,
//!                       ..SamConfig::default() };
//! let report = train_sam::<CpuAutodiff, _>(make, Some(&demos), sam, &dir.join("sam"),
//!                                          &device, &|_| {})?;
//! assert_eq!(report.interactions, 64);
//!
//! // GAIL (TRPO by default) and BC from the same demonstrations.
//! let gail = GailConfig { workers: 1, rollout_steps: 64, g_steps: 1, interactions: 128,
//!                         eval_episodes: 1, ..GailConfig::default() };
//! train_gail::<CpuAutodiff, _>(make, Some(&demos), gail, &dir.join("gail"), &device, &|_| {})?;
//! let bc = BcConfig { epochs: 2, eval_every: 1, eval_episodes: 1, ..BcConfig::default() };
//! train_bc::<CpuAutodiff>(&mut point(), &demos, bc, &dir.join("bc"), &device, &|_| {})?;
//! # std::fs::remove_dir_all(&dir).ok();
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Your own pieces, the same run layer
//!
//! [`sam::train_sam_with`] takes a function that builds each learner's actor, critic and reward
//! ([`sam::SamParts`]); the run directory, logs, evaluations, checkpoints and resume are the
//! same as for the paper's pieces. Here the paper's actor and critic learn from a reward model
//! of one's own that never trains ([`adversarial::FixedReward`]): minus the squared distance to
//! the origin, scored on the batch of transitions as a tensor.
//! ```
//! use sam_algos::adversarial::FixedReward;
//! use sam_algos::sam::{PartsContext, SamParts, resume_sam_with, train_sam_with};
//! use sam_algos::{AlgoError, CpuAutodiff, SamConfig};
//! use sam_core::burn::tensor::{Tensor, backend::Backend};
//! use sam_core::{Env, RewardModel, TimeLimit, Transitions, testing::PointEnv};
//!
//! #[derive(Clone)]
//! struct Closeness;
//! impl<B: Backend> RewardModel<B> for Closeness {
//!     fn reward(&self, t: &Transitions<B>) -> Tensor<B, 2> {
//!         t.next_obs.clone().powf_scalar(2.0).sum_dim(1).neg()
//!     }
//! }
//!
//! let make = |_rank: usize| -> Result<Box<dyn Env>, AlgoError> {
//!     Ok(Box::new(TimeLimit::new(PointEnv::new(), 50)))
//! };
//! let parts = |ctx: &PartsContext<'_, CpuAutodiff>| {
//!     let paper = ctx.paper_parts();
//!     Ok(SamParts { actor: paper.actor, critic: paper.critic, reward: FixedReward(Closeness) })
//! };
//! let dir = std::env::temp_dir().join(format!("sam-algos-parts-doc-{}", std::process::id()));
//! let cfg = SamConfig { workers: 2, interactions: 64, eval_every: 4, eval_episodes: 1,
//!                       checkpoint_every: 4, ..SamConfig::default() };
//! let run = dir.join("sam");
//! let report = train_sam_with(parts, make, None, cfg, &run, &Default::default(), &|_| {})?;
//! assert_eq!(report.interactions, 64);
//! assert!(run.join("eval.csv").is_file() && run.join("actor.mpk").is_file());
//! // A longer budget continues the run from its last checkpoint.
//! let more = resume_sam_with(parts, make, None, &run, Some(96), &Default::default(), &|_| {})?;
//! assert_eq!(more.interactions, 96);
//!
//! // GAIL the same way: [`gail::train_gail_with`], here with the paper's policy and value
//! // function and the same reward model.
//! use sam_algos::gail::{GailParts, GailPartsContext, train_gail_with};
//! use sam_algos::GailConfig;
//! let gail_parts = |ctx: &GailPartsContext<'_, CpuAutodiff>| {
//!     let paper = ctx.paper_parts();
//!     Ok(GailParts { policy: paper.policy, value: paper.value, reward: FixedReward(Closeness) })
//! };
//! let gail = GailConfig { workers: 1, rollout_steps: 64, g_steps: 1, interactions: 128,
//!                         eval_episodes: 1, ..GailConfig::default() };
//! let g = train_gail_with(gail_parts, make, None, gail, &dir.join("gail"),
//!                         &Default::default(), &|_| {})?;
//! assert_eq!(g.interactions, 128);
//! # std::fs::remove_dir_all(&dir).ok();
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub mod absorbing;
pub mod adversarial;
pub mod bc;
mod error;
mod files;
#[cfg(feature = "fuzzing")]
pub mod fuzz;
pub mod gail;
#[cfg(sam_share_generics)]
mod instantiate;
mod msgpack_check;
pub mod nn;
pub mod noise;
pub mod normalize;
pub mod optim;
pub mod parallel;
pub mod records;
pub mod run;
pub mod sam;
pub mod td3;

pub use bc::{BcConfig, train_bc};
pub use error::AlgoError;
pub use files::{ConfigFormat, load_config, parse_config};
pub use gail::{GailConfig, resume_gail, train_gail};
pub use run::{RunReport, Saved, TrainedPolicy};
pub use sam::{SamConfig, resume_sam, train_sam};
pub use td3::{Td3Config, train_td3};

/// The default CPU backend: burn-flex (fastest measured for these network sizes), or ndarray
/// when the `flex` feature is off.
#[cfg(feature = "flex")]
pub type Cpu = burn::backend::Flex;
/// The default CPU backend: burn-flex (fastest measured for these network sizes), or ndarray
/// when the `flex` feature is off.
#[cfg(not(feature = "flex"))]
pub type Cpu = burn::backend::NdArray;
/// burn's ndarray backend with autodiff (the design's reference backend).
pub type NdArrayAutodiff = burn::backend::Autodiff<burn::backend::NdArray>;
/// [`Cpu`] with autodiff.
pub type CpuAutodiff = burn::backend::Autodiff<Cpu>;
