//! SAM end to end on tiny budgets: run outputs, bit-reproducibility, config errors.

mod common;

use common::{best_return, eval_rounds, replay};
use sam::algos::{AlgoError, CpuAutodiff, SamConfig, train_sam};
use sam::data::Demonstrations;
use std::path::{Path, PathBuf};

fn demos() -> Demonstrations {
    Demonstrations::load(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("data/demos/InvertedPendulum-v5.npz"),
    )
    .unwrap()
}

fn tiny(seed: u64, workers: usize) -> SamConfig {
    SamConfig {
        workers,
        seed,
        interactions: 96,
        train_steps: 2,
        buffer_size: 1000,
        nstep: 5,
        eval_every: 4,
        eval_episodes: 2,
        param_noise_adapt_every: 3,
        ..SamConfig::default()
    }
}

fn run(cfg: SamConfig, dir: &Path) -> Result<sam::algos::sam::SamReport, AlgoError> {
    let make = |_r: usize| -> Result<Box<dyn sam::core::Env>, AlgoError> {
        Ok(Box::new(sam::envs::make("InvertedPendulum-v5").unwrap()))
    };
    train_sam::<CpuAutodiff, _>(make, Some(&demos()), cfg, dir, &Default::default(), &|_| {})
}

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("sam-test-{name}-{}", std::process::id()))
}

#[test]
fn same_seed_and_workers_give_identical_runs() {
    let (a, b, c, d) = (tmp("a"), tmp("b"), tmp("c"), tmp("d"));
    run(tiny(3, 2), &a).unwrap();
    run(tiny(3, 2), &b).unwrap();
    run(tiny(4, 2), &c).unwrap();
    // The compute pool's size is a speed setting only (default 2; 1 runs every step in turn).
    run(
        SamConfig {
            update_threads: 1,
            ..tiny(3, 2)
        },
        &d,
    )
    .unwrap();
    let read = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    let eval_a = read(&a, "eval.csv");
    assert!(eval_a.starts_with("seed,interactions,episode,return,length\n"));
    assert_eq!(
        eval_a.lines().count(),
        1 + 2 * 3,
        "evaluations at iterations 4, 8, 12"
    );
    assert_eq!(eval_a, read(&b, "eval.csv"));
    assert_eq!(
        eval_a,
        read(&d, "eval.csv"),
        "one compute thread: the same run"
    );
    assert_eq!(
        common::sam_metrics(&a),
        common::sam_metrics(&b),
        "metrics equal except timings"
    );
    assert_eq!(
        common::sam_metrics(&a),
        common::sam_metrics(&d),
        "one compute thread: the same metrics"
    );
    assert_ne!(
        common::sam_metrics(&a),
        common::sam_metrics(&c),
        "another seed differs"
    );
    for f in ["config.json", "actor.mpk", "actor.json", "obs_norm.json"] {
        assert!(a.join(f).exists(), "{f} written");
    }
    for d in [a, b, c, d] {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn one_worker_is_reproducible() {
    let (a, b) = (tmp("one-a"), tmp("one-b"));
    run(tiny(3, 1), &a).unwrap();
    run(tiny(3, 1), &b).unwrap();
    let read = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert_eq!(read(&a, "eval.csv"), read(&b, "eval.csv"));
    for d in [a, b] {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn bad_configs_and_mismatched_demos_are_errors() {
    let dir = tmp("bad");
    let err = run(
        SamConfig {
            gamma: 1.5,
            ..tiny(0, 1)
        },
        &dir,
    )
    .unwrap_err();
    assert!(err.to_string().contains("gamma"), "{err}");
    let err = run(
        SamConfig {
            demos: 99,
            ..tiny(0, 1)
        },
        &dir,
    )
    .unwrap_err();
    assert!(err.to_string().contains("99"), "{err}");
    let make = |_r: usize| -> Result<Box<dyn sam::core::Env>, AlgoError> {
        Ok(Box::new(sam::envs::make("Hopper-v5").unwrap()))
    };
    let err = train_sam::<CpuAutodiff, _>(
        make,
        Some(&demos()),
        tiny(0, 1),
        &dir,
        &Default::default(),
        &|_| {},
    )
    .unwrap_err();
    assert!(
        err.to_string()
            .contains("recorded on InvertedPendulum-v5, used with Hopper-v5"),
        "{err}"
    );
    std::fs::remove_dir_all(dir).ok();
}

/// The paper's algorithm with its defaults (only the worker count, budget and evaluation
/// schedule changed): SAM imitates the InvertedPendulum expert from 4 shipped demonstrations
/// within 2400 interactions. Measured (build of 2026-12-18: paper preset with stored rewards,
/// the discriminator's own generator stream): 1000 at 1 200 interactions with this seed and at
/// every evaluation after it; with these 2 workers seeds 2, 4, 5 and 6 first reach 1000 at 960,
/// 480, 1 440 and 1 200, seeds 1 and 3 not within 2 400 (best 285 and 110; the 4-worker,
/// 10 000-interaction results over more seeds are in docs/RESULTS.md).
#[test]
fn sam_learns_inverted_pendulum_from_four_demonstrations() {
    let dir = tmp("ip-learn");
    let cfg = SamConfig {
        workers: 2,
        interactions: 2400,
        eval_every: 30,
        eval_episodes: 2,
        seed: 0,
        ..SamConfig::default()
    };
    let report = run(cfg, &dir).unwrap();
    let best = best_return(&report.evaluations);
    std::fs::remove_dir_all(&dir).ok();
    assert!(
        best >= 900.0,
        "best evaluation return {best} ({:?})",
        report.evaluations
    );
}

/// The same learner without the adversarial reward (`reward_source = Environment`, no
/// demonstrations): DDPG-style RL with SAM's critic, learns InvertedPendulum from the env reward.
/// Measured (batched learner, burn-flex with SIMD, 2 workers): 1000 at 1 200 interactions with
/// this seed, and stays there to 2 000; seeds 0, 1, 4 and 5 first reach 1000 at 1 000, 1 600,
/// 1 000 and 1 000; seed 3 not within 1 600 (best 309).
#[test]
fn the_actor_critic_alone_learns_inverted_pendulum_from_the_env_reward() {
    use sam::algos::adversarial::RewardSource;
    let dir = tmp("ip-env");
    let cfg = SamConfig {
        workers: 2,
        interactions: 1600,
        eval_every: 25,
        eval_episodes: 2,
        seed: 2,
        reward_source: RewardSource::Environment,
        ..SamConfig::default()
    };
    let make = |_r: usize| -> Result<Box<dyn sam::core::Env>, AlgoError> {
        Ok(Box::new(sam::envs::make("InvertedPendulum-v5").unwrap()))
    };
    let report =
        train_sam::<CpuAutodiff, _>(make, None, cfg, &dir, &Default::default(), &|_| {}).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    let best = best_return(&report.evaluations);
    assert!(
        best >= 900.0,
        "best evaluation return {best} ({:?})",
        report.evaluations
    );
}

#[test]
fn the_saved_final_and_best_policies_replay_their_evaluations_exactly() {
    use sam::algos::{Saved, TrainedPolicy};
    let dir = tmp("saved");
    let cfg = SamConfig {
        interactions: 160,
        ..tiny(3, 2)
    };
    run(cfg, &dir).unwrap();
    let rounds = eval_rounds(&dir);
    let means: Vec<f64> = rounds
        .iter()
        .map(|(_, eps)| {
            eps.iter().map(|e| e.0.parse::<f64>().unwrap()).sum::<f64>() / eps.len() as f64
        })
        .collect();
    // The first round with the highest mean is the best (later ties do not replace it).
    let best = (0..means.len()).fold(0, |b, k| if means[k] > means[b] { k } else { b });
    assert!(means.len() >= 4, "{means:?}");
    replay(
        &dir,
        Saved::Final,
        3,
        means.len() - 1,
        "InvertedPendulum-v5",
    );
    replay(&dir, Saved::Best, 3, best, "InvertedPendulum-v5");
    let p = TrainedPolicy::<sam::algos::Cpu>::load(&dir, Saved::Best, &Default::default()).unwrap();
    assert!(p.normalizes() && p.obs_dim() == 4);
    let mut p = p;
    let err = sam::core::Actor::act(&mut p, &[0.0; 3]).unwrap_err();
    assert!(err.to_string().contains('4'), "{err}");
    std::fs::remove_dir_all(&dir).ok();

    // Without observation normalisation no normaliser is written or applied.
    let raw = tmp("saved-raw");
    run(
        SamConfig {
            normalize_obs: false,
            ..tiny(3, 1)
        },
        &raw,
    )
    .unwrap();
    assert!(!raw.join("obs_norm.json").exists() && !raw.join("obs_norm_best.json").exists());
    replay(
        &raw,
        Saved::Final,
        3,
        eval_rounds(&raw).len() - 1,
        "InvertedPendulum-v5",
    );
    std::fs::remove_dir_all(&raw).ok();

    // A folder without a policy says what it expected.
    let empty = tmp("saved-empty");
    std::fs::create_dir_all(&empty).unwrap();
    let err = TrainedPolicy::<sam::algos::Cpu>::load(&empty, Saved::Final, &Default::default())
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("actor.mpk") && err.contains("policy.mpk"),
        "{err}"
    );
    std::fs::remove_dir_all(&empty).ok();
}

/// DAC's absorbing states with the logit reward (the `dac` preset) learn InvertedPendulum;
/// the logit reward without them learns to fall at once (every evaluation of seeds 0-3 below
/// 60 within 2 400 interactions, docs/RESULTS.md), so a broken absorbing state fails this.
/// Measured (build of 2026-12-18): 1000 at 1 920 interactions with this seed; seeds 1, 2, 3, 5
/// and 6 first reach 900 at 2 400, 1 200, 2 400, 1 440 and 1 440, seed 4 not within 2 400
/// (best 736); the paper preset's test above: 5 of 7.
#[test]
fn the_dac_preset_learns_inverted_pendulum_with_the_logit_reward() {
    use sam::algos::sam::SamPreset;
    let dir = tmp("ip-dac");
    let cfg = SamConfig {
        workers: 2,
        interactions: 2400,
        eval_every: 30,
        eval_episodes: 2,
        seed: 0,
        ..SamConfig::preset(SamPreset::Dac)
    };
    let report = run(cfg, &dir).unwrap();
    // The saved actor takes the indicator after the observation: loaded, it replays the
    // final evaluation exactly on plain observations.
    let last = eval_rounds(&dir).len() - 1;
    replay(
        &dir,
        sam::algos::Saved::Final,
        0,
        last,
        "InvertedPendulum-v5",
    );
    let p = sam::algos::TrainedPolicy::<sam::algos::Cpu>::load(
        &dir,
        sam::algos::Saved::Final,
        &Default::default(),
    )
    .unwrap();
    assert_eq!(p.obs_dim(), 4);
    std::fs::remove_dir_all(&dir).ok();
    let best = best_return(&report.evaluations);
    assert!(
        best >= 900.0,
        "best evaluation return {best} ({:?})",
        report.evaluations
    );
}
