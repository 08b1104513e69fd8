//! The issue's learning aims at full size, as `#[ignore]`d tests (minutes to an hour each with
//! optimised code; not in the default suite):
//!
//! ```sh
//! cargo test --release --test long_runs -- --ignored --test-threads 1
//! cargo test --release --test long_runs -- --ignored sam_reaches_900   # one of them
//! ```
//!
//! Each uses the paper's settings (`SamConfig::default()`, 4 workers) and the first 4 shipped
//! demonstrations; the measured numbers they check against are in docs/RESULTS.md.

use sam::algos::{AlgoError, CpuAutodiff, SamConfig, train_sam};
use sam::data::Demonstrations;
use std::path::{Path, PathBuf};

fn demos(env_id: &str) -> Demonstrations {
    Demonstrations::load(
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("data/demos/{env_id}.npz")),
    )
    .unwrap()
}

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("sam-long-{name}-{}", std::process::id()))
}

/// Trains SAM on `env_id` and returns the `(interactions, mean return)` of every evaluation.
fn sam_run(env_id: &str, cfg: SamConfig) -> Vec<(usize, f64)> {
    let dir = tmp(&format!("{env_id}-s{}", cfg.seed));
    let make = |_r: usize| -> Result<Box<dyn sam::core::Env>, AlgoError> {
        Ok(Box::new(sam::envs::make(env_id).unwrap()))
    };
    let report = train_sam::<CpuAutodiff, _>(
        make,
        Some(&demos(env_id)),
        cfg,
        &dir,
        &Default::default(),
        &|p| {
            if p.evaluated {
                eprintln!("{env_id}: {p}");
            }
        },
    )
    .unwrap();
    std::fs::remove_dir_all(&dir).ok();
    report.evaluations
}

/// The first evaluation whose mean reaches `target`, if any.
fn first_at(evals: &[(usize, f64)], target: f64) -> Option<usize> {
    evals.iter().find(|e| e.1 >= target).map(|e| e.0)
}

/// The aim "InvertedPendulum >= 900 within 10k interactions", on seeds 5-9 (seeds 0-4 are the
/// benchmark's). Measured with the previous engine: 900 first at 1 600, 3 200, 3 200, 3 200,
/// 3 200, the whole test 714 s alone on 2 cores; with the batched learner it passes in 615 s with
/// a Hopper run sharing the cores.
#[test]
#[ignore = "about 12 minutes; run with --release --ignored"]
fn sam_reaches_900_on_inverted_pendulum_within_10k_interactions_on_five_seeds() {
    let mut missed = Vec::new();
    for seed in 5..10 {
        let evals = sam_run(
            "InvertedPendulum-v5",
            SamConfig {
                seed,
                interactions: 10_000,
                ..SamConfig::default()
            },
        );
        if first_at(&evals, 900.0).is_none() {
            missed.push((seed, evals));
        }
    }
    assert!(
        missed.is_empty(),
        "seeds below 900 within 10 000: {missed:?}"
    );
}

/// The aim "Hopper >= 90% of the expert within 200k interactions" with `hopper_sam`'s default
/// seed 0. The shipped 4 demonstrations return 3 140, so 90% is 2 826. Measured: first at
/// 136 000 interactions (seed 1: 40 000); about an hour alone on 2 cores.
#[test]
#[ignore = "about an hour; run with --release --ignored"]
fn sam_reaches_90_percent_of_the_hopper_expert_within_200k_interactions() {
    let expert = demos("Hopper-v5")
        .first(4)
        .unwrap()
        .stats()
        .unwrap()
        .return_mean;
    let target = 0.9 * expert;
    let evals = sam_run(
        "Hopper-v5",
        SamConfig {
            interactions: 200_000,
            ..SamConfig::default()
        },
    );
    let best = evals.iter().map(|e| e.1).fold(f64::NEG_INFINITY, f64::max);
    assert!(
        first_at(&evals, target).is_some(),
        "best evaluation {best:.0} < 90% of the expert ({target:.0}) within 200 000 interactions"
    );
}
