//! Learners of `sam` and the building blocks they share.
//!
//! - Networks: [`Mlp`] + [`MlpConfig`] (widths, [`Activation`], optional layer norm after the
//!   activation, output activation, [`Init`]), with an explicit input-gradient pass
//!   ([`Mlp::input_gradient`]) for gradient penalties; [`DeterministicActor`], [`QNetwork`].
//! - Optimisation: [`adam`] (epsilon 1e-8), [`FlatGrads`] (flat gradient vectors for worker
//!   averaging and global-norm clipping), [`polyak_update`].
//! - Normalisation: [`RunningMeanStd`] (mergeable), [`ObsNormalizer`], [`PopArt`].
//! - Exploration: [`GaussianNoise`], [`OuNoise`], [`AdaptiveParamNoise`].
//! - Gradient penalty: [`gradient_penalty`].
//! - The expert trainer [`Td3`] / [`train_td3`].
//!
//! Everything is generic over burn's backend; [`Cpu`] is the default CPU backend (burn-flex,
//! or ndarray without the `flex` feature) and [`CpuAutodiff`] its autodiff decorator.
//!
//! # Example
//! ```
//! use sam_algos::{Cpu, Mlp, MlpConfig, Activation};
//! use burn::tensor::Tensor;
//! let device = Default::default();
//! let net: Mlp<Cpu> = MlpConfig::new(3, vec![8, 8], 2)
//!     .with_activation(Activation::LeakyRelu(0.2))
//!     .with_layer_norm(true)
//!     .init(&device);
//! let y = net.forward(Tensor::zeros([5, 3], &device));
//! assert_eq!(y.dims(), [5, 2]);
//! ```
#![warn(missing_docs)]

mod adversarial;
mod bc;
mod checkpoint;
mod error;
mod files;
mod gail;
mod gail_run;
mod gaussian;
mod gp;
mod modules;
mod nn;
mod noise;
mod normalize;
mod optim;
mod run_info;
mod run_loop;
mod runner;
pub mod sam;
mod td3;
mod trained;
mod trpo;
mod workers;

pub use adversarial::{
    DiscPart, DiscStats, DiscTraining, Discriminator, EnvReward, ExpertRows, FixedReward,
    RewardKind, RewardLearner, RewardScorer, RewardSource, StandardReward, StandardScorer,
};
pub use bc::{BcConfig, BcReport, behavioural_cloning, train_bc};
pub use error::AlgoError;
pub use files::load_config;
pub use gail::{
    GailConfig, GailParts, GailRollout, GailStats, GailValue, GailWorker, PolicyOptimizer,
    SampledAction,
};
pub use gail_run::{GailReport, resume_gail, train_gail};
pub use gaussian::{GaussianPolicy, PolicySpec, ValueNet, load_policy, save_policy};
pub use gp::{GpNorm, gradient_penalty, gradient_penalty_grouped};
pub use modules::{DeterministicActor, QNetwork, TwinQ, tensor2, values};
pub use nn::{Activation, Init, LAYER_NORM_EPS, Mlp, MlpConfig, MlpTrace};
pub use noise::{AdaptiveParamNoise, GaussianNoise, OuNoise, perturb_mlp};
pub use normalize::{ObsNormalizer, PopArt, RunningMeanStd};
pub use optim::{
    FlatGrads, ParamLayout, adam, apply_averaged, copy_params, flat_params, polyak_update,
    set_flat_params, step_clipped,
};
pub use run_info::{ExpertInfo, RunInfo};
pub use run_loop::{Progress, RunReport};
pub use sam::{
    Collector, SamActor, SamConfig, SamCritic, SamLearner, SamNetworks, SamParts, SamReport,
    SamStats, resume_sam, train_sam,
};
pub use sam_core;
pub use td3::{
    ActorSpec, Td3, Td3Config, Td3Report, Td3Stats, evaluate, load_actor, save_actor, train_td3,
};
pub use trained::{Saved, TrainedPolicy};
pub use trpo::{
    LineSearch, backtracking_line_search, conjugate_gradient, fisher_vector_product,
    trust_region_step,
};
pub use workers::{AllReduce, GroupAborted, Single, ThreadGroup};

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

/// Runs `f` inside a one-thread rayon pool: burn's CPU backends hand every op to rayon, and for
/// networks this small the hand-offs cost more than they save (3-7x slower, burn-notes).
///
/// # Errors
/// [`AlgoError::Io`] if the pool cannot be built.
pub fn single_threaded<T: Send>(f: impl FnOnce() -> T + Send) -> Result<T, AlgoError> {
    in_pool(1, f)
}

/// Runs `f` inside a rayon pool of `threads` threads (see [`single_threaded`]).
///
/// # Errors
/// [`AlgoError::Io`] if the pool cannot be built.
pub fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> Result<T, AlgoError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| AlgoError::Io {
            path: "rayon pool".into(),
            message: e.to_string(),
        })?;
    Ok(pool.install(f))
}
