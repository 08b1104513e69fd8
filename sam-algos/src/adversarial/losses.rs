//! The discriminator's loss (logistic, label smoothing, entropy bonus) and the reward variants
//! as functions of its logits.

use super::*;

/// The discriminator's loss on one update's logits `l` (`D = sigmoid(l)`): the logistic loss
/// with expert labels `labels` and policy rows labelled 0,
/// `mean_e[y softplus(-l) + (1 - y) softplus(l)] + mean_p[softplus(l)]`, and the entropy bonus
/// `entropy_coef * mean(H(l))` over the expert and the policy rows together, with
/// `H(l) = softplus(l) - sigmoid(l) l` the Bernoulli entropy of `D` in nats. The update
/// minimises `loss - bonus`; the bonus is `None` when `entropy_coef` is 0 (nothing is added
/// to the graph, so runs without it are unchanged).
///
/// # Shapes
/// - `expert_logits`, `labels`: `[n_e, 1]`; `policy_logits`: `[n_p, 1]`; both outputs `[1]`
pub fn discriminator_loss<B: burn::tensor::backend::Backend>(
    expert_logits: Tensor<B, 2>,
    policy_logits: Tensor<B, 2>,
    labels: Tensor<B, 2>,
    entropy_coef: f64,
) -> (Tensor<B, 1>, Option<Tensor<B, 1>>) {
    let (le, lp, y) = (expert_logits, policy_logits, labels);
    let bonus = (entropy_coef != 0.0).then(|| {
        let l = Tensor::cat(vec![le.clone(), lp.clone()], 0);
        let entropy = activation::softplus(l.clone(), 1.0) - activation::sigmoid(l.clone()) * l;
        entropy.mean().mul_scalar(entropy_coef)
    });
    // BCE with logits: y * softplus(-l) + (1 - y) * softplus(l).
    let loss_e = (y.clone() * activation::softplus(-le.clone(), 1.0)
        + (y.neg().add_scalar(1.0)) * activation::softplus(le, 1.0))
    .mean();
    let loss_p = activation::softplus(lp, 1.0).mean();
    (loss_e + loss_p, bonus)
}

pub(super) fn reward_from_logits<B: burn::tensor::backend::Backend>(
    logits: Tensor<B, 2>,
    kind: RewardKind,
) -> Tensor<B, 2> {
    match kind {
        RewardKind::Saturating => (activation::sigmoid(logits).neg().add_scalar(1.0 + 1e-8))
            .log()
            .neg(),
        RewardKind::NonSaturating => activation::sigmoid(logits).add_scalar(1e-8).log(),
        RewardKind::Logit => logits,
    }
}

/// The fraction of `v` for which `pred` holds (0 for an empty slice).
pub(super) fn fraction(v: &[f32], pred: impl Fn(f32) -> bool) -> f64 {
    v.iter().filter(|&&x| pred(x)).count() as f64 / v.len().max(1) as f64
}

pub(super) fn mean(v: &[f32]) -> f64 {
    v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len().max(1) as f64
}

#[cfg(test)]
mod reward_tests {
    use super::*;

    type B = burn::backend::NdArray;

    fn rewards(kind: RewardKind, logits: &[f32]) -> Vec<f32> {
        let dev = Default::default();
        values(reward_from_logits(tensor2::<B>(logits, 1, &dev), kind))
    }

    #[test]
    fn reward_variants_match_their_formulas() {
        let logits = [-2.0_f32, 0.0, 3.0];
        let sig = |l: f32| 1.0 / (1.0 + (-l).exp());
        let sat = rewards(RewardKind::Saturating, &logits);
        let non = rewards(RewardKind::NonSaturating, &logits);
        let logit = rewards(RewardKind::Logit, &logits);
        for (i, &l) in logits.iter().enumerate() {
            let d = sig(l);
            assert!((sat[i] - -(1.0 - d + 1e-8).ln()).abs() < 1e-6, "{sat:?}");
            assert!((non[i] - (d + 1e-8).ln()).abs() < 1e-6, "{non:?}");
            assert_eq!(logit[i], l);
            // log D - log(1 - D) is the sum of the other two.
            assert!((logit[i] - (non[i] + sat[i])).abs() < 1e-5);
        }
        // At D = 1/2: ln 2, -ln 2 and 0.
        assert!((sat[1] - std::f32::consts::LN_2).abs() < 1e-6);
        assert!((non[1] + std::f32::consts::LN_2).abs() < 1e-6);
        assert!(sat.iter().all(|&r| r >= 0.0) && non.iter().all(|&r| r <= 0.0));
    }
}
