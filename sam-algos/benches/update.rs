//! Cost of one critic update (64-64 leaky ReLU + layer norm, Adam) at batch 32 and 256, of
//! batch-1 actor inference, and of SAM's n-step re-scoring (a 64-64 leaky-ReLU + layer-norm
//! discriminator forward over the 32 x 96 = 3 072 transitions of a batch's windows, no autodiff),
//! on burn's ndarray and flex backends, one thread.
//! Run: `cargo bench -p sam-algos --bench update`.
#![allow(missing_docs)] // criterion_group! generates undocumented items

// The allocator of the examples (examples/common/alloc.rs), so that these figures are theirs.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use burn::backend::{Autodiff, Flex, NdArray};
use burn::optim::{GradientsParams, Optimizer};
use burn::tensor::backend::Backend;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use sam_algos::nn::{Activation, DeterministicActor, Init, MlpConfig, QNetwork, tensor2};
use sam_algos::optim::adam;
use sam_core::BoxSpace;
use std::hint::black_box;

const OBS: usize = 11;
const ACT: usize = 3;

fn data(n: usize, d: usize, k: f32) -> Vec<f32> {
    (0..n * d).map(|i| (i as f32 * k).sin()).collect()
}

fn bench_backend<B: Backend>(c: &mut Criterion, name: &str) {
    type A<B> = Autodiff<B>;
    let dev = Default::default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut g = c.benchmark_group(format!("critic_update_{name}"));
    for batch in [32usize, 256] {
        let obs = data(batch, OBS, 0.37);
        let act = data(batch, ACT, 0.11);
        let y = data(batch, 1, 0.7);
        let mut q = QNetwork::<A<B>>::new(
            OBS,
            ACT,
            &[64, 64],
            Activation::LeakyRelu(0.2),
            true,
            Init::HeNormal,
            &dev,
        );
        let mut opt = adam::<A<B>, QNetwork<A<B>>>();
        g.bench_with_input(BenchmarkId::from_parameter(batch), &batch, |b, _| {
            pool.install(|| {
                b.iter(|| {
                    let pred = q.forward(tensor2(&obs, OBS, &dev), tensor2(&act, ACT, &dev));
                    let loss = (pred - tensor2::<A<B>>(&y, 1, &dev)).powi_scalar(2).mean();
                    let grads = GradientsParams::from_grads(loss.backward(), &q);
                    q = opt.step(1e-3, q.clone(), grads);
                })
            })
        });
    }
    g.finish();
    let space = BoxSpace::new(vec![-1.0; ACT], vec![1.0; ACT]).unwrap();
    let actor = DeterministicActor::<B>::new(
        OBS,
        &space,
        &[64, 64],
        Activation::LeakyRelu(0.2),
        true,
        Init::HeNormal,
        &dev,
    );
    let o = data(1, OBS, 0.3);
    c.bench_function(&format!("actor_inference_batch1_{name}"), |b| {
        pool.install(|| b.iter(|| black_box(actor.forward(tensor2(&o, OBS, &dev)).into_data())))
    });
    let disc = MlpConfig::new(OBS + ACT, vec![64, 64], 1)
        .with_activation(Activation::LeakyRelu(0.2))
        .with_layer_norm(true)
        .init::<B>(&dev);
    let rows = data(32 * 96, OBS + ACT, 0.21);
    c.bench_function(&format!("disc_rescore_3072_{name}"), |b| {
        pool.install(|| {
            b.iter(|| black_box(disc.forward(tensor2(&rows, OBS + ACT, &dev)).into_data()))
        })
    });
}

fn bench(c: &mut Criterion) {
    bench_backend::<NdArray<f32>>(c, "ndarray");
    bench_backend::<Flex>(c, "flex");
}

criterion_group!(benches, bench);
criterion_main!(benches);
