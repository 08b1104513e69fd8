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
//! - [`fused`]: a hidden layer (leaky ReLU, then layer norm) as one autodiff node when training
//!   on the crate's CPU backends.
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
pub mod fused;
mod gaussian;
mod mlp;
mod tanh;

/// Loads a network record (burn's named MessagePack, full precision: what [`save_actor`],
/// [`save_policy`] and checkpoints write) into a module of the architecture of `m`: the bytes
/// are checked first ([`check_record`]), burn's decoding is guarded ([`decode_record`]) and the
/// result must fit `m` ([`check_loaded`]). `what` names the file in errors.
pub(crate) fn module_from_bytes<B: burn::tensor::backend::Backend, M: burn::module::Module<B>>(
    m: M,
    bytes: Vec<u8>,
    what: &std::path::Path,
    device: &B::Device,
) -> Result<M, crate::AlgoError> {
    use burn::record::{FullPrecisionSettings, NamedMpkBytesRecorder, Recorder};
    check_record(what, &bytes)?;
    let loaded = decode_record(what, || {
        let record = Recorder::<B>::load(
            &NamedMpkBytesRecorder::<FullPrecisionSettings>::default(),
            bytes,
            device,
        )
        .map_err(|e| crate::AlgoError::Checkpoint {
            path: what.display().to_string(),
            detail: e.to_string(),
        })?;
        Ok(m.clone().load_record(record))
    })?;
    check_loaded(&m, &loaded, what)?;
    Ok(loaded)
}

/// Checks a record's bytes before burn decodes them (`crate::msgpack_check`): burn preallocates
/// tensor shapes from declared lengths.
pub(crate) fn check_record(what: &std::path::Path, bytes: &[u8]) -> Result<(), crate::AlgoError> {
    crate::msgpack_check::check(bytes).map_err(|e| crate::AlgoError::Checkpoint {
        path: what.display().to_string(),
        detail: format!("not a network record ({e})"),
    })
}

/// Runs burn's decoding of a network or optimiser record (`what` names the file): burn panics on
/// some malformed records (a parameter id that is not valid base32, found by fuzzing) instead of
/// returning an error, so the panic is caught here and reported as the file's error.
pub(crate) fn decode_record<T>(
    what: &std::path::Path,
    decode: impl FnOnce() -> Result<T, crate::AlgoError>,
) -> Result<T, crate::AlgoError> {
    sam_core::catch_panic_quietly(decode).unwrap_or_else(|why| {
        Err(crate::AlgoError::Checkpoint {
            path: what.display().to_string(),
            detail: format!("not a network record this version can read (burn: {why})"),
        })
    })
}

/// Checks a module loaded from a record against the module it replaced: the same parameter
/// shapes (burn loads a record of another network's shape without complaint, and the first
/// forward pass would then panic) and finite values.
fn check_loaded<B: burn::tensor::backend::Backend, M: burn::module::Module<B>>(
    template: &M,
    loaded: &M,
    path: &std::path::Path,
) -> Result<(), crate::AlgoError> {
    let (want, got) = (
        crate::optim::ParamLayout::of::<B, M>(template),
        crate::optim::ParamLayout::of::<B, M>(loaded),
    );
    let bad = |detail: String| crate::AlgoError::Checkpoint {
        path: path.display().to_string(),
        detail,
    };
    if want.shapes() != got.shapes() {
        return Err(bad(format!(
            "holds a network of another shape (parameters {:?}, expected {:?}): is it the right \
             file?",
            got.shapes(),
            want.shapes()
        )));
    }
    if let Some(x) = crate::optim::flat_params(loaded)
        .into_iter()
        .find(|x| !x.is_finite())
    {
        return Err(bad(format!(
            "holds a non-finite parameter ({x}): the network it saved had diverged"
        )));
    }
    Ok(())
}

pub(crate) use actor_critic::gather_rows;
pub use actor_critic::{
    ActorSpec, DeterministicActor, QNetwork, SavePolicy, TwinQ, load_actor, load_module,
    save_actor, save_module, tensor2, values,
};
pub use gaussian::{GaussianPolicy, PolicySpec, ValueNet, load_policy, save_policy};
pub use mlp::{Activation, Init, LAYER_NORM_EPS, Mlp, MlpConfig, MlpPoint, MlpTrace, perturb_mlp};
