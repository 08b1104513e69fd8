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
    let (y, trace) = disc.forward_trace(x);
    let g = disc.input_gradient(&trace, y.ones_like());
    match norm {
        GpNorm::PerSample => {
            let n = g.powi_scalar(2).sum_dim(1).add_scalar(1e-12).sqrt();
            n.sub_scalar(1.0).powi_scalar(2).mean() * coef
        }
        GpNorm::Batch if groups <= 1 => {
            let n = g.powi_scalar(2).sum().add_scalar(1e-12).sqrt();
            n.sub_scalar(1.0).powi_scalar(2) * coef
        }
        GpNorm::Batch => {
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
