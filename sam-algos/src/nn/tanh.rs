//! tanh for training that keeps its output for the backward pass.
//!
//! burn-autodiff's tanh keeps its input and evaluates tanh once more in the backward pass (to
//! form `1 - tanh(x)^2`). On the CPU backends tanh is glibc's scalar `tanhf`, the most
//! expensive element-wise operation of the tanh networks (GAIL's policy and value function,
//! BC's policy, the actors' output layer): this node keeps the output `t` and forms `1 - t t`
//! from it. The operations are burn's own on the same values (`float_tanh` forward;
//! `float_powi_scalar(t, 2)`, `float_neg`, `float_add_scalar(1)` and `float_mul` with the
//! upstream gradient backward), so values and gradients are bit for bit burn's: no run changes.

use burn::backend::Autodiff;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind, unary};
use burn::tensor::backend::{AutodiffBackend, Backend};
use burn::tensor::{Tensor, TensorPrimitive};
use std::any::TypeId;

/// The backward step: the upstream gradient times `1 - t^2`, `t` the kept output.
#[derive(Debug)]
struct TanhBackward;

impl<I: Backend> Backward<I, 1> for TanhBackward {
    type State = I::FloatTensorPrimitive;

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let t = ops.state;
        unary::<I, _>(ops.parents, ops.node, grads, |grad| {
            let slope =
                I::float_add_scalar(I::float_neg(I::float_powi_scalar(t, 2.into())), 1f32.into());
            I::float_mul(grad, slope)
        });
    }
}

fn tanh_autodiff<I: Backend, const D: usize>(x: Tensor<Autodiff<I>, D>) -> Tensor<Autodiff<I>, D> {
    let x = x.into_primitive().tensor();
    let out = match TanhBackward
        .prepare::<NoCheckpointing>([x.node.clone()])
        .compute_bound()
        .stateful()
    {
        OpsKind::Tracked(prep) => {
            let t = I::float_tanh(x.primitive);
            prep.finish(t.clone(), t)
        }
        OpsKind::UnTracked(prep) => prep.finish(I::float_tanh(x.primitive)),
    };
    Tensor::from_primitive(TensorPrimitive::Float(out))
}

/// `tanh(x)`: for the crate's CPU backends with autodiff as the node that keeps its output,
/// for every other backend burn's.
pub(crate) fn tanh<B: Backend, const D: usize>(x: Tensor<B, D>) -> Tensor<B, D> {
    use super::fused::cast;
    fn on<B: Backend, I: Backend, const D: usize>(x: Tensor<B, D>) -> Tensor<B, D> {
        // `B` is `Autodiff<I>` here (the caller compared the type ids): both casts succeed.
        cast::<_, Tensor<Autodiff<I>, D>>(x.clone())
            .map(tanh_autodiff)
            .and_then(cast)
            .unwrap_or_else(|| burn::tensor::activation::tanh(x))
    }
    let b = TypeId::of::<B>();
    if b == TypeId::of::<crate::CpuAutodiff>() {
        on::<B, crate::Cpu, D>(x)
    } else if b == TypeId::of::<crate::NdArrayAutodiff>() {
        on::<B, <crate::NdArrayAutodiff as AutodiffBackend>::InnerBackend, D>(x)
    } else {
        burn::tensor::activation::tanh(x)
    }
}

#[cfg(test)]
mod tests {
    use crate::{CpuAutodiff, NdArrayAutodiff};
    use burn::tensor::backend::AutodiffBackend;
    use burn::tensor::{Tensor, TensorData};

    fn bits<B: burn::tensor::backend::Backend, const D: usize>(t: Tensor<B, D>) -> Vec<u32> {
        t.into_data()
            .into_vec::<f32>()
            .unwrap()
            .iter()
            .map(|x| x.to_bits())
            .collect()
    }

    /// Output and input gradient, bit for bit burn's tanh, over a range that covers the small,
    /// the ordinary and the saturated arguments, with a non-uniform upstream gradient; and the
    /// gradient through two uses of the same input (accumulation).
    fn same_as_burn<B: AutodiffBackend>() {
        let dev = Default::default();
        let xs: Vec<f32> = (0..12 * 9)
            .map(|i| ((i as f32) * 0.731).sin() * 12.0 / (1 + i % 7) as f32)
            .collect();
        let up: Vec<f32> = (0..12 * 9).map(|i| ((i as f32) * 0.29).cos()).collect();
        let run = |ours: bool| {
            let x = Tensor::<B, 2>::from_data(TensorData::new(xs.clone(), [12, 9]), &dev)
                .require_grad();
            let f = |t: Tensor<B, 2>| {
                if ours {
                    super::tanh(t)
                } else {
                    burn::tensor::activation::tanh(t)
                }
            };
            let y = f(x.clone());
            let y2 = f(x.clone() * 0.5);
            let up = Tensor::<B, 2>::from_data(TensorData::new(up.clone(), [12, 9]), &dev);
            let grads = (y.clone() * up + y2).sum().backward();
            (bits(y.inner()), bits(x.grad(&grads).unwrap()))
        };
        let (ours, theirs) = (run(true), run(false));
        assert_eq!(ours.0, theirs.0, "outputs");
        assert_eq!(ours.1, theirs.1, "input gradients");
    }

    #[test]
    fn the_kept_output_tanh_equals_burns_bit_for_bit() {
        same_as_burn::<CpuAutodiff>();
        same_as_burn::<NdArrayAutodiff>();
    }
}
