//! Gradient penalty (Gulrajani et al. 2017) with an explicit input gradient, since burn's
//! autodiff is first-order only.

use crate::nn::Mlp;
use burn::tensor::{Tensor, backend::Backend};
use serde::{Deserialize, Serialize};

/// How the gradient norm of the penalty is taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum GpNorm {
    /// `mean_i (||grad_x D(x_i)|| - 1)^2`, the textbook form.
    PerSample,
    /// `(||grad_X sum_i D(x_i)||_F - 1)^2` over the whole batch, as the original SAM code.
    Batch,
}

/// `coef * penalty` of the discriminator `disc` at inputs `x` (typically random interpolates
/// of expert and policy `(s, a)` rows). `disc` outputs one logit per row; the gradient is of the
/// logit, as in the original code.
///
/// The input gradient is computed by [`Mlp::input_gradient`] as ordinary tensor operations, so
/// calling `backward` on the result gives the penalty's exact parameter gradients.
///
/// # Shapes
/// - `x`: `[batch, input]`; result `[1]`
pub fn gradient_penalty<B: Backend>(
    disc: &Mlp<B>,
    x: Tensor<B, 2>,
    norm: GpNorm,
    coef: f64,
) -> Tensor<B, 1> {
    gradient_penalty_grouped(disc, x, norm, coef, 1)
}

/// [`gradient_penalty`] over `groups` equal, consecutive groups of rows (the sub-batches of
/// several workers stacked into one batch): `PerSample` is the mean over all rows as before;
/// `Batch` takes one norm per group and averages the groups' penalties, so that the stacked
/// penalty's gradient is the mean of the per-worker ones.
///
/// # Shapes
/// - `x`: `[batch, input]` with `batch` a multiple of `groups`; result `[1]`
pub fn gradient_penalty_grouped<B: Backend>(
    disc: &Mlp<B>,
    x: Tensor<B, 2>,
    norm: GpNorm,
    coef: f64,
    groups: usize,
) -> Tensor<B, 1> {
    gradient_penalty_weighted(disc, x, norm, coef, groups, None)
}

/// [`gradient_penalty_grouped`] with a weight per row of `x` (`None`: all 1). A row of weight 0
/// is left out: `PerSample` is `sum_i w_i (||g_i|| - 1)^2 / sum_i w_i` (0 if every weight is
/// 0), `Batch` takes each group's norm over its rows' gradients times their weights. The
/// discriminator leaves out interpolates that involve DAC's absorbing state
/// ([`crate::absorbing`]): that state is a symbol outside the state space, so the lines from it
/// to the expert's rows constrain nothing that should be smooth, and a penalty on them would
/// cap how much worse than the expert ending an episode can look.
///
/// # Shapes
/// - `x`: `[batch, input]` with `batch` a multiple of `groups`; `weights`: `batch` values;
///   result `[1]`
pub fn gradient_penalty_weighted<B: Backend>(
    disc: &Mlp<B>,
    x: Tensor<B, 2>,
    norm: GpNorm,
    coef: f64,
    groups: usize,
    weights: Option<&[f32]>,
) -> Tensor<B, 1> {
    let device = x.device();
    let (y, trace) = disc.forward_trace(x);
    let g = disc.input_gradient(&trace, y.ones_like());
    let w = weights.map(|w| {
        Tensor::<B, 2>::from_data(
            burn::tensor::TensorData::new(w.to_vec(), [w.len(), 1]),
            &device,
        )
    });
    match norm {
        GpNorm::PerSample => {
            let n = g.powi_scalar(2).sum_dim(1).add_scalar(1e-12).sqrt();
            let p = n.sub_scalar(1.0).powi_scalar(2);
            match (w, weights) {
                (Some(w), Some(ws)) => {
                    let total: f32 = ws.iter().sum();
                    (p * w).sum().div_scalar(total.max(1e-12)) * coef
                }
                _ => p.mean() * coef,
            }
        }
        GpNorm::Batch => {
            let g = match w {
                Some(w) => g * w,
                None => g,
            };
            if groups <= 1 {
                let n = g.powi_scalar(2).sum().add_scalar(1e-12).sqrt();
                return n.sub_scalar(1.0).powi_scalar(2) * coef;
            }
            let [rows, cols] = g.dims();
            let per = rows / groups * cols;
            let n = g
                .reshape([groups, per])
                .powi_scalar(2)
                .sum_dim(1)
                .add_scalar(1e-12)
                .sqrt();
            n.sub_scalar(1.0).powi_scalar(2).mean() * coef
        }
    }
}
