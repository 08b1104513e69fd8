//! TRPO's numerical pieces: exact Fisher-vector products for a Gaussian policy, conjugate
//! gradient, and the max-KL backtracking line search.
//!
//! burn's autodiff is first-order only, so the usual "gradient of (gradient of KL . v)" trick is
//! not available. For a Gaussian policy with a state-independent log-std the Fisher matrix of
//! the mean KL is exactly
//!
//! ```text
//! F = 1/N sum_i J_i^T diag(1 / sigma^2) J_i   (mean-network parameters; J_i = d mu(s_i) / d theta)
//!   + 2 I                                      (log-std parameters; no cross terms)
//! ```
//!
//! [`fisher_vector_product`] computes `J v` with the forward-mode pass [`Mlp::jvp`](crate::nn::Mlp::jvp)
//! and `J^T (.)` with one reverse-mode backward pass: `F v` exactly, without second-order autodiff.

use crate::nn::{GaussianPolicy, Mlp, MlpPoint};
use crate::optim::{FlatGrads, ParamLayout};
use burn::module::AutodiffModule;
use burn::optim::GradientsParams;
use burn::tensor::{Tensor, backend::AutodiffBackend};

/// `(F + damping I) v` for the mean KL of `policy` over the observations `obs` (already
/// normalised), at the current parameters. `v` and the result are flat vectors in
/// [`ParamLayout`] order of `policy`.
///
/// # Shapes
/// - `obs`: `[batch, obs_dim]`; `v`: `[ParamLayout::of(policy).len()]`
pub fn fisher_vector_product<B: AutodiffBackend>(
    policy: &GaussianPolicy<B>,
    obs: Tensor<B::InnerBackend, 2>,
    v: &[f32],
    damping: f64,
) -> Vec<f32> {
    FisherPoint::build(policy, obs, false).product(policy, v, damping)
}

/// [`fisher_vector_product`] at one point for many vectors: `policy` and `obs` are fixed for
/// a whole TRPO step (its conjugate gradient and the step's `F s`), so the mean network's
/// forward pass is kept once ([`Mlp::point`](crate::nn::Mlp::point)) and every product reuses
/// it, without evaluating an activation. The products equal [`fisher_vector_product`]'s bit for
/// bit (networks that [`Mlp::point`](crate::nn::Mlp::point) does not cover take its path).
#[derive(Debug)]
pub struct FisherPoint<B: AutodiffBackend> {
    obs: Tensor<B::InnerBackend, 2>,
    layout: ParamLayout,
    /// The mean network without autodiff, at the point's parameters (`J v`).
    net: Mlp<B::InnerBackend>,
    /// `1 / sigma^2`, `[1, act_dim]`.
    inv_var: Tensor<B::InnerBackend, 2>,
    /// The kept forward pass; `None`: every product from scratch.
    point: Option<MlpPoint<B::InnerBackend>>,
}

impl<B: AutodiffBackend> FisherPoint<B> {
    /// The point of `policy` at the observations `obs` (already normalised).
    ///
    /// # Shapes
    /// - `obs`: `[batch, obs_dim]`
    pub fn new(policy: &GaussianPolicy<B>, obs: Tensor<B::InnerBackend, 2>) -> Self {
        Self::build(policy, obs, true)
    }

    /// With `keep`, the forward pass kept where [`Mlp::point`] covers the network.
    fn build(policy: &GaussianPolicy<B>, obs: Tensor<B::InnerBackend, 2>, keep: bool) -> Self {
        let inner = policy.valid();
        Self {
            layout: ParamLayout::of(policy),
            inv_var: (inner.log_std.val() * (-2.0)).exp().unsqueeze_dim::<2>(0),
            point: if keep {
                inner.net.point(obs.clone())
            } else {
                None
            },
            net: inner.net,
            obs,
        }
    }

    /// `(F + damping I) v` at this point; `policy` must be the one the point was taken of, with
    /// the same parameters.
    ///
    /// # Shapes
    /// - `v`: `[ParamLayout::of(policy).len()]`
    pub fn product(&self, policy: &GaussianPolicy<B>, v: &[f32], damping: f64) -> Vec<f32> {
        let n = self.obs.dims()[0].max(1);
        let obs = || Tensor::from_inner(self.obs.clone());
        // J v, and the mean of the policy for the backward pass J^T (.).
        let (jv, mean) = match &self.point {
            Some(point) => (
                self.net.jvp_at(point, &self.layout, v),
                policy.net.forward_at(obs(), point),
            ),
            None => (
                self.net.jvp(self.obs.clone(), &self.layout, v).1,
                policy.net.forward(obs()),
            ),
        };
        // M J v with M = diag(1 / sigma^2) / N.
        let weighted = jv * self.inv_var.clone() / n as f64;
        // J^T (M J v) = d/dtheta sum(mu(theta) * stop_gradient(M J v)).
        let surrogate = (mean * Tensor::from_inner(weighted)).sum();
        let grads = GradientsParams::from_grads(surrogate.backward(), policy);
        let mut out = FlatGrads::from_grads::<B, _>(policy, &grads).values;
        if let Some(r) = self.layout.range(policy.log_std.id) {
            for i in r {
                out[i] += 2.0 * v[i];
            }
        }
        for (o, x) in out.iter_mut().zip(v) {
            *o += (damping * f64::from(*x)) as f32;
        }
        out
    }
}

/// Solves `A x = b` for a symmetric positive-definite `A` given as a matrix-vector product, by
/// at most `iters` conjugate-gradient iterations (stopping once `r.r < residual_tol`), from
/// `x = 0`. Accumulates in f64.
pub fn conjugate_gradient(
    mut a: impl FnMut(&[f32]) -> Vec<f32>,
    b: &[f32],
    iters: usize,
    residual_tol: f64,
) -> Vec<f32> {
    let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>();
    let mut x = vec![0.0f64; b.len()];
    let mut r: Vec<f64> = b.iter().map(|&v| f64::from(v)).collect();
    let mut p = r.clone();
    let mut rr = dot(&r, &r);
    for _ in 0..iters {
        if rr < residual_tol {
            break;
        }
        let p32: Vec<f32> = p.iter().map(|&v| v as f32).collect();
        let ap: Vec<f64> = a(&p32).into_iter().map(f64::from).collect();
        let pap = dot(&p, &ap);
        if pap <= 0.0 || !pap.is_finite() {
            break;
        }
        let alpha = rr / pap;
        for i in 0..x.len() {
            x[i] += alpha * p[i];
            r[i] -= alpha * ap[i];
        }
        let rr_new = dot(&r, &r);
        let beta = rr_new / rr;
        for i in 0..p.len() {
            p[i] = r[i] + beta * p[i];
        }
        rr = rr_new;
    }
    x.into_iter().map(|v| v as f32).collect()
}

/// How a line search ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineSearch {
    /// The accepted fraction of the full step (`ratio^k`), or `None` if every candidate was
    /// rejected and the parameters stay.
    pub accepted: Option<f64>,
    /// Surrogate improvement of the accepted (or last tried) candidate.
    pub improvement: f64,
    /// Mean KL of the accepted (or last tried) candidate.
    pub kl: f64,
    /// Candidates evaluated.
    pub tries: usize,
}

/// TRPO's backtracking line search (as OpenAI baselines): tries `fraction = ratio^k` for
/// `k = 0..max_backtracks`, where `evaluate(fraction)` returns the candidate's
/// `(surrogate improvement, mean KL)`; accepts the first that is finite, has
/// `KL <= kl_tolerance * max_kl` and a positive improvement.
pub fn backtracking_line_search(
    mut evaluate: impl FnMut(f64) -> (f64, f64),
    max_kl: f64,
    kl_tolerance: f64,
    max_backtracks: usize,
    ratio: f64,
) -> LineSearch {
    let mut out = LineSearch {
        accepted: None,
        improvement: 0.0,
        kl: 0.0,
        tries: 0,
    };
    let mut fraction = 1.0;
    for _ in 0..max_backtracks {
        let (improvement, kl) = evaluate(fraction);
        out.tries += 1;
        out.improvement = improvement;
        out.kl = kl;
        if improvement.is_finite()
            && kl.is_finite()
            && kl <= kl_tolerance * max_kl
            && improvement > 0.0
        {
            out.accepted = Some(fraction);
            return out;
        }
        fraction *= ratio;
    }
    out
}

/// The natural-gradient step scaled to the trust region: with `s = F^-1 g` (from
/// [`conjugate_gradient`]) and `shs = s . F s`, returns `s * sqrt(2 max_kl / shs)` (the step whose
/// quadratic KL model equals `max_kl`) and the expected improvement `g . step`.
pub fn trust_region_step(s: &[f32], fs: &[f32], g: &[f32], max_kl: f64) -> (Vec<f32>, f64) {
    let shs: f64 = s
        .iter()
        .zip(fs)
        .map(|(a, b)| f64::from(*a) * f64::from(*b))
        .sum();
    if shs <= 0.0 || !shs.is_finite() {
        return (vec![0.0; s.len()], 0.0);
    }
    let scale = (2.0 * max_kl / shs).sqrt();
    let step: Vec<f32> = s.iter().map(|&x| (f64::from(x) * scale) as f32).collect();
    let expected = step
        .iter()
        .zip(g)
        .map(|(a, b)| f64::from(*a) * f64::from(*b))
        .sum();
    (step, expected)
}
