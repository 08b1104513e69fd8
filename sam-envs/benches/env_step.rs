//! Env steps per second for each task, against a raw `mj_step` loop on the same model.
//!
//! Both loops replay the same 1000 random actions; wherever the env's episode ended, both reset
//! (the raw loop with `mj_resetData` + `mj_forward`), so both simulate the same physics.
//! Run: `cargo bench -p sam-envs --bench env_step`.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use mujoco_rs::prelude::{MjData, MjModel};
use rand::{SeedableRng, rngs::StdRng};
use sam_envs::{ENV_IDS, Env, make, tasks::assets};
use std::hint::black_box;

const STEPS: usize = 1000;

fn model_for(id: &str) -> (&'static str, usize) {
    match id {
        "InvertedPendulum-v5" => (assets::INVERTED_PENDULUM, 2),
        "InvertedDoublePendulum-v5" => (assets::INVERTED_DOUBLE_PENDULUM, 5),
        "Reacher-v5" => (assets::REACHER, 2),
        "Hopper-v5" => (assets::HOPPER, 4),
        "Walker2d-v5" => (assets::WALKER2D, 4),
        _ => unreachable!("unknown id"),
    }
}

fn bench_envs(c: &mut Criterion) {
    for id in ENV_IDS {
        let mut env = make(id).expect("registered id");
        let space = env.action_space().clone();
        let mut rng = StdRng::seed_from_u64(0);
        let actions: Vec<Vec<f32>> = (0..STEPS).map(|_| space.sample(&mut rng)).collect();
        // Where the env's episodes end under this action sequence.
        env.reset(Some(0)).expect("reset");
        let done: Vec<bool> = actions
            .iter()
            .map(|a| {
                let d = env.step(a).expect("step").done();
                if d {
                    env.reset(None).expect("reset");
                }
                d
            })
            .collect();

        let mut group = c.benchmark_group(id);
        group.throughput(Throughput::Elements(STEPS as u64));
        group.sample_size(20);
        group.bench_function("sam_env_step", |b| {
            b.iter(|| {
                env.reset(Some(0)).expect("reset");
                for a in &actions {
                    let s = env.step(black_box(a)).expect("step");
                    if s.done() {
                        env.reset(None).expect("reset");
                    }
                    black_box(s.obs);
                }
            })
        });
        let (xml, frame_skip) = model_for(id);
        let mut data = MjData::new(Box::new(MjModel::from_xml_string(xml).expect("model")));
        group.bench_function("raw_mj_step", |b| {
            b.iter(|| {
                data.reset();
                data.forward();
                for (a, &d) in actions.iter().zip(&done) {
                    for (c, x) in data.ctrl_mut().iter_mut().zip(a) {
                        *c = f64::from(*x);
                    }
                    for _ in 0..frame_skip {
                        data.step();
                    }
                    black_box(data.qpos()[0]);
                    if d {
                        data.reset();
                        data.forward();
                    }
                }
            })
        });
        group.finish();
    }
}

criterion_group!(benches, bench_envs);
criterion_main!(benches);
