//! One full SAM iteration at Hopper sizes with full 96-step windows (every collector's replay
//! pre-filled with 32 1 000-step expert episodes, the four shipped ones eight times: a replay
//! as after ~130 000 interactions, where sampled windows rarely overlap), W = 1, 2, 4
//! collectors: the batched learner (one learner thread, a compute pool of 2) against the engine
//! of one learner thread per collector averaging gradients (`threads = W`, one-thread pools: the
//! engine before the batched learner), and at W = 4 the batched learner with the rewards stored
//! at collection (`rescore_rewards = false`, the authors' timing). At W = 4 each also without
//! the fused hidden layer (`nn::fused::set_enabled(false)`: burn's decomposition, the build
//! before it), so the previous and the current training path run side by side.
//! An iteration is 4 env steps per collector and 20 training steps of 1 discriminator and 3
//! actor-critic updates. Also the window re-scoring alone (4 x 32 x 96 = 12 288 rows through the
//! 64-64 discriminator) against its FLOP count and this machine's single-core matmul rate.
//!
//! Run: `cargo bench -p sam-algos --bench iteration` (nothing else running; 2 cores).
#![allow(missing_docs)] // criterion_group! generates undocumented items

// The allocator of the examples (examples/common/alloc.rs), so that these figures are theirs.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use burn::tensor::Tensor;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use sam_algos::nn::tensor2;
use sam_algos::parallel::{AllReduce, Single, ThreadGroup, in_pool};
use sam_algos::sam::{Collector, SamLearner, SamNetworks};
use sam_algos::{Cpu, CpuAutodiff, SamConfig};
use sam_core::Env;
use sam_data::{Demonstrations, Transition};
use std::hint::black_box;
use std::time::{Duration, Instant};

type B = CpuAutodiff;

fn demos() -> Demonstrations {
    Demonstrations::load(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/demos/Hopper-v5.npz"),
    )
    .expect("shipped Hopper demonstrations")
}

fn env() -> Box<dyn Env> {
    Box::new(sam_envs::make("Hopper-v5").expect("Hopper-v5"))
}

/// A learner over collectors `ranks`, every replay holding the demonstrations' transitions
/// (full windows), every env started.
fn setup<G: AllReduce>(
    cfg: &SamConfig,
    group: G,
    ranks: std::ops::Range<usize>,
    d: &Demonstrations,
) -> (SamLearner<B, G>, Vec<Collector<Cpu>>) {
    let dev = Default::default();
    let probe = env();
    let space = probe.action_space().clone();
    let obs_dim = probe.observation_space().dim();
    let nets = SamNetworks::<B>::new(obs_dim, &space, cfg, &dev);
    let learner =
        SamLearner::new(nets, obs_dim, &space, Some(d), cfg.clone(), group, &dev).unwrap();
    let mut collectors: Vec<_> = ranks
        .map(|k| Collector::new(k, env(), learner.policy().0, cfg, &dev).unwrap())
        .collect();
    for c in &mut collectors {
        for t in d.trajectories.iter().cycle().take(32) {
            for i in 0..t.len() {
                let (o, a) = (obs_dim, space.dim());
                c.store(Transition {
                    obs: &t.obs[i * o..(i + 1) * o],
                    action: &t.actions[i * a..(i + 1) * a],
                    reward: t.rewards[i] as f32,
                    next_obs: &t.next_obs[i * o..(i + 1) * o],
                    terminated: t.terminated[i],
                    truncated: t.truncated[i],
                })
                .unwrap();
            }
        }
    }
    learner.start(&mut collectors).unwrap();
    (learner, collectors)
}

fn iteration<G: AllReduce>(l: &mut SamLearner<B, G>, c: &mut [Collector<Cpu>]) {
    l.collect(c).unwrap();
    for _ in 0..l.config().train_steps {
        l.train_step(c).unwrap();
    }
}

/// `iters` iterations of the batched learner over `w` collectors.
fn batched(
    w: usize,
    rescore_rewards: bool,
    fused: bool,
    iters: u64,
    d: &Demonstrations,
) -> Duration {
    sam_algos::nn::fused::set_enabled(fused);
    let cfg = SamConfig {
        workers: w,
        rescore_rewards,
        ..SamConfig::default()
    };
    in_pool(cfg.update_threads, || {
        let (mut l, mut c) = setup(&cfg, Single, 0..w, d);
        // Warm-up (with stored rewards, this also scores the pre-filled rows once).
        for _ in 0..3 {
            iteration(&mut l, &mut c);
        }
        let t = Instant::now();
        for _ in 0..iters {
            iteration(&mut l, &mut c);
        }
        t.elapsed()
    })
    .unwrap()
}

/// `iters` iterations of `w` learner threads of one collector each, averaging gradients.
fn threaded(w: usize, fused: bool, iters: u64, d: &Demonstrations) -> Duration {
    sam_algos::nn::fused::set_enabled(fused);
    let cfg = SamConfig {
        workers: w,
        threads: w,
        update_threads: 1,
        ..SamConfig::default()
    };
    let times: Vec<Duration> = std::thread::scope(|s| {
        let handles: Vec<_> = ThreadGroup::new(w)
            .into_iter()
            .map(|g| {
                let cfg = cfg.clone();
                s.spawn(move || {
                    in_pool(1, || {
                        let r = g.rank();
                        let (mut l, mut c) = setup(&cfg, g, r..r + 1, d);
                        iteration(&mut l, &mut c);
                        let t = Instant::now();
                        for _ in 0..iters {
                            iteration(&mut l, &mut c);
                        }
                        t.elapsed()
                    })
                    .unwrap()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    times.into_iter().max().unwrap_or_default()
}

fn bench_iteration(c: &mut Criterion) {
    let d = demos().first(4).unwrap();
    let mut g = c.benchmark_group("sam_iteration_hopper_full_windows");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    for w in [1usize, 2, 4] {
        g.bench_with_input(BenchmarkId::new("batched", w), &w, |b, &w| {
            b.iter_custom(|iters| batched(w, true, true, iters, &d))
        });
        if w == 4 {
            g.bench_with_input(BenchmarkId::new("batched_unfused", w), &w, |b, &w| {
                b.iter_custom(|iters| batched(w, true, false, iters, &d))
            });
            g.bench_with_input(
                BenchmarkId::new("batched_stored_rewards", w),
                &w,
                |b, &w| b.iter_custom(|iters| batched(w, false, true, iters, &d)),
            );
            g.bench_with_input(
                BenchmarkId::new("batched_stored_rewards_unfused", w),
                &w,
                |b, &w| b.iter_custom(|iters| batched(w, false, false, iters, &d)),
            );
            g.bench_with_input(
                BenchmarkId::new("thread_per_worker_unfused", w),
                &w,
                |b, &w| b.iter_custom(|iters| threaded(w, false, iters, &d)),
            );
        }
        g.bench_with_input(BenchmarkId::new("thread_per_worker", w), &w, |b, &w| {
            b.iter_custom(|iters| threaded(w, true, iters, &d))
        });
    }
    g.finish();
}

/// The re-scoring of one actor-critic update with 4 collectors, and a plain matmul of the
/// discriminator's hidden size for the machine's single-core rate.
fn bench_rescoring(c: &mut Criterion) {
    let dev = Default::default();
    let (obs_dim, act_dim, rows) = (11usize, 3usize, 4 * 32 * 96);
    let cfg = SamConfig::default();
    let space = sam_core::BoxSpace::new(vec![-1.0; act_dim], vec![1.0; act_dim]).unwrap();
    let nets = SamNetworks::<B>::new(obs_dim, &space, &cfg, &dev);
    let disc = sam_algos::adversarial::Discriminator::from_net(
        nets.disc,
        obs_dim,
        act_dim,
        cfg.reward,
        cfg.normalize_obs,
    );
    let scorer = disc.scorer();
    let obs: Vec<f32> = (0..rows * obs_dim)
        .map(|i| (i as f32 * 0.37).sin())
        .collect();
    let act: Vec<f32> = (0..rows * act_dim)
        .map(|i| (i as f32 * 0.11).cos())
        .collect();
    let flops = 2.0 * rows as f64 * ((obs_dim + act_dim) * 64 + 64 * 64 + 64) as f64;
    let a = tensor2::<Cpu>(
        &obs.iter()
            .chain(&act)
            .copied()
            .take(rows * 64)
            .collect::<Vec<_>>(),
        64,
        &dev,
    );
    let w: Tensor<Cpu, 2> = tensor2(
        &(0..64 * 64)
            .map(|i| (i as f32 * 0.01).sin())
            .collect::<Vec<_>>(),
        64,
        &dev,
    );
    let mut g = c.benchmark_group("rescoring_12288_rows");
    g.sample_size(30);
    g.bench_function("discriminator_rewards", |b| {
        in_pool(1, || b.iter(|| black_box(scorer.rewards(&obs, &act, &dev)))).unwrap()
    });
    g.bench_function("matmul_12288x64x64", |b| {
        in_pool(1, || {
            b.iter(|| black_box(a.clone().matmul(w.clone()).into_data()))
        })
        .unwrap()
    });
    g.finish();
    // The achieved rates, printed for docs/BENCHMARKS.md.
    let time = |f: &(dyn Fn() + Sync)| {
        in_pool(1, || {
            f();
            let t = Instant::now();
            for _ in 0..50 {
                f();
            }
            t.elapsed().as_secs_f64() / 50.0
        })
        .unwrap()
    };
    let t_rescore = time(&|| {
        black_box(scorer.rewards(&obs, &act, &dev));
    });
    let t_matmul = time(&|| {
        black_box(a.clone().matmul(w.clone()).into_data());
    });
    let mm_rate = 2.0 * rows as f64 * 64.0 * 64.0 / t_matmul / 1e9;
    let rate = flops / t_rescore / 1e9;
    println!(
        "rescoring: {:.0} MFLOP (matmuls) in {:.3} ms = {rate:.1} GFLOP/s; single-core matmul {mm_rate:.1} GFLOP/s; ratio {:.2}",
        flops / 1e6,
        t_rescore * 1e3,
        rate / mm_rate
    );
}

criterion_group!(benches, bench_iteration, bench_rescoring);
criterion_main!(benches);
