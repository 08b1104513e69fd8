//! A fused hidden layer for training: `LayerNorm(leaky_relu(z))` as one autodiff node.
//!
//! burn's autodiff records a layer norm after a leaky ReLU as about fifteen graph nodes (the
//! activation through `relu`, the statistics, the normalisation, the affine part), each with
//! its own tensors and backward step; at SAM's sizes (`[128, 64]`) their bookkeeping, not the
//! arithmetic, is most of an update's time. This module computes the same function and its
//! backward pass in one loop over the rows each, registered as one node with burn-autodiff's
//! public custom-operation API (`Backward`, `OpsKind`), for the crate's CPU backends with
//! autodiff ([`CpuAutodiff`](crate::CpuAutodiff), [`NdArrayAutodiff`](crate::NdArrayAutodiff));
//! other backends keep the decomposition ([`Mlp`](super::Mlp) falls back).
//!
//! With `a = leaky_relu(z)`, `xhat = (a - mean(a)) / sqrt(var(a) + eps)` (per row, biased
//! variance) and `y = gamma * xhat + beta`, the backward pass of an upstream gradient `gy` is
//! `dbeta = sum(gy)`, `dgamma = sum(gy * xhat)` over the rows, and
//! `dz = f'(z) * inv_std * (gx - mean(gx) - xhat * mean(gx * xhat))` with `gx = gy * gamma`.

use burn::backend::Autodiff;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::nn::LayerNorm;
use burn::tensor::backend::{AutodiffBackend, Backend};
use burn::tensor::{Tensor, TensorData, TensorPrimitive};
use std::any::{Any, TypeId};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

static ENABLED: AtomicBool = AtomicBool::new(true);

/// Turns the fused layer on (the default) or off for the whole process. Off, training uses
/// burn's decomposition: the same function, rounded differently (runs are reproducible for
/// either setting, not across them). For benchmarks and equivalence tests.
pub fn set_enabled(enabled: bool) {
    ENABLED.store(enabled, Ordering::Relaxed);
}

/// Whether the fused layer is on ([`set_enabled`]).
pub fn enabled() -> bool {
    ENABLED.load(Ordering::Relaxed)
}

/// What the backward pass keeps from the forward pass.
#[derive(Debug, Clone)]
struct ActNormState<D> {
    rows: usize,
    width: usize,
    slope: f32,
    /// Normalised activations, `[rows, width]`.
    xhat: Arc<Vec<f32>>,
    /// `1 / sqrt(var + eps)` per row.
    inv_std: Arc<Vec<f32>>,
    /// `z > 0`, `[rows, width]`.
    positive: Arc<Vec<bool>>,
    gamma: Arc<Vec<f32>>,
    device: D,
}

/// The result of [`forward_rows`].
struct Forward {
    y: Vec<f32>,
    xhat: Vec<f32>,
    inv_std: Vec<f32>,
    positive: Vec<bool>,
}

/// `gamma * xhat + beta` with `xhat` the row-normalised `leaky_relu(z)`, for `z` of `width`
/// columns.
fn forward_rows(z: &[f32], gamma: &[f32], beta: &[f32], slope: f32, eps: f32) -> Forward {
    let width = gamma.len();
    let rows = z.len() / width;
    let mut out = Forward {
        y: vec![0.0; z.len()],
        xhat: vec![0.0; z.len()],
        inv_std: vec![0.0; rows],
        positive: vec![false; z.len()],
    };
    let mut a = vec![0.0f32; width];
    let n = width as f32;
    for r in 0..rows {
        let range = r * width..(r + 1) * width;
        let zr = &z[range.clone()];
        for ((a, &z), p) in a.iter_mut().zip(zr).zip(&mut out.positive[range.clone()]) {
            *p = z > 0.0;
            *a = if *p { z } else { slope * z };
        }
        let mean = a.iter().sum::<f32>() / n;
        let var = a.iter().map(|&x| (x - mean) * (x - mean)).sum::<f32>() / n;
        let inv = 1.0 / (var + eps).sqrt();
        out.inv_std[r] = inv;
        let xhat = &mut out.xhat[range.clone()];
        let y = &mut out.y[range];
        for c in 0..width {
            xhat[c] = (a[c] - mean) * inv;
            y[c] = gamma[c] * xhat[c] + beta[c];
        }
    }
    out
}

/// `(dz, dgamma, dbeta)` of the upstream gradient `gy`.
fn backward_rows<D>(gy: &[f32], s: &ActNormState<D>) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let (rows, width) = (s.rows, s.width);
    let mut dz = vec![0.0f32; rows * width];
    let mut dgamma = vec![0.0f32; width];
    let mut dbeta = vec![0.0f32; width];
    let mut gx = vec![0.0f32; width];
    let n = width as f32;
    for r in 0..rows {
        let range = r * width..(r + 1) * width;
        let (g, xhat) = (&gy[range.clone()], &s.xhat[range.clone()]);
        let (mut m1, mut m2) = (0.0f32, 0.0f32);
        for c in 0..width {
            dbeta[c] += g[c];
            dgamma[c] += g[c] * xhat[c];
            gx[c] = g[c] * s.gamma[c];
            m1 += gx[c];
            m2 += gx[c] * xhat[c];
        }
        let (m1, m2) = (m1 / n, m2 / n);
        let inv = s.inv_std[r];
        let (positive, dz) = (&s.positive[range.clone()], &mut dz[range]);
        for c in 0..width {
            let da = inv * (gx[c] - m1 - xhat[c] * m2);
            dz[c] = if positive[c] { da } else { s.slope * da };
        }
    }
    (dz, dgamma, dbeta)
}

/// The values of an inner-backend float tensor as `f32`.
fn values_of<I: Backend>(t: I::FloatTensorPrimitive) -> Vec<f32> {
    Tensor::<I, 1>::from_primitive(TensorPrimitive::Float(t))
        .into_data()
        .convert::<f32>()
        .into_vec::<f32>()
        .unwrap_or_default()
}

fn primitive<I: Backend, const D: usize>(
    values: Vec<f32>,
    shape: [usize; D],
    device: &I::Device,
) -> I::FloatTensorPrimitive {
    Tensor::<I, D>::from_data(TensorData::new(values, shape), device)
        .into_primitive()
        .tensor()
}

/// The backward step of the fused layer (parents: `z`, `gamma`, `beta`).
#[derive(Debug)]
struct ActNormBackward;

impl<I: Backend> Backward<I, 3> for ActNormBackward {
    type State = ActNormState<I::Device>;

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [node_z, node_gamma, node_beta] = ops.parents;
        let s = ops.state;
        let gy = values_of::<I>(grads.consume::<I>(&ops.node));
        if gy.len() != s.rows * s.width {
            return;
        }
        let (dz, dgamma, dbeta) = backward_rows(&gy, &s);
        if let Some(node) = node_z {
            grads.register::<I>(node.id, primitive::<I, 2>(dz, [s.rows, s.width], &s.device));
        }
        if let Some(node) = node_gamma {
            grads.register::<I>(node.id, primitive::<I, 1>(dgamma, [s.width], &s.device));
        }
        if let Some(node) = node_beta {
            grads.register::<I>(node.id, primitive::<I, 1>(dbeta, [s.width], &s.device));
        }
    }
}

/// The fused layer on `Autodiff<I>`; `None` if the inputs are not `f32` of matching widths.
fn act_norm_autodiff<I: Backend>(
    z: Tensor<Autodiff<I>, 2>,
    gamma: Tensor<Autodiff<I>, 1>,
    beta: Tensor<Autodiff<I>, 1>,
    slope: f64,
    eps: f64,
) -> Option<Tensor<Autodiff<I>, 2>> {
    let [rows, width] = z.dims();
    let read = |t: TensorData| t.into_vec::<f32>().ok();
    let zv = read(z.clone().inner().into_data())?;
    let gv = read(gamma.clone().inner().into_data())?;
    let bv = read(beta.clone().inner().into_data())?;
    if gv.len() != width || bv.len() != width || zv.len() != rows * width {
        return None;
    }
    let device = z.device();
    let f = forward_rows(&zv, &gv, &bv, slope as f32, eps as f32);
    let y = primitive::<I, 2>(f.y, [rows, width], &device);
    let (z, gamma, beta) = (
        z.into_primitive().tensor(),
        gamma.into_primitive().tensor(),
        beta.into_primitive().tensor(),
    );
    let out = match ActNormBackward
        .prepare::<NoCheckpointing>([z.node.clone(), gamma.node.clone(), beta.node.clone()])
        .compute_bound()
        .stateful()
    {
        OpsKind::Tracked(prep) => prep.finish(
            ActNormState {
                rows,
                width,
                slope: slope as f32,
                xhat: Arc::new(f.xhat),
                inv_std: Arc::new(f.inv_std),
                positive: Arc::new(f.positive),
                gamma: Arc::new(gv),
                device,
            },
            y,
        ),
        OpsKind::UnTracked(prep) => prep.finish(y),
    };
    Some(Tensor::from_primitive(TensorPrimitive::Float(out)))
}

/// `t` as a `U` when it is one (the backend type parameters are equal).
pub(super) fn cast<T: 'static, U: 'static>(t: T) -> Option<U> {
    (Box::new(t) as Box<dyn Any>)
        .downcast::<U>()
        .ok()
        .map(|b| *b)
}

/// `norm(leaky_relu(z, slope))` as one autodiff node when the fused layer is [`enabled`], `B`
/// is one of the crate's CPU backends with autodiff and `norm` has a bias; `None` otherwise
/// (the caller decomposes).
pub(crate) fn act_norm<B: Backend>(
    z: &Tensor<B, 2>,
    norm: &LayerNorm<B>,
    slope: f64,
    eps: f64,
) -> Option<Tensor<B, 2>> {
    fn on<B: Backend, I: Backend>(
        z: &Tensor<B, 2>,
        norm: &LayerNorm<B>,
        slope: f64,
        eps: f64,
    ) -> Option<Tensor<B, 2>> {
        let z: Tensor<Autodiff<I>, 2> = cast(z.clone())?;
        let gamma: Tensor<Autodiff<I>, 1> = cast(norm.gamma.val())?;
        let beta: Tensor<Autodiff<I>, 1> = cast(norm.beta.as_ref()?.val())?;
        cast(act_norm_autodiff(z, gamma, beta, slope, eps)?)
    }
    if !enabled() {
        return None;
    }
    let b = TypeId::of::<B>();
    if b == TypeId::of::<crate::CpuAutodiff>() {
        on::<B, crate::Cpu>(z, norm, slope, eps)
    } else if b == TypeId::of::<crate::NdArrayAutodiff>() {
        on::<B, <crate::NdArrayAutodiff as AutodiffBackend>::InnerBackend>(z, norm, slope, eps)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use crate::nn::{Activation, MlpConfig};
    use crate::{CpuAutodiff, NdArrayAutodiff};
    use burn::module::AutodiffModule;
    use burn::tensor::backend::AutodiffBackend;
    use burn::tensor::{Tensor, TensorData};
    use rand::SeedableRng;

    fn max_rel(a: &[f32], b: &[f32]) -> f32 {
        assert_eq!(a.len(), b.len());
        let scale = a.iter().fold(1e-3f32, |m, x| m.max(x.abs()));
        a.iter()
            .zip(b)
            .fold(0.0f32, |m, (x, y)| m.max((x - y).abs()))
            / scale
    }

    fn vals<B: burn::tensor::backend::Backend, const D: usize>(t: Tensor<B, D>) -> Vec<f32> {
        t.into_data().into_vec::<f32>().unwrap()
    }

    /// Output and every gradient (input, weights, biases, gamma, beta) of the fused forward pass
    /// against burn's decomposition (`forward_trace` never fuses), for a network whose layer
    /// norms have moved away from their initial gamma = 1, beta = 0.
    fn fused_equals_decomposed<B: AutodiffBackend>(slope: f64) {
        let dev = Default::default();
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let act = if slope == 0.0 {
            Activation::Relu
        } else {
            Activation::LeakyRelu(slope)
        };
        let mut net = MlpConfig::new(5, vec![16, 8], 2)
            .with_activation(act)
            .with_layer_norm(true)
            .init_with_rng::<B, _>(&dev, &mut rng);
        for (k, ln) in net.norms.iter_mut().enumerate() {
            let w = ln.gamma.val().dims()[0];
            let g: Vec<f32> = (0..w).map(|i| 1.0 + 0.1 * ((i + k) as f32).sin()).collect();
            let b: Vec<f32> = (0..w).map(|i| 0.05 * ((3 * i + k) as f32).cos()).collect();
            ln.gamma =
                burn::module::Param::from_tensor(Tensor::from_data(TensorData::new(g, [w]), &dev));
            ln.beta = Some(burn::module::Param::from_tensor(Tensor::from_data(
                TensorData::new(b, [w]),
                &dev,
            )));
        }
        let x: Vec<f32> = (0..7 * 5).map(|i| ((i * 7) as f32 * 0.37).sin()).collect();
        let up: Vec<f32> = (0..7 * 2).map(|i| ((i * 3) as f32 * 0.21).cos()).collect();
        // The fused node is taken on this backend (and never without autodiff).
        let z = Tensor::<B, 2>::from_data(TensorData::new(vec![0.5f32; 3 * 16], [3, 16]), &dev);
        assert!(super::act_norm(&z, &net.norms[0], slope, 1e-5).is_some());
        let inner = net.norms[0].valid();
        assert!(super::act_norm(&z.inner(), &inner, slope, 1e-5).is_none());
        let run = |fused: bool| {
            let x =
                Tensor::<B, 2>::from_data(TensorData::new(x.clone(), [7, 5]), &dev).require_grad();
            let out = if fused {
                net.forward(x.clone())
            } else {
                net.forward_trace(x.clone()).0
            };
            let up = Tensor::<B, 2>::from_data(TensorData::new(up.clone(), [7, 2]), &dev);
            let grads = (out.clone() * up).sum().backward();
            let mut all = vec![vals(out.inner()), vals(x.grad(&grads).unwrap())];
            for l in &net.layers {
                all.push(vals(l.weight.val().grad(&grads).unwrap()));
                all.push(vals(l.bias.as_ref().unwrap().val().grad(&grads).unwrap()));
            }
            for ln in &net.norms {
                all.push(vals(ln.gamma.val().grad(&grads).unwrap()));
                all.push(vals(ln.beta.as_ref().unwrap().val().grad(&grads).unwrap()));
            }
            all
        };
        let (fused, decomposed) = (run(true), run(false));
        for (k, (a, b)) in fused.iter().zip(&decomposed).enumerate() {
            let e = max_rel(a, b);
            assert!(e < 1e-5, "slope {slope}: part {k} differs by {e}");
        }
    }

    #[test]
    fn the_fused_layer_equals_burns_decomposition_with_its_gradients() {
        assert!(super::enabled());
        for slope in [0.2, 0.0] {
            fused_equals_decomposed::<CpuAutodiff>(slope);
            fused_equals_decomposed::<NdArrayAutodiff>(slope);
        }
    }

    #[test]
    fn a_constant_network_passes_gradients_to_its_input_only() {
        // The actor's loss goes through a critic lifted from its inner copy: its parameters
        // are not tracked, the input is.
        let dev = Default::default();
        let mut rng = rand::rngs::StdRng::seed_from_u64(4);
        let net = MlpConfig::new(3, vec![8], 1)
            .with_layer_norm(true)
            .init_with_rng::<CpuAutodiff, _>(&dev, &mut rng);
        let constant = burn::module::Module::no_grad(net);
        let x = Tensor::<CpuAutodiff, 2>::from_data(
            TensorData::new(vec![0.3f32, -0.2, 0.9, 0.1, 0.5, -0.7], [2, 3]),
            &dev,
        )
        .require_grad();
        let grads = constant.forward(x.clone()).sum().backward();
        assert_eq!(x.grad(&grads).unwrap().dims(), [2, 3]);
        assert!(constant.norms[0].gamma.val().grad(&grads).is_none());
    }
}
