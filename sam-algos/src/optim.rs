//! Optimisation helpers: flat gradient vectors (for averaging across workers and global-norm
//! clipping), Adam with the paper's epsilon, Polyak target updates.

use burn::module::{AutodiffModule, Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::optim::{Adam, AdamConfig, GradientsParams, Optimizer, adaptor::OptimizerAdaptor};
use burn::tensor::backend::{AutodiffBackend, Backend};
use burn::tensor::{Tensor, TensorData};

/// Adam with `epsilon = 1e-8` (PyTorch's and TensorFlow's; burn defaults to 1e-5), betas
/// (0.9, 0.999), no weight decay (weight decay is added to the loss where the paper asks).
pub fn adam<B: AutodiffBackend, M: AutodiffModule<B>>() -> OptimizerAdaptor<Adam, M, B> {
    AdamConfig::new().with_epsilon(1e-8).init()
}

/// A module's gradients as one flat `f32` vector in the module's fixed parameter order.
///
/// Parameters without a gradient contribute zeros, so that every worker's vector has the same
/// layout and can be averaged element-wise.
#[derive(Debug, Clone, PartialEq)]
pub struct FlatGrads {
    ids: Vec<ParamId>,
    shapes: Vec<Vec<usize>>,
    /// The values, concatenated.
    pub values: Vec<f32>,
}

struct Collect<'a, B: AutodiffBackend> {
    grads: &'a GradientsParams,
    out: FlatGrads,
    _b: std::marker::PhantomData<B>,
}

impl<B: AutodiffBackend> ModuleVisitor<B> for Collect<'_, B> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<B, D>>) {
        let shape = param.val().dims().to_vec();
        let n: usize = shape.iter().product();
        match self.grads.get::<B::InnerBackend, D>(param.id) {
            Some(g) => self
                .out
                .values
                .extend(g.into_data().into_vec::<f32>().expect("f32 gradients")),
            None => self.out.values.extend(std::iter::repeat_n(0.0, n)),
        }
        self.out.ids.push(param.id);
        self.out.shapes.push(shape);
    }
}

impl FlatGrads {
    /// Flattens the gradients of `module`'s parameters.
    pub fn from_grads<B: AutodiffBackend, M: AutodiffModule<B>>(
        module: &M,
        grads: &GradientsParams,
    ) -> Self {
        let mut c = Collect::<B> {
            grads,
            out: FlatGrads {
                ids: Vec::new(),
                shapes: Vec::new(),
                values: Vec::new(),
            },
            _b: std::marker::PhantomData,
        };
        module.visit(&mut c);
        c.out
    }

    /// The global L2 norm.
    pub fn norm(&self) -> f64 {
        self.values
            .iter()
            .map(|&g| f64::from(g) * f64::from(g))
            .sum::<f64>()
            .sqrt()
    }

    /// Scales the vector so that its global norm is at most `max_norm`; returns the norm before.
    pub fn clip_global_norm(&mut self, max_norm: f64) -> f64 {
        let norm = self.norm();
        if norm > max_norm && norm > 0.0 {
            let s = (max_norm / norm) as f32;
            self.values.iter_mut().for_each(|g| *g *= s);
        }
        norm
    }

    /// Back to burn's gradient container, on `device`.
    pub fn to_params<B: AutodiffBackend>(&self, device: &B::Device) -> GradientsParams {
        let mut grads = GradientsParams::new();
        let mut offset = 0;
        for (id, shape) in self.ids.iter().zip(&self.shapes) {
            let n: usize = shape.iter().product();
            let data = TensorData::new(self.values[offset..offset + n].to_vec(), shape.clone());
            offset += n;
            match shape.len() {
                1 => grads.register::<B::InnerBackend, 1>(*id, Tensor::from_data(data, device)),
                2 => grads.register::<B::InnerBackend, 2>(*id, Tensor::from_data(data, device)),
                3 => grads.register::<B::InnerBackend, 3>(*id, Tensor::from_data(data, device)),
                d => panic!("parameters of rank {d} are not used by sam networks"),
            }
        }
        grads
    }
}

struct Flatten<B: Backend> {
    out: Vec<Tensor<B, 1>>,
}

impl<B: Backend> ModuleVisitor<B> for Flatten<B> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<B, D>>) {
        let v = param.val();
        let n = v.shape().num_elements();
        self.out.push(v.reshape([n]));
    }
}

struct Blend<B: Backend> {
    source: std::vec::IntoIter<Tensor<B, 1>>,
    tau: f64,
}

impl<B: Backend> ModuleMapper<B> for Blend<B> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<B, D>>) -> Param<Tensor<B, D>> {
        let s = self
            .source
            .next()
            .expect("target and online networks have the same structure");
        param.map(|t| {
            let dims = t.dims();
            t * (1.0 - self.tau) + s.reshape(dims) * self.tau
        })
    }
}

/// Polyak update of a target network from its online network:
/// `target <- (1 - tau) * target + tau * online`, parameter by parameter in module order.
///
/// The online network may live on the autodiff backend; the target lives on the inner one.
pub fn polyak_update<B: AutodiffBackend, M: AutodiffModule<B>>(
    target: M::InnerModule,
    online: &M,
    tau: f64,
) -> M::InnerModule {
    let mut f = Flatten::<B::InnerBackend> { out: Vec::new() };
    online.valid().visit(&mut f);
    let mut blend = Blend {
        source: f.out.into_iter(),
        tau,
    };
    target.map(&mut blend)
}

/// Copies every parameter value of `source` into a module of the same structure (used to
/// publish an updated online network to a non-autodiff acting copy without reallocating ids).
pub fn copy_params<B: Backend, M: Module<B>>(target: M, source: &M) -> M {
    let mut f = Flatten::<B> { out: Vec::new() };
    source.visit(&mut f);
    target.map(&mut Blend {
        source: f.out.into_iter(),
        tau: 1.0,
    })
}

/// One optimiser step with the gradients clipped to a global L2 norm (over all of the module's
/// parameters together, unlike burn's per-tensor clipping). Returns the updated module and the
/// norm before clipping.
pub fn step_clipped<B: AutodiffBackend, M: AutodiffModule<B>, O: Optimizer<M, B>>(
    optim: &mut O,
    lr: f64,
    module: M,
    grads: &GradientsParams,
    max_norm: f64,
    device: &B::Device,
) -> (M, f64) {
    let mut flat = FlatGrads::from_grads::<B, M>(&module, grads);
    let norm = flat.clip_global_norm(max_norm);
    let grads = flat.to_params::<B>(device);
    (optim.step(lr, module, grads), norm)
}
