//! Cost of TRPO's Fisher-vector products at the GAIL policy's sizes (Hopper: 11 observations, 3
//! actions, 100-100 tanh mean network, 1 024 observations per step): the 11 products of one
//! step (10 conjugate-gradient iterations and `F s`), each from scratch
//! (`fisher_vector_product`) against a kept point (`FisherPoint`: one forward pass kept, then
//! products without evaluating tanh; bit-identical results). One thread.
//! Run: `cargo bench -p sam-algos --bench trpo`.
#![allow(missing_docs)] // criterion_group! generates undocumented items

// The allocator of the examples (examples/common/alloc.rs), so that these figures are theirs.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use criterion::{Criterion, criterion_group, criterion_main};
use rand::{SeedableRng, rngs::StdRng};
use sam_algos::gail::trpo::{FisherPoint, fisher_vector_product};
use sam_algos::nn::{Activation, GaussianPolicy, tensor2};
use sam_algos::optim::ParamLayout;
use sam_algos::{Cpu, CpuAutodiff};
use std::hint::black_box;

const OBS: usize = 11;
const ACT: usize = 3;
const BATCH: usize = 1024;
/// Conjugate-gradient iterations (`cg_iters`, 10) plus the step's `F s`.
const PRODUCTS: usize = 11;

fn data(n: usize, k: f32) -> Vec<f32> {
    (0..n).map(|i| (i as f32 * k).sin()).collect()
}

fn bench(c: &mut Criterion) {
    let dev = Default::default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let cfg = GaussianPolicy::<CpuAutodiff>::config(OBS, ACT, &[100, 100], Activation::Tanh);
    let mut rng = StdRng::seed_from_u64(0);
    let policy = GaussianPolicy::<CpuAutodiff>::with_rng(&cfg, 0.0, &dev, &mut rng);
    let obs = tensor2::<Cpu>(&data(BATCH * OBS, 0.37), OBS, &dev);
    let v = data(ParamLayout::of(&policy).len(), 0.11);
    let mut g = c.benchmark_group("trpo_step_fisher_products");
    g.sample_size(20);
    g.bench_function("plain", |b| {
        pool.install(|| {
            b.iter(|| {
                for _ in 0..PRODUCTS {
                    black_box(fisher_vector_product(&policy, obs.clone(), &v, 0.1));
                }
            })
        })
    });
    g.bench_function("kept_point", |b| {
        pool.install(|| {
            b.iter(|| {
                let fisher = FisherPoint::new(&policy, obs.clone());
                for _ in 0..PRODUCTS {
                    black_box(fisher.product(&policy, &v, 0.1));
                }
            })
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
