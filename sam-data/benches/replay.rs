//! Push and sample throughput of the replay buffers (batch 32 and 256, n = 96).
//! Run: `cargo bench -p sam-data --bench replay`.
#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rand::{Rng, SeedableRng, rngs::StdRng};
use sam_data::{NStep, PrioritizedReplay, ReplayBuffer, Transition};
use std::hint::black_box;

const OBS: usize = 11;
const ACT: usize = 3;
const CAP: usize = 100_000;

fn filled() -> (ReplayBuffer, PrioritizedReplay) {
    let mut rng = StdRng::seed_from_u64(0);
    let mut buf = ReplayBuffer::new(CAP, OBS, ACT).unwrap();
    let mut per = PrioritizedReplay::new(CAP, OBS, ACT, 0.3).unwrap();
    let obs: Vec<f32> = (0..OBS).map(|_| rng.random()).collect();
    for t in 0..CAP {
        let tr = Transition {
            obs: &obs,
            action: &[0.1; ACT],
            reward: 1.0,
            next_obs: &obs,
            terminated: t % 997 == 0,
            truncated: t % 1000 == 999,
        };
        buf.push(tr).unwrap();
        per.push(tr).unwrap();
    }
    (buf, per)
}

fn bench(c: &mut Criterion) {
    let (mut buf, mut per) = filled();
    let obs = [0.5f32; OBS];
    let tr = Transition {
        obs: &obs,
        action: &[0.1; ACT],
        reward: 1.0,
        next_obs: &obs,
        terminated: false,
        truncated: false,
    };
    let mut g = c.benchmark_group("push");
    g.throughput(Throughput::Elements(1));
    g.bench_function("uniform", |b| b.iter(|| buf.push(black_box(tr)).unwrap()));
    g.bench_function("prioritized", |b| {
        b.iter(|| per.push(black_box(tr)).unwrap())
    });
    g.finish();

    let nstep = Some(NStep::new(96, 0.99).unwrap());
    let mut rng = StdRng::seed_from_u64(1);
    let mut g = c.benchmark_group("sample_n96");
    for batch in [32usize, 256] {
        g.throughput(Throughput::Elements(batch as u64));
        g.bench_with_input(BenchmarkId::new("uniform", batch), &batch, |b, &n| {
            b.iter(|| black_box(buf.sample(n, nstep, &mut rng).unwrap()))
        });
        g.bench_with_input(BenchmarkId::new("prioritized", batch), &batch, |b, &n| {
            b.iter(|| black_box(per.sample(n, 1.0, nstep, &mut rng).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
