//! Networks: the [`Mlp`] building block and the actor, critic, Gaussian policy and value
//! network made of it, with their save/load functions and tensor helpers.
//!
//! - [`Mlp`] + [`MlpConfig`] (widths, [`Activation`], optional layer norm after the activation,
//!   output activation, [`Init`]), with an explicit input-gradient pass
//!   ([`Mlp::input_gradient`]) for gradient penalties and a forward-mode [`Mlp::jvp`] for TRPO.
//! - SAM's [`DeterministicActor`] and [`QNetwork`] (TD3's [`TwinQ`]); [`save_actor`] /
//!   [`load_actor`] with an [`ActorSpec`].
//! - GAIL's and BC's [`GaussianPolicy`] and [`ValueNet`]; [`save_policy`] / [`load_policy`].
//! - [`tensor2`] / [`values`]: flat rows to tensors and back.
//!
//! # Example
//! ```
//! use sam_algos::Cpu;
//! use sam_algos::nn::{Activation, Mlp, MlpConfig};
//! use burn::tensor::Tensor;
//! let device = Default::default();
//! let net: Mlp<Cpu> = MlpConfig::new(3, vec![8, 8], 2)
//!     .with_activation(Activation::LeakyRelu(0.2))
//!     .with_layer_norm(true)
//!     .init(&device);
//! let y = net.forward(Tensor::zeros([5, 3], &device));
//! assert_eq!(y.dims(), [5, 2]);
//! ```

mod actor_critic;
mod gaussian;
mod mlp;

pub(crate) use actor_critic::gather_rows;
pub use actor_critic::{
    ActorSpec, DeterministicActor, QNetwork, TwinQ, load_actor, save_actor, tensor2, values,
};
pub use gaussian::{GaussianPolicy, PolicySpec, ValueNet, load_policy, save_policy};
pub use mlp::{Activation, Init, LAYER_NORM_EPS, Mlp, MlpConfig, MlpTrace, perturb_mlp};
