//! Helpers shared by the end-to-end tests.
#![allow(dead_code)] // each test file uses a part

use std::path::Path;

/// Rows of `eval.csv` grouped by evaluation round: `(interactions, [(return, length)])`.
pub fn eval_rounds(dir: &Path) -> Vec<(String, Vec<(String, String)>)> {
    let text = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    let mut rounds: Vec<(String, Vec<(String, String)>)> = Vec::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        if f[2] == "0" {
            rounds.push((f[1].to_string(), Vec::new()));
        }
        let last = rounds.last_mut().unwrap();
        last.1.push((f[3].to_string(), f[4].to_string()));
    }
    rounds
}

/// Loads `which` policy of `dir` and replays evaluation round `round` (seed `seed + 10_000_000 +
/// round`): it must give exactly the episodes `eval.csv` recorded.
pub fn replay(dir: &Path, which: sam::algos::Saved, seed: u64, round: usize, env_id: &str) {
    use sam::algos::TrainedPolicy;
    use sam::algos::run::evaluate;
    let policy = TrainedPolicy::<sam::algos::Cpu>::load(dir, which, &Default::default()).unwrap();
    let rounds = eval_rounds(dir);
    let mut env = sam::envs::make(env_id).unwrap();
    let got = evaluate(
        &mut env,
        &mut |o| policy.act_unchecked(o),
        rounds[round].1.len(),
        seed + 10_000_000 + round as u64,
    )
    .unwrap();
    let got: Vec<(String, String)> = got
        .iter()
        .map(|(r, l)| (r.to_string(), l.to_string()))
        .collect();
    assert_eq!(got, rounds[round].1, "{which:?} policy, round {round}");
}

/// A fresh InvertedPendulum-v5 for every worker rank (the `make_env` of the small test runs).
pub fn inverted_pendulum(_rank: usize) -> Result<Box<dyn sam::core::Env>, sam::algos::AlgoError> {
    Ok(Box::new(sam::envs::make("InvertedPendulum-v5").unwrap()))
}

/// A SAM config of 8 iterations of 2 workers x 4 steps (64 interactions), training 2 steps per
/// iteration, evaluating every 3 and checkpointing every 4 iterations.
pub fn tiny_sam(seed: u64) -> sam::algos::SamConfig {
    sam::algos::SamConfig {
        workers: 2,
        seed,
        interactions: 2 * 4 * 8,
        train_steps: 2,
        buffer_size: 500,
        eval_every: 3,
        eval_episodes: 2,
        checkpoint_every: 4,
        ..sam::algos::SamConfig::default()
    }
}

/// The shipped demonstrations of `env_id`.
pub fn demos(env_id: &str) -> sam::data::Demonstrations {
    sam::data::Demonstrations::load(
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("data/demos/{env_id}.npz")),
    )
    .unwrap()
}

/// `metrics.csv` of a run without its wall-clock columns (`wall`: the index of `wall_seconds`;
/// the rate columns at the end of a row are dropped too): what must be identical between an
/// uninterrupted and a resumed run.
fn metrics_without_timing(dir: &Path, wall: usize, rates: usize) -> Vec<String> {
    std::fs::read_to_string(dir.join("metrics.csv"))
        .unwrap()
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            [&f[..wall], &f[wall + 1..f.len() - rates]]
                .concat()
                .join(",")
        })
        .collect()
}

/// A SAM run's `metrics.csv` without wall seconds, updates/s and env steps/s.
pub fn sam_metrics(dir: &Path) -> Vec<String> {
    metrics_without_timing(dir, 2, 2)
}

/// A GAIL run's `metrics.csv` without wall seconds and env steps/s.
pub fn gail_metrics(dir: &Path) -> Vec<String> {
    metrics_without_timing(dir, 3, 1)
}

/// Asserts that two runs logged the same: `eval.csv` byte for byte and `metrics.csv` as
/// `metrics` keeps it (without its wall-clock columns). `what` names the case in failures.
pub fn assert_same_logs(a: &Path, b: &Path, metrics: fn(&Path) -> Vec<String>, what: &str) {
    assert_eq!(metrics(a), metrics(b), "{what}: metrics.csv");
    assert_eq!(
        std::fs::read(a.join("eval.csv")).unwrap(),
        std::fs::read(b.join("eval.csv")).unwrap(),
        "{what}: eval.csv"
    );
}

/// A new empty temporary directory path for test `name` (removed first if it exists).
pub fn fresh_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("sam-test-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    d
}

/// The best mean evaluation return of a run's `(interactions, mean return)` evaluations.
pub fn best_return(evaluations: &[(usize, f64)]) -> f64 {
    evaluations
        .iter()
        .map(|e| e.1)
        .fold(f64::NEG_INFINITY, f64::max)
}
