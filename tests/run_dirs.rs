//! One run per directory: a new run refuses a directory that holds one, `remove_run` is the
//! explicit replacement, a held lock refuses a second trainer, and a run that stopped before
//! its first checkpoint is started again from its config by a resume, ending as an
//! uninterrupted run does.

use sam::algos::{AlgoError, CpuAutodiff, SamConfig, resume_sam, train_sam};
use sam::data::Demonstrations;
use std::path::{Path, PathBuf};

fn demos() -> Demonstrations {
    Demonstrations::load(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("data/demos/InvertedPendulum-v5.npz"),
    )
    .unwrap()
}

fn cfg() -> SamConfig {
    SamConfig {
        workers: 2,
        seed: 3,
        interactions: 2 * 4 * 6, // 6 iterations
        train_steps: 2,
        buffer_size: 300,
        nstep: 4,
        eval_every: 3,
        eval_episodes: 1,
        checkpoint_every: 0, // only at the end
        ..SamConfig::default()
    }
}

fn env_maker() -> impl Fn(usize) -> Result<Box<dyn sam::core::Env>, AlgoError> {
    |_| Ok(Box::new(sam::envs::make("InvertedPendulum-v5").unwrap()))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sam-rundir-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn train(dir: &Path) -> Result<(), AlgoError> {
    train_sam::<CpuAutodiff, _>(
        env_maker(),
        Some(&demos()),
        cfg(),
        dir,
        &Default::default(),
        &|_| {},
    )
    .map(|_| ())
}

#[test]
fn a_new_run_never_replaces_an_existing_one() {
    let d = tmp("replace");
    train(&d).unwrap();
    let eval = std::fs::read(d.join("eval.csv")).unwrap();
    let err = train(&d).unwrap_err();
    assert!(matches!(err, AlgoError::RunExists { .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("--resume") && msg.contains("--overwrite"),
        "{msg}"
    );
    assert_eq!(
        std::fs::read(d.join("eval.csv")).unwrap(),
        eval,
        "untouched"
    );
    // The explicit way: remove it, then train again (same seed, same result).
    sam::algos::run::remove_run(&d).unwrap();
    train(&d).unwrap();
    assert_eq!(std::fs::read(d.join("eval.csv")).unwrap(), eval);
    assert!(
        !d.join(sam::algos::run::LOCK_FILE).exists(),
        "lock released"
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_held_lock_refuses_a_second_trainer() {
    let d = tmp("held");
    std::fs::create_dir_all(&d).unwrap();
    // This process holds it (as a running trainer would).
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    std::fs::write(
        d.join(sam::algos::run::LOCK_FILE),
        format!("{} {}", std::process::id(), host.trim()),
    )
    .unwrap();
    let err = train(&d).unwrap_err();
    assert!(matches!(err, AlgoError::RunDirInUse { .. }), "{err}");
    assert!(!d.join("config.json").exists(), "nothing written");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_run_stopped_before_its_first_checkpoint_starts_again_from_its_config() {
    let (a, b) = (tmp("whole"), tmp("restarted"));
    train(&a).unwrap();
    train(&b).unwrap();
    // As if killed before its first checkpoint: only its config, run.json and partial logs.
    std::fs::remove_dir_all(b.join("checkpoints")).unwrap();
    let partial: String = std::fs::read_to_string(b.join("eval.csv"))
        .unwrap()
        .lines()
        .take(2)
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(b.join("eval.csv"), partial).unwrap();
    assert_eq!(sam::algos::run::latest_checkpoint(&b).unwrap(), None);
    resume_sam::<CpuAutodiff, _>(
        env_maker(),
        Some(&demos()),
        &b,
        None,
        &Default::default(),
        &|_| {},
    )
    .unwrap();
    assert_eq!(
        std::fs::read(a.join("eval.csv")).unwrap(),
        std::fs::read(b.join("eval.csv")).unwrap()
    );
    // A directory with neither checkpoint nor config is refused, naming both.
    let empty = tmp("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let err = resume_sam::<CpuAutodiff, _>(
        env_maker(),
        Some(&demos()),
        &empty,
        None,
        &Default::default(),
        &|_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("no config.json"), "{err}");
    for d in [a, b, empty] {
        std::fs::remove_dir_all(d).ok();
    }
}
