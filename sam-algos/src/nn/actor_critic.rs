//! The actor and critic networks, behind the sam-core traits.

use crate::AlgoError;
use crate::files::{io_err, write_atomic};
use crate::nn::Activation;
use crate::nn::{Init, Mlp, MlpConfig};
use burn::module::Module;
use burn::tensor::{Tensor, TensorData, backend::Backend};
use sam_core::{BoxSpace, Critic, PerturbablePolicy, Policy};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A deterministic actor: an [`Mlp`] with tanh output, mapped affinely onto the action box
/// (`mid + half_range * tanh(.)`; for symmetric bounds, tanh times the bound).
#[derive(Module, Debug)]
pub struct DeterministicActor<B: Backend> {
    /// The network (its output activation is tanh).
    pub net: Mlp<B>,
    /// Centre of the action box per dimension.
    pub mid: Vec<f32>,
    /// Half-width of the action box per dimension.
    pub half_range: Vec<f32>,
}

impl<B: Backend> DeterministicActor<B> {
    /// The network configuration of an actor (tanh output, `action_space.dim()` outputs).
    pub fn config(
        obs_dim: usize,
        action_space: &BoxSpace,
        hidden: &[usize],
        activation: Activation,
        layer_norm: bool,
        init: Init,
    ) -> MlpConfig {
        MlpConfig::new(obs_dim, hidden.to_vec(), action_space.dim())
            .with_activation(activation)
            .with_layer_norm(layer_norm)
            .with_output_activation(Activation::Tanh)
            .with_init(init)
    }

    /// An actor around a network whose outputs lie in `[-1, 1]`, mapped onto `action_space`.
    pub fn from_net(net: Mlp<B>, action_space: &BoxSpace) -> Self {
        let (low, high) = (action_space.low(), action_space.high());
        Self {
            net,
            mid: low.iter().zip(high).map(|(l, h)| (l + h) / 2.0).collect(),
            half_range: low.iter().zip(high).map(|(l, h)| (h - l) / 2.0).collect(),
        }
    }

    /// An actor for `obs_dim` observations and the bounded `action_space`, initialised with
    /// burn's initialisers (backend seed).
    pub fn new(
        obs_dim: usize,
        action_space: &BoxSpace,
        hidden: &[usize],
        activation: Activation,
        layer_norm: bool,
        init: Init,
        device: &B::Device,
    ) -> Self {
        let cfg = Self::config(obs_dim, action_space, hidden, activation, layer_norm, init);
        Self::from_net(cfg.init(device), action_space)
    }

    /// As [`DeterministicActor::new`], with weights drawn from `rng`.
    #[allow(clippy::too_many_arguments)]
    pub fn with_rng<R: rand::Rng + ?Sized>(
        obs_dim: usize,
        action_space: &BoxSpace,
        hidden: &[usize],
        activation: Activation,
        layer_norm: bool,
        init: Init,
        device: &B::Device,
        rng: &mut R,
    ) -> Self {
        let cfg = Self::config(obs_dim, action_space, hidden, activation, layer_norm, init);
        Self::from_net(cfg.init_with_rng(device, rng), action_space)
    }

    fn row(&self, v: &[f32], device: &B::Device) -> Tensor<B, 2> {
        Tensor::from_data(TensorData::new(v.to_vec(), [1, v.len()]), device)
    }

    /// Actions for a batch of observations.
    ///
    /// # Shapes
    /// - `obs`: `[batch, obs_dim]`; output `[batch, act_dim]`
    pub fn forward(&self, obs: Tensor<B, 2>) -> Tensor<B, 2> {
        let device = obs.device();
        self.net.forward(obs) * self.row(&self.half_range, &device) + self.row(&self.mid, &device)
    }

    /// Lower and upper action bounds as `[1, act_dim]` tensors.
    pub fn bounds(&self, device: &B::Device) -> (Tensor<B, 2>, Tensor<B, 2>) {
        let low: Vec<f32> = self
            .mid
            .iter()
            .zip(&self.half_range)
            .map(|(m, h)| m - h)
            .collect();
        let high: Vec<f32> = self
            .mid
            .iter()
            .zip(&self.half_range)
            .map(|(m, h)| m + h)
            .collect();
        (self.row(&low, device), self.row(&high, device))
    }
}

impl<B: Backend> Policy<B> for DeterministicActor<B> {
    fn act(&self, obs: Tensor<B, 2>) -> Tensor<B, 2> {
        self.forward(obs)
    }
}

impl<B: Backend> PerturbablePolicy<B> for DeterministicActor<B> {
    /// Every linear weight and bias of the network perturbed ([`crate::nn::perturb_mlp`]).
    fn perturbed(&self, std: f64, rng: &mut dyn rand::RngCore) -> Self {
        let mut p = self.clone();
        p.net = super::mlp::perturb_mlp(&self.net, std, rng);
        p
    }
}

/// A state-action value network `Q(s, a)`: an [`Mlp`] over `[s, a]` (the action enters at the
/// first layer).
#[derive(Module, Debug)]
pub struct QNetwork<B: Backend> {
    /// The network, input `obs_dim + act_dim`, output 1.
    pub net: Mlp<B>,
}

impl<B: Backend> QNetwork<B> {
    /// The network configuration of a Q network (input `obs_dim + act_dim`, one output).
    pub fn config(
        obs_dim: usize,
        act_dim: usize,
        hidden: &[usize],
        activation: Activation,
        layer_norm: bool,
        init: Init,
    ) -> MlpConfig {
        MlpConfig::new(obs_dim + act_dim, hidden.to_vec(), 1)
            .with_activation(activation)
            .with_layer_norm(layer_norm)
            .with_init(init)
    }

    /// A Q network initialised with burn's initialisers (backend seed).
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        hidden: &[usize],
        activation: Activation,
        layer_norm: bool,
        init: Init,
        device: &B::Device,
    ) -> Self {
        Self {
            net: Self::config(obs_dim, act_dim, hidden, activation, layer_norm, init).init(device),
        }
    }

    /// As [`QNetwork::new`], with weights drawn from `rng`.
    #[allow(clippy::too_many_arguments)]
    pub fn with_rng<R: rand::Rng + ?Sized>(
        obs_dim: usize,
        act_dim: usize,
        hidden: &[usize],
        activation: Activation,
        layer_norm: bool,
        init: Init,
        device: &B::Device,
        rng: &mut R,
    ) -> Self {
        Self {
            net: Self::config(obs_dim, act_dim, hidden, activation, layer_norm, init)
                .init_with_rng(device, rng),
        }
    }

    /// `Q(s, a)`.
    ///
    /// # Shapes
    /// - `obs`: `[batch, obs_dim]`, `action`: `[batch, act_dim]`; output `[batch, 1]`
    pub fn forward(&self, obs: Tensor<B, 2>, action: Tensor<B, 2>) -> Tensor<B, 2> {
        self.net.forward(Tensor::cat(vec![obs, action], 1))
    }
}

impl<B: Backend> Critic<B> for QNetwork<B> {
    fn q_value(&self, obs: Tensor<B, 2>, action: Tensor<B, 2>) -> Tensor<B, 2> {
        self.forward(obs, action)
    }

    /// Rescales the last layer ([`Mlp::rescale_output`]).
    fn rescale_output(self, old: (f64, f64), new: (f64, f64)) -> Self {
        Self {
            net: self.net.rescale_output(old, new),
        }
    }

    /// The squared L2 norm of the hidden layers' weights ([`Mlp::hidden_weight_l2`]).
    fn weight_penalty(&self) -> Option<Tensor<B, 1>> {
        Some(self.net.hidden_weight_l2())
    }
}

/// Two Q networks trained together (TD3's clipped double Q).
#[derive(Module, Debug)]
pub struct TwinQ<B: Backend> {
    /// First critic (also used for the actor's loss).
    pub q1: QNetwork<B>,
    /// Second critic.
    pub q2: QNetwork<B>,
}

/// TD3's clipped double Q as a [`Critic`]: bootstrap values are the smaller head, both heads
/// are trained towards the same targets, the actor ascends the first.
impl<B: Backend> Critic<B> for TwinQ<B> {
    fn q_value(&self, obs: Tensor<B, 2>, action: Tensor<B, 2>) -> Tensor<B, 2> {
        let q1 = self.q1.forward(obs.clone(), action.clone());
        q1.min_pair(self.q2.forward(obs, action))
    }

    fn q_heads(&self, obs: Tensor<B, 2>, action: Tensor<B, 2>) -> Vec<Tensor<B, 2>> {
        vec![
            self.q1.forward(obs.clone(), action.clone()),
            self.q2.forward(obs, action),
        ]
    }

    fn actor_value(&self, obs: Tensor<B, 2>, action: Tensor<B, 2>) -> Tensor<B, 2> {
        self.q1.forward(obs, action)
    }

    /// Rescales both heads' last layers.
    fn rescale_output(self, old: (f64, f64), new: (f64, f64)) -> Self {
        Self {
            q1: self.q1.rescale_output(old, new),
            q2: self.q2.rescale_output(old, new),
        }
    }

    /// The sum of both heads' penalties.
    fn weight_penalty(&self) -> Option<Tensor<B, 1>> {
        Some(self.q1.net.hidden_weight_l2() + self.q2.net.hidden_weight_l2())
    }
}

/// Everything needed to rebuild a saved [`DeterministicActor`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActorSpec {
    /// Observation width of the task.
    pub obs_dim: usize,
    /// The actor takes the absorbing-state indicator after the observation
    /// ([`crate::absorbing`]), so `obs_dim + 1` inputs (absent in files written before it
    /// existed: `false`).
    #[serde(default)]
    pub absorbing: bool,
    /// Lower action bounds.
    pub action_low: Vec<f32>,
    /// Upper action bounds.
    pub action_high: Vec<f32>,
    /// Hidden widths.
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
    /// Layer norm after hidden activations.
    pub layer_norm: bool,
}

/// How a run writes an actor as the run's policy: the final one (`actor.*`) and the best
/// evaluated one (`actor_best.*`) of `sam::train_sam_with`. [`DeterministicActor`] writes
/// `<stem>.mpk` and the [`ActorSpec`] that [`load_actor`] and `TrainedPolicy` read back; an actor
/// of one's own can write its record with [`save_module`] (and is loaded back into the same
/// module type with [`load_module`]).
pub trait SavePolicy {
    /// Writes the policy as files named `stem` with extensions, atomically (temporary names,
    /// then renames). `absorbing` says whether the policy takes DAC's absorbing-state indicator
    /// after the task's observation ([`crate::absorbing`]).
    ///
    /// # Errors
    /// [`AlgoError::Io`] when a file cannot be written.
    fn save_policy(&self, stem: &Path, absorbing: bool) -> Result<(), AlgoError>;
}

impl<B: Backend> SavePolicy for DeterministicActor<B> {
    /// `<stem>.mpk` and `<stem>.json` ([`save_actor`]) with the spec read off the network.
    fn save_policy(&self, stem: &Path, absorbing: bool) -> Result<(), AlgoError> {
        let bounds = |sign: f32| -> Vec<f32> {
            self.mid
                .iter()
                .zip(&self.half_range)
                .map(|(m, h)| m + sign * h)
                .collect()
        };
        let widths: Vec<usize> = self.net.layers.iter().map(|l| l.weight.dims()[1]).collect();
        let inputs = self.net.layers.first().map_or(0, |l| l.weight.dims()[0]);
        let spec = ActorSpec {
            obs_dim: inputs - usize::from(absorbing),
            absorbing,
            action_low: bounds(-1.0),
            action_high: bounds(1.0),
            hidden: widths[..widths.len().saturating_sub(1)].to_vec(),
            activation: self.net.activation,
            layer_norm: !self.net.norms.is_empty(),
        };
        save_actor(self, stem, &spec)
    }
}

/// Writes any burn module's parameters as `<stem>.mpk` (burn's named MessagePack record, full
/// precision), atomically: what an actor of one's own can do in [`SavePolicy::save_policy`].
///
/// # Errors
/// [`AlgoError::Io`] when the file cannot be written.
pub fn save_module<B: Backend, M: burn::module::Module<B>>(
    module: &M,
    stem: &Path,
) -> Result<(), AlgoError> {
    crate::files::save_record(module, stem)
}

/// Loads `<stem>.mpk` written by [`save_module`] into a module of the architecture of `module`
/// (checked: every parameter must be there with its shape).
///
/// # Errors
/// [`AlgoError::Io`] for a missing or unreadable file, [`AlgoError::Checkpoint`] when the record
/// does not fit `module`.
pub fn load_module<B: Backend, M: burn::module::Module<B>>(
    module: M,
    stem: &Path,
    device: &B::Device,
) -> Result<M, AlgoError> {
    let mpk = stem.with_extension("mpk");
    let bytes = crate::files::read_bytes_bounded(&mpk, crate::files::MAX_RECORD_BYTES)?;
    super::module_from_bytes(module, bytes, &mpk, device)
}

/// Saves an actor as `<stem>.mpk` + `<stem>.json`, atomically (temporary names, then renames).
///
/// # Errors
/// [`AlgoError::Io`].
pub fn save_actor<B: burn::tensor::backend::Backend>(
    actor: &DeterministicActor<B>,
    stem: &Path,
    spec: &ActorSpec,
) -> Result<(), AlgoError> {
    crate::files::save_record(actor, stem)?;
    let json = stem.with_extension("json");
    let text = serde_json::to_string_pretty(spec).map_err(|e| io_err(&json, e))?;
    write_atomic(&json, text.as_bytes())
}

/// Loads an actor saved by [`save_actor`]; `path` may name the `.mpk`, the `.json` or the stem.
///
/// # Errors
/// [`AlgoError::Io`] for missing or unreadable files, [`AlgoError::Checkpoint`] when the record
/// does not fit the architecture.
pub fn load_actor<B: burn::tensor::backend::Backend>(
    path: &Path,
    device: &B::Device,
) -> Result<(DeterministicActor<B>, ActorSpec), AlgoError> {
    let stem = path.with_extension("");
    let json = stem.with_extension("json");
    let text = crate::files::read_text_bounded(&json, crate::files::MAX_JSON_BYTES)?;
    let spec: ActorSpec = serde_json::from_str(&text).map_err(|e| AlgoError::Checkpoint {
        path: json.display().to_string(),
        detail: e.to_string(),
    })?;
    let space = BoxSpace::new(spec.action_low.clone(), spec.action_high.clone()).map_err(|e| {
        AlgoError::Checkpoint {
            path: json.display().to_string(),
            detail: e.to_string(),
        }
    })?;
    let actor = DeterministicActor::new(
        spec.obs_dim + usize::from(spec.absorbing),
        &space,
        &spec.hidden,
        spec.activation,
        spec.layer_norm,
        Init::Default,
        device,
    );
    let mpk = stem.with_extension("mpk");
    if !mpk.exists() {
        return Err(io_err(&mpk, "no such file"));
    }
    // The file recorder writes exactly the bytes recorder's format; read once, checked.
    let bytes = crate::files::read_bytes_bounded(&mpk, crate::files::MAX_RECORD_BYTES)?;
    Ok((super::module_from_bytes(actor, bytes, &mpk, device)?, spec))
}

/// Builds a `[rows, cols]` tensor from row-major data.
pub fn tensor2<B: Backend>(data: &[f32], cols: usize, device: &B::Device) -> Tensor<B, 2> {
    Tensor::from_data(
        TensorData::new(data.to_vec(), [data.len() / cols.max(1), cols]),
        device,
    )
}

/// The values of a tensor, row-major.
pub fn values<B: Backend, const D: usize>(t: Tensor<B, D>) -> Vec<f32> {
    t.into_data().into_vec::<f32>().unwrap_or_default()
}

/// Rows `idx` of a row-major `[rows, dim]` array, concatenated.
pub(crate) fn gather_rows(data: &[f32], dim: usize, idx: &[usize]) -> Vec<f32> {
    idx.iter()
        .flat_map(|&i| data[i * dim..(i + 1) * dim].iter().copied())
        .collect()
}
