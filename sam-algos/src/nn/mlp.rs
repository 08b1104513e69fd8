//! Multi-layer perceptrons: the networks of every learner.

use burn::config::Config;
use burn::module::{Module, Param, ParamId};
use burn::nn::{Initializer, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::backend::AutodiffBackend;
use burn::tensor::{Tensor, TensorData, activation, backend::Backend};
use rand::Rng;
use rand_distr::StandardNormal;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Element-wise activation functions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Activation {
    /// `x`.
    Identity,
    /// `tanh(x)`.
    Tanh,
    /// `max(x, 0)`.
    Relu,
    /// `max(x, slope * x)` for `0 <= slope < 1` (SAM uses 0.2).
    LeakyRelu(f64),
}

impl Activation {
    /// Applies the activation.
    pub fn apply<B: Backend, const D: usize>(self, x: Tensor<B, D>) -> Tensor<B, D> {
        match self {
            Self::Identity => x,
            // burn's tanh, with the output kept for the backward pass (`nn/tanh.rs`).
            Self::Tanh => super::tanh::tanh(x),
            Self::Relu => activation::relu(x),
            // Through relu: 1.2-1.55x faster than burn's leaky_relu (a comparison + mask_where).
            Self::LeakyRelu(s) => activation::relu(x.clone()) * (1.0 - s) + x * s,
        }
    }

    /// The derivative `f'(z)` evaluated at pre-activations `z` (for explicit backward passes).
    pub fn derivative<B: Backend, const D: usize>(self, z: Tensor<B, D>) -> Tensor<B, D> {
        match self {
            Self::Identity => z.ones_like(),
            Self::Tanh => tanh_slope(activation::tanh(z)),
            Self::Relu => z.greater_elem(0.0).float(),
            Self::LeakyRelu(s) => z.greater_elem(0.0).float() * (1.0 - s) + s,
        }
    }
}

/// tanh's derivative from its output `t`: `1 - t t`.
fn tanh_slope<B: Backend, const D: usize>(t: Tensor<B, D>) -> Tensor<B, D> {
    t.clone().mul(t).neg().add_scalar(1.0)
}

/// Weight initialisation schemes; biases start at zero (except [`Init::Default`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Init {
    /// He (Kaiming) normal: `N(0, 2 / fan_in)` (SAM's original).
    HeNormal,
    /// Orthogonal with a gain (PPO/TRPO practice: sqrt(2) hidden, 0.01 policy output).
    Orthogonal(f64),
    /// Xavier (Glorot) uniform.
    XavierUniform,
    /// burn's default, PyTorch's `U(+-1/sqrt(fan_in))` for weights and biases.
    Default,
}

/// Configuration of an [`Mlp`].
#[derive(Config, Debug, PartialEq)]
pub struct MlpConfig {
    /// Input width.
    pub input: usize,
    /// Hidden widths, for example `[64, 64]`.
    pub hidden: Vec<usize>,
    /// Output width.
    pub output: usize,
    /// Hidden activation.
    #[config(default = "Activation::LeakyRelu(0.2)")]
    pub activation: Activation,
    /// Layer normalisation after each hidden activation.
    #[config(default = false)]
    pub layer_norm: bool,
    /// Activation of the output layer.
    #[config(default = "Activation::Identity")]
    pub output_activation: Activation,
    /// Initialisation of the hidden layers.
    #[config(default = "Init::HeNormal")]
    pub init: Init,
    /// Initialisation of the output layer (`None`: as the hidden layers).
    #[config(default = "None")]
    pub output_init: Option<Init>,
}

/// Layer-norm epsilon (burn's and PyTorch's default).
pub const LAYER_NORM_EPS: f64 = 1e-5;

/// Forces every parameter of `module` to take its value now.
///
/// burn's initialisers are lazy: a parameter draws its value on first use, and a clone of a
/// never-used parameter keeps the initialiser, not a value, so it draws again. Without this, the
/// copies of a fresh network (a target network, a perturbed actor) would be unrelated networks.
fn materialise<B: Backend, M: Module<B>>(module: M) -> M {
    struct Touch;
    impl<B: Backend> burn::module::ModuleVisitor<B> for Touch {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<B, D>>) {
            let _ = param.val();
        }
    }
    module.visit(&mut Touch);
    module
}

fn linear<B: Backend>(i: usize, o: usize, init: Init, device: &B::Device) -> Linear<B> {
    materialise(lazy_linear(i, o, init, device))
}

fn lazy_linear<B: Backend>(i: usize, o: usize, init: Init, device: &B::Device) -> Linear<B> {
    let initializer = match init {
        Init::HeNormal => Initializer::KaimingNormal {
            gain: 2f64.sqrt(),
            fan_out_only: false,
        },
        Init::Orthogonal(gain) => Initializer::Orthogonal { gain },
        Init::XavierUniform => Initializer::XavierUniform { gain: 1.0 },
        Init::Default => return LinearConfig::new(i, o).init(device),
    };
    let mut layer = LinearConfig::new(i, o)
        .with_initializer(initializer)
        .init(device);
    layer.bias = Some(Param::from_tensor(Tensor::zeros([o], device)));
    layer
}

/// Weights drawn from our own generator, so that initialisation is reproducible even when
/// several networks are built concurrently (burn's backend seed is process-global).
fn linear_rng<B: Backend, R: Rng + ?Sized>(
    i: usize,
    o: usize,
    init: Init,
    device: &B::Device,
    rng: &mut R,
) -> Linear<B> {
    let fan_in = i as f64;
    let w: Vec<f32> = match init {
        Init::HeNormal => {
            let sd = (2.0 / fan_in).sqrt();
            (0..i * o)
                .map(|_| (rng.sample::<f64, _>(StandardNormal) * sd) as f32)
                .collect()
        }
        Init::XavierUniform => {
            let a = (6.0 / (fan_in + o as f64)).sqrt();
            (0..i * o).map(|_| rng.random_range(-a..a) as f32).collect()
        }
        Init::Default => {
            let a = 1.0 / fan_in.sqrt();
            (0..i * o).map(|_| rng.random_range(-a..a) as f32).collect()
        }
        Init::Orthogonal(gain) => orthogonal(i, o, gain, rng),
    };
    let b: Vec<f32> = match init {
        Init::Default => {
            let a = 1.0 / fan_in.sqrt();
            (0..o).map(|_| rng.random_range(-a..a) as f32).collect()
        }
        _ => vec![0.0; o],
    };
    let mut layer = LinearConfig::new(i, o).init(device);
    layer.weight = Param::from_tensor(Tensor::from_data(TensorData::new(w, [i, o]), device));
    layer.bias = Some(Param::from_tensor(Tensor::from_data(
        TensorData::new(b, [o]),
        device,
    )));
    layer
}

/// A `[rows, cols]` matrix with orthonormal rows or columns (whichever are fewer) times `gain`,
/// by Gram-Schmidt on a Gaussian matrix.
fn orthogonal<R: Rng + ?Sized>(rows: usize, cols: usize, gain: f64, rng: &mut R) -> Vec<f32> {
    let (n, m) = if rows >= cols {
        (cols, rows)
    } else {
        (rows, cols)
    };
    // n orthonormal vectors of length m.
    let mut basis: Vec<Vec<f64>> = Vec::with_capacity(n);
    while basis.len() < n {
        let mut v: Vec<f64> = (0..m).map(|_| rng.sample(StandardNormal)).collect();
        for b in &basis {
            let d: f64 = v.iter().zip(b).map(|(x, y)| x * y).sum();
            v.iter_mut().zip(b).for_each(|(x, y)| *x -= d * y);
        }
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > 1e-8 {
            basis.push(v.into_iter().map(|x| x / norm).collect());
        }
    }
    let mut out = vec![0.0f32; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            let v = if rows >= cols {
                basis[c][r]
            } else {
                basis[r][c]
            };
            out[r * cols + c] = (v * gain) as f32;
        }
    }
    out
}

impl MlpConfig {
    /// Builds the network with weights drawn from `rng` (reproducible, thread-safe).
    pub fn init_with_rng<B: Backend, R: Rng + ?Sized>(
        &self,
        device: &B::Device,
        rng: &mut R,
    ) -> Mlp<B> {
        let mut widths = vec![self.input];
        widths.extend(&self.hidden);
        let n_hidden = self.hidden.len();
        let mut layers = Vec::with_capacity(n_hidden + 1);
        for k in 0..n_hidden {
            layers.push(linear_rng(widths[k], widths[k + 1], self.init, device, rng));
        }
        layers.push(linear_rng(
            widths[n_hidden],
            self.output,
            self.output_init.unwrap_or(self.init),
            device,
            rng,
        ));
        self.assemble(layers, device)
    }

    fn assemble<B: Backend>(&self, layers: Vec<Linear<B>>, device: &B::Device) -> Mlp<B> {
        let norms = if self.layer_norm {
            self.hidden
                .iter()
                .map(|&w| {
                    LayerNormConfig::new(w)
                        .with_epsilon(LAYER_NORM_EPS)
                        .init(device)
                })
                .collect()
        } else {
            Vec::new()
        };
        Mlp {
            layers,
            norms,
            activation: self.activation,
            output_activation: self.output_activation,
        }
    }

    /// Builds the network on `device` with burn's initialisers (seeded by the backend's
    /// process-global seed; prefer [`MlpConfig::init_with_rng`] for reproducible runs).
    pub fn init<B: Backend>(&self, device: &B::Device) -> Mlp<B> {
        let mut widths = vec![self.input];
        widths.extend(&self.hidden);
        let n_hidden = self.hidden.len();
        let mut layers = Vec::with_capacity(n_hidden + 1);
        for k in 0..n_hidden {
            layers.push(linear(widths[k], widths[k + 1], self.init, device));
        }
        layers.push(linear(
            widths[n_hidden],
            self.output,
            self.output_init.unwrap_or(self.init),
            device,
        ));
        self.assemble(layers, device)
    }
}

/// A multi-layer perceptron: `Linear -> activation -> [LayerNorm]` per hidden layer, then
/// `Linear -> output activation`.
///
/// # Shapes
/// - input `[batch, input]`, output `[batch, output]`
#[derive(Module, Debug)]
pub struct Mlp<B: Backend> {
    /// Hidden layers then the output layer. Weights are `[d_in, d_out]`.
    pub layers: Vec<Linear<B>>,
    /// One layer norm per hidden layer, or none.
    pub norms: Vec<LayerNorm<B>>,
    /// Hidden activation.
    pub activation: Activation,
    /// Output activation.
    pub output_activation: Activation,
}

/// Intermediate values of a forward pass, for explicit backward passes.
#[derive(Debug, Clone)]
pub struct MlpTrace<B: Backend> {
    /// Pre-activations of each hidden layer.
    pub pre: Vec<Tensor<B, 2>>,
    /// Activated values (before layer norm) of each hidden layer.
    pub act: Vec<Tensor<B, 2>>,
    /// `1 / sqrt(var + eps)` of each layer norm, `[batch, 1]`.
    pub inv_std: Vec<Tensor<B, 2>>,
    /// Normalised values `(a - mean) * inv_std` of each layer norm.
    pub xhat: Vec<Tensor<B, 2>>,
    /// Output pre-activation.
    pub out_pre: Tensor<B, 2>,
}

impl<B: Backend> Mlp<B> {
    /// Number of hidden layers.
    pub fn depth(&self) -> usize {
        self.layers.len() - 1
    }

    /// `x W + b` through burn's `linear` op: one autodiff node with its own backward instead of
    /// a matmul, a broadcast and an add.
    fn affine(layer: &Linear<B>, x: Tensor<B, 2>) -> Tensor<B, 2> {
        layer.forward(x)
    }

    fn norm(&self, k: usize, a: Tensor<B, 2>) -> (Tensor<B, 2>, Tensor<B, 2>, Tensor<B, 2>) {
        let ln = &self.norms[k];
        let (var, mean) = a.clone().var_mean_bias(1);
        let inv_std = var.add_scalar(LAYER_NORM_EPS).sqrt().recip();
        let xhat = (a - mean) * inv_std.clone();
        let mut y = xhat.clone() * ln.gamma.val().unsqueeze_dim(0);
        if let Some(beta) = &ln.beta {
            y = y + beta.val().unsqueeze_dim(0);
        }
        (y, inv_std, xhat)
    }

    /// The hidden activation. Without autodiff (inference: actors acting, target networks,
    /// re-scoring) the backend's one-pass kernel; with it, the form whose backward is cheap.
    fn activate(&self, z: Tensor<B, 2>, inference: bool) -> Tensor<B, 2> {
        match self.activation {
            Activation::LeakyRelu(s) if inference => activation::leaky_relu(z, s),
            a => a.apply(z),
        }
    }

    /// Hidden layer `k`'s layer norm. Without autodiff the backend's own kernel (one fused
    /// pass per row on burn-flex); with it, the decomposition `forward_trace` mirrors.
    fn normalize(&self, k: usize, a: Tensor<B, 2>, inference: bool) -> Tensor<B, 2> {
        if inference {
            self.norms[k].forward(a)
        } else {
            self.norm(k, a).0
        }
    }

    /// Hidden layer `k`'s activation and layer norm as one autodiff node ([`super::fused`]),
    /// when training with layer norm and a (leaky) ReLU on a backend that has it.
    fn fused(&self, k: usize, z: &Tensor<B, 2>, inference: bool) -> Option<Tensor<B, 2>> {
        if inference || self.norms.is_empty() {
            return None;
        }
        let slope = match self.activation {
            Activation::LeakyRelu(s) => s,
            Activation::Relu => 0.0,
            _ => return None,
        };
        super::fused::act_norm(z, &self.norms[k], slope, LAYER_NORM_EPS)
    }

    /// The forward pass.
    ///
    /// # Shapes
    /// - `x`: `[batch, input]`; output `[batch, output]`
    pub fn forward(&self, x: Tensor<B, 2>) -> Tensor<B, 2> {
        let inference = !B::ad_enabled(&x.device());
        let mut h = x;
        for k in 0..self.depth() {
            let z = Self::affine(&self.layers[k], h);
            h = match self.fused(k, &z, inference) {
                Some(y) => y,
                None => {
                    let a = self.activate(z, inference);
                    if self.norms.is_empty() {
                        a
                    } else {
                        self.normalize(k, a, inference)
                    }
                }
            };
        }
        self.output_activation
            .apply(Self::affine(&self.layers[self.depth()], h))
    }

    /// The forward pass, also returning the intermediate values.
    pub fn forward_trace(&self, x: Tensor<B, 2>) -> (Tensor<B, 2>, MlpTrace<B>) {
        let mut trace = MlpTrace {
            pre: Vec::new(),
            act: Vec::new(),
            inv_std: Vec::new(),
            xhat: Vec::new(),
            out_pre: x.clone(),
        };
        let mut h = x;
        for k in 0..self.depth() {
            let z = Self::affine(&self.layers[k], h);
            let a = self.activation.apply(z.clone());
            trace.pre.push(z);
            trace.act.push(a.clone());
            h = if self.norms.is_empty() {
                a
            } else {
                let (y, inv_std, xhat) = self.norm(k, a);
                trace.inv_std.push(inv_std);
                trace.xhat.push(xhat);
                y
            };
        }
        let z = Self::affine(&self.layers[self.depth()], h);
        trace.out_pre = z.clone();
        (self.output_activation.apply(z), trace)
    }

    /// The gradient of `sum(output * upstream)` with respect to the input, written as tensor
    /// operations so that first-order autodiff can differentiate through it (burn's autodiff
    /// cannot differentiate a gradient). Used by the gradient penalty.
    ///
    /// # Shapes
    /// - `upstream`: `[batch, output]`; result `[batch, input]`
    pub fn input_gradient(&self, trace: &MlpTrace<B>, upstream: Tensor<B, 2>) -> Tensor<B, 2> {
        let d = self.depth();
        let mut g = upstream * self.output_activation.derivative(trace.out_pre.clone());
        g = g.matmul(self.layers[d].weight.val().transpose());
        for k in (0..d).rev() {
            if !self.norms.is_empty() {
                // y = gamma * xhat + beta, xhat = (a - mean) * inv_std:
                // da = inv_std * (gx - mean(gx) - xhat * mean(gx * xhat)), gx = g * gamma.
                let gx = g * self.norms[k].gamma.val().unsqueeze_dim(0);
                let xhat = trace.xhat[k].clone();
                let m1 = gx.clone().mean_dim(1);
                let m2 = (gx.clone() * xhat.clone()).mean_dim(1);
                g = (gx - m1 - xhat * m2) * trace.inv_std[k].clone();
            }
            g = g * self.activation.derivative(trace.pre[k].clone());
            g = g.matmul(self.layers[k].weight.val().transpose());
        }
        g
    }

    /// Forward-mode derivative: the output and its directional derivative `J v` with respect to
    /// the parameters, where the tangent `v` is a flat vector laid out by `layout` (a
    /// [`ParamLayout`](crate::optim::ParamLayout) of this network or of a module containing it;
    /// parameters it does not list get a zero tangent). burn's autodiff is reverse-mode and
    /// first-order only, so TRPO's Fisher-vector products `J^T M J v` take `J v` from here and
    /// `J^T (.)` from one backward pass.
    ///
    /// # Shapes
    /// - `x`: `[batch, input]`; both outputs `[batch, output]`
    pub fn jvp(
        &self,
        x: Tensor<B, 2>,
        layout: &crate::optim::ParamLayout,
        v: &[f32],
    ) -> (Tensor<B, 2>, Tensor<B, 2>) {
        let device = x.device();
        // The primal values exactly as `forward` computes them; the tangents from the
        // decomposed layer norm.
        let inference = !B::ad_enabled(&device);
        let mut h = x;
        let mut dh: Option<Tensor<B, 2>> = None;
        for k in 0..self.depth() {
            let layer = &self.layers[k];
            let dz = tangent_affine(layer, h.clone(), dh.take(), layout, v);
            let z = Self::affine(layer, h);
            let mut a = self.activate(z.clone(), inference);
            let mut da = self.activation.derivative(z) * dz;
            if !self.norms.is_empty() {
                let ln = &self.norms[k];
                let width = ln.gamma.val().dims()[0];
                let (_, inv_std, xhat) = self.norm(k, a.clone());
                let y = self.normalize(k, a, inference);
                // d xhat = inv_std * (da - mean(da) - xhat * mean(xhat * da)).
                let m1 = da.clone().mean_dim(1);
                let m2 = (da.clone() * xhat.clone()).mean_dim(1);
                let dxhat = (da - m1 - xhat.clone() * m2) * inv_std;
                let dgamma: Tensor<B, 1> = layout.tensor(ln.gamma.id, v, [width], &device);
                let mut dy =
                    xhat * dgamma.unsqueeze_dim(0) + dxhat * ln.gamma.val().unsqueeze_dim(0);
                if let Some(beta) = &ln.beta {
                    let dbeta: Tensor<B, 1> = layout.tensor(beta.id, v, [width], &device);
                    dy = dy + dbeta.unsqueeze_dim(0);
                }
                a = y;
                da = dy;
            }
            h = a;
            dh = Some(da);
        }
        let out = &self.layers[self.depth()];
        let dz = tangent_affine(out, h.clone(), dh, layout, v);
        let z = Self::affine(out, h);
        let dy = self.output_activation.derivative(z.clone()) * dz;
        (self.output_activation.apply(z), dy)
    }

    /// The forward pass at `x`, kept for many Jacobian products at the same parameters and
    /// input (TRPO's conjugate gradient takes ~10 Fisher-vector products at one point): every
    /// layer's input, pre-activation, activation and slope `f'(z)`, computed once. `None`
    /// for networks with layer norms or activations other than tanh and identity, whose
    /// products [`jvp`](Self::jvp) and the plain backward pass compute as before. With a
    /// point, [`jvp_at`](Self::jvp_at) and [`Mlp::forward_at`] give bit for bit the values of
    /// `jvp` and of the backward pass through `forward`, without evaluating an activation
    /// (tanh is most of TRPO's time otherwise: burn evaluates it once in the forward pass and
    /// once more in its backward pass).
    ///
    /// # Shapes
    /// - `x`: `[batch, input]`
    pub fn point(&self, x: Tensor<B, 2>) -> Option<MlpPoint<B>> {
        let cached = |a: Activation| matches!(a, Activation::Tanh | Activation::Identity);
        if !self.norms.is_empty() || !cached(self.activation) || !cached(self.output_activation) {
            return None;
        }
        let mut point = MlpPoint {
            inputs: vec![x],
            pre: Vec::new(),
            slopes: Vec::new(),
        };
        for k in 0..=self.depth() {
            let f = if k < self.depth() {
                self.activation
            } else {
                self.output_activation
            };
            let z = Self::affine(&self.layers[k], point.inputs[k].clone());
            let (a, slope) = match f {
                // The activation `forward` computes (`activate` is `apply` for tanh), and the
                // `derivative` from it.
                Activation::Tanh => {
                    let t = f.apply(z.clone());
                    (t.clone(), Some(tanh_slope(t)))
                }
                _ => (z.clone(), None),
            };
            point.pre.push(z);
            point.slopes.push(slope);
            point.inputs.push(a);
        }
        Some(point)
    }

    /// The directional derivative `J v` of [`jvp`](Self::jvp) at a [`point`](Self::point) of
    /// this network (same parameters): the same tensor, bit for bit, from the kept primal
    /// values. A point of another network gives meaningless values (it is not checked).
    ///
    /// # Shapes
    /// - result `[batch, output]`
    pub fn jvp_at(
        &self,
        point: &MlpPoint<B>,
        layout: &crate::optim::ParamLayout,
        v: &[f32],
    ) -> Tensor<B, 2> {
        let mut dh: Option<Tensor<B, 2>> = None;
        for ((layer, input), slope) in self.layers.iter().zip(&point.inputs).zip(&point.slopes) {
            let dz = tangent_affine(layer, input.clone(), dh.take(), layout, v);
            dh = Some(match slope {
                Some(slope) => slope.clone() * dz,
                // Identity: `derivative` is ones, and 1 * dz is dz.
                None => dz,
            });
        }
        // Every Mlp has an output layer; a network without layers has no tangent.
        dh.unwrap_or_else(|| point.inputs[0].zeros_like())
    }
    /// `0.5 * sum of squares` of the hidden layers' weight matrices (not biases, not the output
    /// layer, not layer norms). Add `weight_decay * mlp.hidden_weight_l2()` to a loss for
    /// TensorFlow-style L2 regularisation restricted to hidden weights, as SAM's critic: its
    /// gradient is `weight_decay * w` on exactly those weights.
    pub fn hidden_weight_l2(&self) -> Tensor<B, 1> {
        let device = self.layers[0].weight.val().device();
        self.layers[..self.depth()]
            .iter()
            .fold(Tensor::zeros([1], &device), |acc, l| {
                acc + l.weight.val().powi_scalar(2).sum() * 0.5
            })
    }

    /// Ids of the hidden layers' weight matrices (SAM decays only these in the critic).
    pub fn hidden_weight_ids(&self) -> Vec<ParamId> {
        self.layers[..self.depth()]
            .iter()
            .map(|l| l.weight.id)
            .collect()
    }

    /// Rescales the output layer from return statistics `old` to `new` (`(mu, sigma)` pairs) so
    /// that `sigma_new * y' + mu_new == sigma * y + mu` (Pop-Art's preserving update): weights
    /// times `sigma / sigma_new`, bias `(sigma * b + mu - mu_new) / sigma_new`.
    pub fn rescale_output(self, old: (f64, f64), new: (f64, f64)) -> Self {
        let (mu, sigma) = old;
        let (mu_new, sigma_new) = new;
        let mut net = self;
        let last = net.layers.len() - 1;
        let layer = &mut net.layers[last];
        let w_scale = sigma / sigma_new;
        let placeholder = Param::from_tensor(layer.weight.val());
        // detach + require_grad: the rescaled values are new leaves (on an autodiff backend the
        // optimiser must see them as parameters, not as the output of an operation).
        layer.weight = std::mem::replace(&mut layer.weight, placeholder)
            .map(|w| (w * w_scale).detach().require_grad());
        if let Some(b) = layer.bias.take() {
            layer.bias = Some(b.map(|b| {
                ((b * sigma + (mu - mu_new)) / sigma_new)
                    .detach()
                    .require_grad()
            }));
        }
        net
    }
}

/// A forward pass of an [`Mlp`] at fixed parameters and input, from [`Mlp::point`]: the
/// primal values that Jacobian products at that point reuse.
#[derive(Debug, Clone)]
pub struct MlpPoint<B: Backend> {
    /// The input of every layer: `x`, then each hidden layer's activation, then the output.
    inputs: Vec<Tensor<B, 2>>,
    /// Every layer's pre-activation `z = h W + b`.
    pre: Vec<Tensor<B, 2>>,
    /// Every layer's `f'(z)` for tanh; `None` for identity.
    slopes: Vec<Option<Tensor<B, 2>>>,
}

impl<B: AutodiffBackend> Mlp<B> {
    /// [`forward`](Self::forward) with autodiff, its activations replaced by their
    /// linearisation at `point` (a [`point`](Self::point) of [`valid`](burn::module::AutodiffModule::valid)
    /// of this network at the same `x`): `f(z) = f(z0) + f'(z0) (z - z0)`. `z - z0` is exactly
    /// zero (the same operations on the same values), so the output equals `forward`'s, and the
    /// backward pass multiplies by the kept `f'(z0)` where tanh's would evaluate tanh again:
    /// the parameters' gradients are bit for bit those through `forward`.
    ///
    /// # Shapes
    /// - `x`: `[batch, input]`; output `[batch, output]`
    pub fn forward_at(&self, x: Tensor<B, 2>, point: &MlpPoint<B::InnerBackend>) -> Tensor<B, 2> {
        let mut h = x;
        let kept = point.pre.iter().zip(&point.slopes).zip(&point.inputs[1..]);
        for (layer, ((z0, slope), a0)) in self.layers.iter().zip(kept) {
            let z = Self::affine(layer, h);
            h = match slope {
                Some(slope) => {
                    let delta = z - Tensor::from_inner(z0.clone());
                    Tensor::from_inner(a0.clone()) + delta * Tensor::from_inner(slope.clone())
                }
                None => z,
            };
        }
        h
    }
}

/// `dz = h dW + dh W + db`: the tangent of `z = h W + b` for the parameter tangent laid out in
/// `v` (parameters `layout` does not list get zero) and the input's tangent `dh` (none: zero).
fn tangent_affine<B: Backend>(
    layer: &Linear<B>,
    h: Tensor<B, 2>,
    dh: Option<Tensor<B, 2>>,
    layout: &crate::optim::ParamLayout,
    v: &[f32],
) -> Tensor<B, 2> {
    let device = h.device();
    let [i, o] = layer.weight.val().dims();
    let dw: Tensor<B, 2> = layout.tensor(layer.weight.id, v, [i, o], &device);
    let mut dz = h.matmul(dw);
    if let Some(dh) = dh {
        dz = dz + dh.matmul(layer.weight.val());
    }
    if let Some(b) = &layer.bias {
        let db: Tensor<B, 1> = layout.tensor(b.id, v, [o], &device);
        dz = dz + db.unsqueeze_dim(0);
    }
    dz
}

/// A copy of `net` with every linear weight and bias perturbed by independent `N(0, std^2)`
/// draws from `rng`, layer by layer (weights, then bias); layer norm parameters are left alone,
/// as in the original code. A negative or NaN `std` perturbs nothing.
pub fn perturb_mlp<B: Backend, R: Rng + ?Sized>(net: &Mlp<B>, std: f64, rng: &mut R) -> Mlp<B> {
    let mut out = net.clone();
    let Ok(normal) = Normal::new(0.0, if std > 0.0 { std } else { 0.0 }) else {
        return out;
    };
    let mut noisy = |t: Tensor<B, 2>| -> Tensor<B, 2> {
        let dims = t.dims();
        let n: Vec<f32> = (0..dims[0] * dims[1])
            .map(|_| normal.sample(rng) as f32)
            .collect();
        let device = t.device();
        t + Tensor::from_data(TensorData::new(n, dims), &device)
    };
    for layer in &mut out.layers {
        let w = noisy(layer.weight.val());
        layer.weight = Param::from_tensor(w);
        if let Some(b) = &layer.bias {
            let v = b.val();
            let d = v.dims()[0];
            let nb = noisy(v.reshape([1, d])).reshape([d]);
            layer.bias = Some(Param::from_tensor(nb));
        }
    }
    out
}
