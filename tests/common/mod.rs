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
