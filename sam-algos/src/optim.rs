//! Optimisation helpers: flat gradient vectors (for averaging across workers and global-norm
//! clipping), Adam with the paper's epsilon, Polyak target updates.

use burn::module::{AutodiffModule, Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::optim::{Adam, AdamConfig, GradientsParams, Optimizer, adaptor::OptimizerAdaptor};
use burn::tensor::backend::{AutodiffBackend, Backend};
use burn::tensor::{Tensor, TensorData};
use serde::{Deserialize, Serialize};

/// How a learning rate moves over a run, as a function of the run's progress (the fraction of
/// the interaction budget already spent, in `[0, 1]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LrSchedule {
    /// The configured rate throughout.
    #[default]
    Constant,
    /// Linearly annealed from the configured rate to 0 at the end of the budget (OpenAI
    /// baselines' `ppo2` on MuJoCo: `lr = 3e-4 * f` with `f` the fraction of updates left).
    Linear,
}

impl LrSchedule {
    /// The factor the configured rate is multiplied by at `progress` (clamped to `[0, 1]`).
    ///
    /// ```
    /// use sam_algos::optim::LrSchedule;
    /// assert_eq!(LrSchedule::Constant.factor(0.75), 1.0);
    /// assert_eq!(LrSchedule::Linear.factor(0.75), 0.25);
    /// assert_eq!(LrSchedule::Linear.factor(1.5), 0.0);
    /// ```
    #[must_use]
    pub fn factor(self, progress: f64) -> f64 {
        match self {
            Self::Constant => 1.0,
            Self::Linear => 1.0 - progress.clamp(0.0, 1.0),
        }
    }
}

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

/// Where each parameter of a module sits in a flat vector (the module's fixed visiting order,
/// the same as [`FlatGrads`]'s).
#[derive(Debug, Clone, PartialEq)]
pub struct ParamLayout {
    entries: Vec<(ParamId, Vec<usize>, usize)>,
    len: usize,
}

struct LayoutVisitor {
    out: ParamLayout,
}

impl<B: Backend> ModuleVisitor<B> for LayoutVisitor {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<B, D>>) {
        let shape = param.val().dims().to_vec();
        let n: usize = shape.iter().product();
        self.out.entries.push((param.id, shape, self.out.len));
        self.out.len += n;
    }
}

impl ParamLayout {
    /// The layout of `module`'s parameters.
    pub fn of<B: Backend, M: Module<B>>(module: &M) -> Self {
        let mut v = LayoutVisitor {
            out: ParamLayout {
                entries: Vec::new(),
                len: 0,
            },
        };
        module.visit(&mut v);
        v.out
    }

    /// The shape of every parameter, in visiting order.
    pub fn shapes(&self) -> Vec<&[usize]> {
        self.entries.iter().map(|e| e.1.as_slice()).collect()
    }

    /// Total number of scalars.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the module has no parameters.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The offset range of parameter `id` in a flat vector, if it belongs to the module.
    pub fn range(&self, id: ParamId) -> Option<std::ops::Range<usize>> {
        self.entries
            .iter()
            .find(|e| e.0 == id)
            .map(|(_, shape, off)| *off..*off + shape.iter().product::<usize>())
    }

    /// Parameter `id`'s slice of `flat` as a tensor of its shape (zeros if `id` is absent).
    ///
    /// # Panics
    /// If `flat` is shorter than the layout (an internal invariant of the callers).
    pub fn tensor<B: Backend, const D: usize>(
        &self,
        id: ParamId,
        flat: &[f32],
        zeros_like: [usize; D],
        device: &B::Device,
    ) -> Tensor<B, D> {
        match self.entries.iter().find(|e| e.0 == id) {
            Some((_, shape, off)) => {
                let n: usize = shape.iter().product();
                Tensor::from_data(
                    TensorData::new(flat[*off..*off + n].to_vec(), shape.clone()),
                    device,
                )
            }
            None => Tensor::zeros(zeros_like, device),
        }
    }
}

/// A module's parameter values as one flat vector, in [`ParamLayout`] order.
pub fn flat_params<B: Backend, M: Module<B>>(module: &M) -> Vec<f32> {
    let mut f = Flatten::<B> { out: Vec::new() };
    module.visit(&mut f);
    f.out
        .into_iter()
        .flat_map(|t| t.into_data().into_vec::<f32>().expect("f32 parameters"))
        .collect()
}

struct SetFlat<'a> {
    flat: &'a [f32],
    offset: usize,
}

impl<B: Backend> ModuleMapper<B> for SetFlat<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<B, D>>) -> Param<Tensor<B, D>> {
        param.map(|t| {
            let dims = t.dims();
            let n: usize = dims.iter().product();
            let require_grad = t.is_require_grad();
            let data = TensorData::new(self.flat[self.offset..self.offset + n].to_vec(), dims);
            self.offset += n;
            let fresh = Tensor::from_data(data, &t.device());
            if require_grad {
                fresh.require_grad()
            } else {
                fresh
            }
        })
    }
}

/// The module with its parameter values replaced by `flat` (in [`ParamLayout`] order). Ids are
/// kept, and parameters that required gradients are fresh autodiff leaves again.
///
/// # Panics
/// If `flat` does not have [`ParamLayout::len`] values (an internal invariant of the callers).
pub fn set_flat_params<B: Backend, M: Module<B>>(module: M, flat: &[f32]) -> M {
    assert_eq!(
        flat.len(),
        ParamLayout::of::<B, M>(&module).len(),
        "flat parameter vector of the wrong length"
    );
    module.map(&mut SetFlat { flat, offset: 0 })
}

/// `module` with rank 0's parameter values ([`crate::parallel::AllReduce::broadcast`]);
/// unchanged in a group of one.
pub fn broadcast_module<B, M, G>(group: &G, module: M) -> M
where
    B: burn::tensor::backend::Backend,
    M: burn::module::Module<B>,
    G: crate::parallel::AllReduce + ?Sized,
{
    if group.size() <= 1 {
        return module;
    }
    let mut flat = flat_params(&module);
    group.broadcast(&mut flat);
    set_flat_params(module, &flat)
}

/// Averages gradients over the group (fixed rank order), clips them to a global norm and
/// applies the optimiser: every member ends with identical parameters.
pub fn apply_averaged<
    B: AutodiffBackend,
    M: AutodiffModule<B>,
    O: Optimizer<M, B>,
    G: crate::parallel::AllReduce + ?Sized,
>(
    opt: &mut O,
    lr: f64,
    module: M,
    grads: &GradientsParams,
    clip: f64,
    group: &G,
    device: &B::Device,
) -> M {
    let flat = FlatGrads::from_grads::<B, M>(&module, grads);
    apply_flat_averaged(opt, lr, module, flat, clip, group, device)
}

/// [`apply_averaged`] for gradients already flattened (e.g. computed on another thread).
pub fn apply_flat_averaged<
    B: AutodiffBackend,
    M: AutodiffModule<B>,
    O: Optimizer<M, B>,
    G: crate::parallel::AllReduce + ?Sized,
>(
    opt: &mut O,
    lr: f64,
    module: M,
    mut flat: FlatGrads,
    clip: f64,
    group: &G,
    device: &B::Device,
) -> M {
    group.mean(&mut flat.values);
    flat.clip_global_norm(clip);
    opt.step(lr, module, flat.to_params::<B>(device))
}
