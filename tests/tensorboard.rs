//! TensorBoard event files: a run writes `tb/events.out.tfevents.*` whose records pass their
//! CRCs (read back with `tfrecord`'s reader, integrity checked) and hold the scalars the docs
//! list at step = interactions; evaluation means equal `eval.csv`'s; a resumed run's events are
//! rebuilt from the CSVs and equal the uninterrupted run's, with no duplicated steps.

mod common;

use common::{demos, fresh_dir};
use sam::algos::{CpuAutodiff, SamConfig, resume_sam, train_sam};
use std::collections::BTreeMap;
use std::path::Path;
use tfrecord::protobuf::event::What;
use tfrecord::protobuf::summary::value::Value;

/// `(tag, step) -> value` of every scalar in the run's event files, and the number of files.
fn scalars(run: &Path) -> (BTreeMap<(String, i64), f32>, usize) {
    let mut out = BTreeMap::new();
    let files: Vec<_> = std::fs::read_dir(run.join("tb"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    for f in &files {
        assert!(
            f.file_name()
                .unwrap()
                .to_string_lossy()
                .contains("tfevents")
        );
        let events = tfrecord::EventIter::open(f, Default::default()).unwrap();
        for e in events {
            let e = e.expect("a record with valid CRCs");
            if let Some(What::Summary(s)) = e.what {
                for v in s.value {
                    if let Some(Value::SimpleValue(x)) = v.value {
                        let old = out.insert((v.tag.clone(), e.step), x);
                        assert!(old.is_none(), "{} at step {} written twice", v.tag, e.step);
                    }
                }
            }
        }
    }
    (out, files.len())
}

use common::inverted_pendulum as env;

fn cfg() -> SamConfig {
    common::tiny_sam(4)
}

#[test]
fn runs_write_tensorboard_scalars_and_resume_rebuilds_them() {
    let d = demos("InvertedPendulum-v5");
    let dev = Default::default();
    let (a, b) = (fresh_dir("tb-a"), fresh_dir("tb-b"));
    train_sam::<CpuAutodiff, _>(env, Some(&d), cfg(), &a, &dev, &|_| {}).unwrap();
    let (sa, files) = scalars(&a);
    assert_eq!(files, 1);
    for tag in [
        "eval/return_mean",
        "eval/return_std",
        "eval/return_min",
        "eval/return_max",
        "eval/length_mean",
        "eval/normalized_score",
        "train/critic_loss",
        "train/actor_loss",
        "train/q_mean",
        "train/reward_mean",
        "train/param_noise_std",
        "train/popart_mean",
        "train/popart_std",
        "discriminator/loss",
        "discriminator/grad_penalty",
        "discriminator/d_expert",
        "discriminator/acc_expert",
        "discriminator/acc_policy",
        "perf/updates_per_second",
        "perf/env_steps_per_second",
    ] {
        assert!(sa.keys().any(|k| k.0 == tag), "no {tag}");
    }
    // One scalar per iteration at step = interactions; evaluations as in eval.csv.
    let critic: Vec<i64> = sa
        .keys()
        .filter(|k| k.0 == "train/critic_loss")
        .map(|k| k.1)
        .collect();
    assert_eq!(critic, (1..=8).map(|i| i * 8).collect::<Vec<i64>>());
    for (n, eps) in common::eval_rounds(&a) {
        let mean = eps.iter().map(|e| e.0.parse::<f64>().unwrap()).sum::<f64>() / eps.len() as f64;
        let step: i64 = n.parse().unwrap();
        assert_eq!(sa[&("eval/return_mean".to_string(), step)], mean as f32);
        // (R - R_random) / (R_expert - R_random), with the task's and run.json's returns.
        let info = sam::algos::run::RunInfo::load(&a).unwrap();
        let (random, expert) = (
            info.random_return.unwrap(),
            info.expert.unwrap().return_mean,
        );
        assert_eq!(random, 5.34);
        let score = sa[&("eval/normalized_score".to_string(), step)];
        assert_eq!(score, ((mean - random) / (expert - random)) as f32);
    }
    // Killed after iteration 6 (checkpoint at 4): the resume cuts the CSVs back and writes the
    // events again from them; the result equals the uninterrupted run's but for timings.
    train_sam::<CpuAutodiff, _>(env, Some(&d), cfg(), &b, &dev, &|_| {}).unwrap();
    std::fs::remove_dir_all(b.join("checkpoints/iter-000000008")).unwrap();
    resume_sam::<CpuAutodiff, _>(env, Some(&d), &b, None, &dev, &|_| {}).unwrap();
    let (sb, files) = scalars(&b);
    assert_eq!(files, 1, "one event file after the rebuild");
    let untimed = |m: &BTreeMap<(String, i64), f32>| {
        m.iter()
            .filter(|(k, _)| !k.0.starts_with("perf/"))
            .map(|(k, v)| (k.clone(), *v))
            .collect::<Vec<_>>()
    };
    assert_eq!(untimed(&sa), untimed(&sb));
    for d in [a, b] {
        std::fs::remove_dir_all(d).ok();
    }
}
