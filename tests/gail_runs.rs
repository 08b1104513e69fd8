//! GAIL, TRPO, PPO and BC end to end: learning on InvertedPendulum from the env reward and from
//! demonstrations, bit-reproducibility, config errors.

mod common;

use sam::algos::adversarial::RewardSource;
use sam::algos::gail::{GailReport, PolicyOptimizer};
use sam::algos::{
    AlgoError, BcConfig, CpuAutodiff, GailConfig, load_config, resume_gail, train_bc, train_gail,
};
use sam::data::Demonstrations;
use std::path::{Path, PathBuf};

fn demos() -> Demonstrations {
    Demonstrations::load(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("data/demos/InvertedPendulum-v5.npz"),
    )
    .unwrap()
}

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("sam-gail-test-{name}-{}", std::process::id()))
}

fn run(cfg: GailConfig, dir: &Path, with_demos: bool) -> Result<GailReport, AlgoError> {
    let d = demos();
    train_gail::<CpuAutodiff, _>(
        common::inverted_pendulum,
        with_demos.then_some(&d),
        cfg,
        dir,
        &Default::default(),
        &|_| {},
    )
}

/// Resumes the InvertedPendulum run in `dir` with the test demonstrations (`interactions`:
/// [`resume_gail`]'s budget override).
fn resume(dir: &Path, interactions: Option<usize>) -> Result<GailReport, AlgoError> {
    resume_gail::<CpuAutodiff, _>(
        common::inverted_pendulum,
        Some(&demos()),
        dir,
        interactions,
        &Default::default(),
        &|_| {},
    )
}

fn best(r: &GailReport) -> f64 {
    common::best_return(&r.evaluations)
}

fn learner(optimizer: PolicyOptimizer, source: RewardSource, interactions: usize) -> GailConfig {
    GailConfig {
        workers: 2,
        seed: 1,
        interactions,
        optimizer,
        reward_source: source,
        eval_episodes: 3,
        ..GailConfig::default()
    }
}

#[test]
fn trpo_learns_inverted_pendulum_from_the_env_reward() {
    let dir = tmp("trpo-env");
    let cfg = learner(PolicyOptimizer::Trpo, RewardSource::Environment, 61_440);
    let r = run(cfg, &dir, false).unwrap();
    assert!(best(&r) >= 900.0, "TRPO evaluations {:?}", r.evaluations);
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn ppo_learns_inverted_pendulum_from_the_env_reward() {
    let dir = tmp("ppo-env");
    let cfg = learner(PolicyOptimizer::Ppo, RewardSource::Environment, 61_440);
    let r = run(cfg, &dir, false).unwrap();
    assert!(best(&r) >= 900.0, "PPO evaluations {:?}", r.evaluations);
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn gail_ppo_imitates_inverted_pendulum_from_four_demonstrations() {
    let dir = tmp("gail-ppo");
    let cfg = learner(PolicyOptimizer::Ppo, RewardSource::Discriminator, 61_440);
    let r = run(cfg, &dir, true).unwrap();
    assert!(
        best(&r) >= 900.0,
        "GAIL-PPO evaluations {:?}",
        r.evaluations
    );
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    assert!(eval.starts_with("seed,interactions,episode,return,length\n"));
    for f in [
        "config.json",
        "metrics.csv",
        "policy.mpk",
        "policy.json",
        "obs_norm.json",
        "policy_best.mpk",
        "obs_norm_best.json",
    ] {
        assert!(dir.join(f).exists(), "{f} written");
    }
    // The saved final and best policies replay their evaluation rounds exactly.
    let rounds = common::eval_rounds(&dir);
    let mean = |k: usize| {
        rounds[k]
            .1
            .iter()
            .map(|e| e.0.parse::<f64>().unwrap())
            .sum::<f64>()
            / rounds[k].1.len() as f64
    };
    let best = (0..rounds.len()).fold(0, |b, k| if mean(k) > mean(b) { k } else { b });
    let seed = 1;
    common::replay(
        &dir,
        sam::algos::Saved::Final,
        seed,
        rounds.len() - 1,
        "InvertedPendulum-v5",
    );
    common::replay(
        &dir,
        sam::algos::Saved::Best,
        seed,
        best,
        "InvertedPendulum-v5",
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn same_seed_and_workers_give_identical_gail_runs() {
    let tiny = |seed| GailConfig {
        workers: 2,
        seed,
        interactions: 2 * 256 * 2 * 2,
        rollout_steps: 256,
        g_steps: 2,
        eval_episodes: 2,
        bc_epochs: 2,
        ..GailConfig::default()
    };
    let (a, b, c) = (tmp("det-a"), tmp("det-b"), tmp("det-c"));
    run(tiny(5), &a, true).unwrap();
    run(tiny(5), &b, true).unwrap();
    run(tiny(6), &c, true).unwrap();
    let read = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    // BC evaluation at 0, then iterations 1 and 2.
    assert_eq!(read(&a, "eval.csv").lines().count(), 1 + 3 * 2);
    assert_eq!(read(&a, "eval.csv"), read(&b, "eval.csv"));
    assert_eq!(common::gail_metrics(&a), common::gail_metrics(&b));
    assert_ne!(common::gail_metrics(&a), common::gail_metrics(&c));
    for d in [a, b, c] {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn bad_gail_configs_name_the_field() {
    let dir = tmp("bad");
    let cfg = GailConfig {
        max_kl: -1.0,
        ..GailConfig::default()
    };
    match run(cfg, &dir, true) {
        Err(AlgoError::Config { field, .. }) => assert_eq!(field, "max_kl"),
        other => panic!("expected a config error, got {other:?}"),
    }
    let cfg = GailConfig {
        interactions: 10,
        ..GailConfig::default()
    };
    match run(cfg, &dir, true) {
        Err(AlgoError::Config { field, .. }) => assert_eq!(field, "interactions"),
        other => panic!("expected a config error, got {other:?}"),
    }
    // Imitation without demonstrations is refused.
    assert!(matches!(
        run(GailConfig::default(), &dir, false),
        Err(AlgoError::Config {
            field: "reward_source",
            ..
        })
    ));
}

#[test]
fn config_files_in_toml_and_json_with_unknown_fields_refused() {
    let dir = tmp("cfg");
    std::fs::create_dir_all(&dir).unwrap();
    let toml = dir.join("gail.toml");
    std::fs::write(&toml, "optimizer = \"ppo\"\nmax_kl = 0.02\n").unwrap();
    let cfg: GailConfig = load_config(&toml).unwrap();
    assert_eq!(cfg.optimizer, PolicyOptimizer::Ppo);
    assert_eq!(cfg.max_kl, 0.02);
    assert_eq!(cfg.rollout_steps, 1024, "other fields keep their defaults");
    let json = dir.join("sam.json");
    std::fs::write(&json, "{\"nstep\": 10}").unwrap();
    let sam: sam::algos::SamConfig = load_config(&json).unwrap();
    assert_eq!(sam.nstep, 10);
    std::fs::write(&toml, "max_kll = 0.02\n").unwrap();
    match load_config::<GailConfig>(&toml) {
        Err(AlgoError::ConfigFile { message, .. }) => {
            assert!(message.contains("max_kll"), "{message}")
        }
        other => panic!("expected a config-file error, got {other:?}"),
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn behavioural_cloning_clones_inverted_pendulum() {
    let dir = tmp("bc");
    let mut env = sam::envs::make("InvertedPendulum-v5").unwrap();
    let cfg = BcConfig {
        epochs: 60,
        eval_every: 30,
        eval_episodes: 3,
        ..BcConfig::default()
    };
    let r = train_bc::<CpuAutodiff>(&mut env, &demos(), cfg, &dir, &Default::default(), &|_| {})
        .unwrap();
    assert!(
        r.losses.first() > r.losses.last(),
        "loss falls: {:?}",
        r.losses
    );
    assert!(
        r.evaluations.last().unwrap().1 >= 900.0,
        "BC evaluations {:?}",
        r.evaluations
    );
    // Final and best policies replay their evaluations (BC's seed is 0).
    let rounds = common::eval_rounds(&dir);
    assert_eq!(rounds.len(), 2);
    let best = if r.evaluations[1].1 > r.evaluations[0].1 {
        1
    } else {
        0
    };
    common::replay(&dir, sam::algos::Saved::Final, 0, 1, "InvertedPendulum-v5");
    common::replay(
        &dir,
        sam::algos::Saved::Best,
        0,
        best,
        "InvertedPendulum-v5",
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn resumed_gail_runs_equal_uninterrupted_ones() {
    let cfg = GailConfig {
        workers: 2,
        seed: 3,
        rollout_steps: 128,
        g_steps: 2,
        interactions: 4 * 2 * 128 * 2, // 4 iterations
        eval_episodes: 2,
        checkpoint_every: 2,
        bc_epochs: 1,
        // The discriminator's action statistics travel in its checkpoint files too.
        disc_normalize_actions: true,
        ..GailConfig::default()
    };
    let (a, b) = (tmp("resume-a"), tmp("resume-b"));
    run(cfg.clone(), &a, true).unwrap();
    run(cfg, &b, true).unwrap();
    let ck = b.join("checkpoints");
    std::fs::remove_dir_all(ck.join("iter-000000004")).unwrap();
    let r = resume(&b, None).unwrap();
    assert_eq!(r.interactions, 2048);
    let read = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert_eq!(common::gail_metrics(&a), common::gail_metrics(&b));
    assert_eq!(read(&a, "eval.csv"), read(&b, "eval.csv"));
    let policy = |d: &Path| {
        let (p, _) =
            sam::algos::nn::load_policy::<sam::algos::Cpu>(&d.join("policy"), &Default::default())
                .unwrap();
        sam::algos::optim::flat_params(&p)
    };
    assert!(policy(&a) == policy(&b), "final policies identical");
    for d in [a, b] {
        std::fs::remove_dir_all(d).ok();
    }
}

/// A finished GAIL-TRPO run extended to a longer budget (`interactions` of `resume_gail`) is the
/// run of that budget from the start (TRPO has no schedule on the budget; GAIL evaluates after
/// every iteration, so `eval.csv` has no extra round).
#[test]
fn extending_a_finished_gail_run_equals_a_run_of_the_longer_budget() {
    let cfg = |iterations: usize| GailConfig {
        workers: 2,
        seed: 5,
        rollout_steps: 128,
        g_steps: 2,
        interactions: iterations * 2 * 128 * 2,
        optimizer: PolicyOptimizer::Trpo,
        eval_episodes: 2,
        checkpoint_every: 2,
        bc_epochs: 1,
        ..GailConfig::default()
    };
    assert!(!cfg(4).depends_on_budget());
    let (a, b) = (tmp("extend-long"), tmp("extend-short"));
    run(cfg(4), &a, true).unwrap();
    run(cfg(2), &b, true).unwrap();
    let r = resume(&b, Some(2048)).unwrap();
    assert_eq!(r.interactions, 2048);
    let read = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert_eq!(common::gail_metrics(&a), common::gail_metrics(&b));
    for f in ["eval.csv", "config.json", "run.json"] {
        assert_eq!(read(&a, f), read(&b, f), "{f} identical");
    }
    let policy = |d: &Path| {
        let (p, _) =
            sam::algos::nn::load_policy::<sam::algos::Cpu>(&d.join("policy"), &Default::default())
                .unwrap();
        sam::algos::optim::flat_params(&p)
    };
    assert!(policy(&a) == policy(&b), "final policies identical");
    for d in [a, b] {
        std::fs::remove_dir_all(d).ok();
    }
}
