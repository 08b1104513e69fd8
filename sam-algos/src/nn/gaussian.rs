//! GAIL's generator: a Gaussian policy with a state-independent log-std, and its value function.

use crate::nn::{Activation, Init, Mlp, MlpConfig};
use burn::module::{Module, Param};
use burn::tensor::{Tensor, backend::Backend};
use rand::Rng;
use sam_core::{DiagGaussian, Policy, StochasticPolicy, ValueFunction};

/// A diagonal Gaussian policy `N(mu(s), diag(exp(log_std))^2)`: an [`Mlp`] for the mean and one
/// learned log-std per action dimension (state-independent, as in TRPO, PPO and GAIL).
///
/// Actions are sampled unbounded; the learner clips them to the action space before the env
/// (and the discriminator) sees them, and keeps the unclipped sample for log-probabilities.
///
/// # Shapes
/// - observations `[batch, obs_dim]`, means `[batch, act_dim]`, `log_std` `[act_dim]`
#[derive(Module, Debug)]
pub struct GaussianPolicy<B: Backend> {
    /// The mean network.
    pub net: Mlp<B>,
    /// Log standard deviations, one per action dimension.
    pub log_std: Param<Tensor<B, 1>>,
}

impl<B: Backend> GaussianPolicy<B> {
    /// The mean network's configuration: `hidden` widths with `activation`, orthogonal
    /// initialisation (gain sqrt 2 hidden, 0.01 output, as Stable-Baselines3), linear output.
    pub fn config(
        obs_dim: usize,
        act_dim: usize,
        hidden: &[usize],
        activation: Activation,
    ) -> MlpConfig {
        MlpConfig::new(obs_dim, hidden.to_vec(), act_dim)
            .with_activation(activation)
            .with_init(Init::Orthogonal(std::f64::consts::SQRT_2))
            .with_output_init(Some(Init::Orthogonal(0.01)))
    }

    /// A policy around a mean network, with every log-std set to `init_log_std`.
    pub fn from_net(net: Mlp<B>, init_log_std: f32, device: &B::Device) -> Self {
        let act_dim = net.layers[net.depth()].weight.val().dims()[1];
        Self {
            net,
            log_std: Param::from_tensor(Tensor::full([act_dim], init_log_std, device)),
        }
    }

    /// A policy initialised from `rng` (reproducible whatever burn's global seed).
    pub fn with_rng<R: Rng + ?Sized>(
        cfg: &MlpConfig,
        init_log_std: f32,
        device: &B::Device,
        rng: &mut R,
    ) -> Self {
        Self::from_net(cfg.init_with_rng(device, rng), init_log_std, device)
    }

    /// Action dimension.
    pub fn act_dim(&self) -> usize {
        self.log_std.val().dims()[0]
    }

    /// The mean action.
    ///
    /// # Shapes
    /// - `obs`: `[batch, obs_dim]`; output `[batch, act_dim]`
    pub fn mean(&self, obs: Tensor<B, 2>) -> Tensor<B, 2> {
        self.net.forward(obs)
    }
}

impl<B: Backend> Policy<B> for GaussianPolicy<B> {
    fn act(&self, obs: Tensor<B, 2>) -> Tensor<B, 2> {
        self.mean(obs)
    }
}

impl<B: Backend> StochasticPolicy<B> for GaussianPolicy<B> {
    fn distribution(&self, obs: Tensor<B, 2>) -> DiagGaussian<B> {
        DiagGaussian::with_shared_log_std(self.mean(obs), self.log_std.val())
    }
}

/// A state value function `V(s)`: an [`Mlp`] with one linear output.
///
/// # Shapes
/// - observations `[batch, obs_dim]`, values `[batch, 1]`
#[derive(Module, Debug)]
pub struct ValueNet<B: Backend> {
    /// The network.
    pub net: Mlp<B>,
}

impl<B: Backend> ValueNet<B> {
    /// The network's configuration: `hidden` widths with `activation`, orthogonal
    /// initialisation (gain sqrt 2 hidden, 1 output).
    pub fn config(obs_dim: usize, hidden: &[usize], activation: Activation) -> MlpConfig {
        MlpConfig::new(obs_dim, hidden.to_vec(), 1)
            .with_activation(activation)
            .with_init(Init::Orthogonal(std::f64::consts::SQRT_2))
            .with_output_init(Some(Init::Orthogonal(1.0)))
    }

    /// A value network initialised from `rng`.
    pub fn with_rng<R: Rng + ?Sized>(cfg: &MlpConfig, device: &B::Device, rng: &mut R) -> Self {
        Self {
            net: cfg.init_with_rng(device, rng),
        }
    }
}

impl<B: Backend> ValueFunction<B> for ValueNet<B> {
    fn value(&self, obs: Tensor<B, 2>) -> Tensor<B, 2> {
        self.net.forward(obs)
    }
}

/// Everything needed to rebuild a saved [`GaussianPolicy`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PolicySpec {
    /// Observation width.
    pub obs_dim: usize,
    /// Action width.
    pub act_dim: usize,
    /// Hidden widths.
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
    /// Lower action bounds the mean action is clipped to (empty in files written before they
    /// were recorded: no clipping).
    #[serde(default)]
    pub action_low: Vec<f32>,
    /// Upper action bounds.
    #[serde(default)]
    pub action_high: Vec<f32>,
}

/// Saves a policy as `<stem>.mpk` + `<stem>.json` (architecture and action bounds), each through a
/// temporary name and a rename.
///
/// # Errors
/// [`AlgoError::Io`](crate::AlgoError::Io).
pub fn save_policy<B: Backend>(
    policy: &GaussianPolicy<B>,
    stem: &std::path::Path,
    hidden: &[usize],
    activation: Activation,
    space: &sam_core::BoxSpace,
) -> Result<(), crate::AlgoError> {
    let spec = PolicySpec {
        obs_dim: policy.net.layers[0].weight.val().dims()[0],
        act_dim: policy.act_dim(),
        hidden: hidden.to_vec(),
        activation,
        action_low: space.low().to_vec(),
        action_high: space.high().to_vec(),
    };
    crate::files::save_record(policy, stem)?;
    let json = stem.with_extension("json");
    let text = serde_json::to_string_pretty(&spec).map_err(|e| crate::files::io_err(&json, e))?;
    crate::files::write_atomic(&json, text.as_bytes())
}

/// Loads a policy saved by [`save_policy`]; `path` may name the `.mpk`, the `.json` or the stem.
///
/// # Errors
/// [`AlgoError::Io`](crate::AlgoError::Io) for missing files,
/// [`AlgoError::Checkpoint`](crate::AlgoError::Checkpoint) when the record does not fit.
pub fn load_policy<B: Backend>(
    path: &std::path::Path,
    device: &B::Device,
) -> Result<(GaussianPolicy<B>, PolicySpec), crate::AlgoError> {
    let stem = path.with_extension("");
    let json = stem.with_extension("json");
    let text = crate::files::read_text_bounded(&json, crate::files::MAX_JSON_BYTES)?;
    let spec: PolicySpec =
        serde_json::from_str(&text).map_err(|e| crate::AlgoError::Checkpoint {
            path: json.display().to_string(),
            detail: e.to_string(),
        })?;
    let cfg =
        GaussianPolicy::<B>::config(spec.obs_dim, spec.act_dim, &spec.hidden, spec.activation);
    let policy = GaussianPolicy::from_net(cfg.init(device), 0.0, device);
    let mpk = stem.with_extension("mpk");
    // The file recorder writes exactly the bytes recorder's format; read once, checked.
    let bytes = crate::files::read_bytes_bounded(&mpk, crate::files::MAX_RECORD_BYTES)?;
    Ok((super::module_from_bytes(policy, bytes, &mpk, device)?, spec))
}
