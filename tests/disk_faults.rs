//! Disk full and read-only: a checkpoint or log write that fails with ENOSPC or EACCES stops the
//! run with an error naming the file, leaves the previous checkpoint intact, and `--resume`
//! (here `resume_sam` / `resume_gail`) works once the disk is writable again, ending exactly as
//! the uninterrupted run.
//!
//! The failures are injected at the write paths' fault points (sam-algos' `failpoints` feature,
//! on for these tests only), with the OS error the kernel would return. A real full filesystem
//! is tried by `tools/disk_full.sh` (a tiny tmpfs; needs root).

mod common;

use common::{demos, fresh_dir, gail_metrics, sam_metrics};
use sam::algos::run::Progress;
use sam::algos::{
    AlgoError, CpuAutodiff, GailConfig, SamConfig, resume_gail, resume_sam, train_gail, train_sam,
};
use std::path::Path;

use common::inverted_pendulum as env;

fn sam_cfg() -> SamConfig {
    common::tiny_sam(21)
}

fn gail_cfg() -> GailConfig {
    GailConfig {
        workers: 2,
        seed: 5,
        rollout_steps: 128,
        g_steps: 2,
        interactions: 4 * 2 * 128 * 2, // 4 iterations of 512 interactions
        eval_episodes: 2,
        checkpoint_every: 2,
        ..GailConfig::default()
    }
}

/// A progress callback that arms fault point `point` with `action` once `after` interactions
/// are done (after the first checkpoint).
fn arm_after(point: &'static str, action: &'static str, after: usize) -> impl Fn(&Progress) + Sync {
    move |p: &Progress| {
        if p.interactions >= after {
            fail::cfg(point, action).unwrap();
        }
    }
}

/// The error must be an I/O error naming a file inside `dir` and the OS's message.
fn assert_names_file(e: &AlgoError, dir: &Path, os: &str) {
    match e {
        AlgoError::Io { path, message } => {
            assert!(path.starts_with(&dir.display().to_string()), "{e}");
            assert!(message.contains(os), "{e}");
        }
        other => panic!("expected an I/O error, got {other:?}"),
    }
}

fn sam_fault_then_resume(point: &'static str, action: &'static str, os: &str, name: &str) {
    let d = demos("InvertedPendulum-v5");
    let dev = Default::default();
    let (a, b) = (
        fresh_dir(&format!("{name}-a")),
        fresh_dir(&format!("{name}-b")),
    );
    train_sam::<CpuAutodiff, _>(env, Some(&d), sam_cfg(), &a, &dev, &|_| {}).unwrap();
    let arm = arm_after(point, action, 40);
    let e = train_sam::<CpuAutodiff, _>(env, Some(&d), sam_cfg(), &b, &dev, &arm).unwrap_err();
    fail::remove(point);
    assert_names_file(&e, &b, os);
    let ck = b.join("checkpoints");
    assert!(
        ck.join("iter-000000004").join("meta.json").is_file(),
        "previous checkpoint kept"
    );
    assert!(!ck.join("iter-000000008").exists());
    assert!(!b.join(".lock").exists(), "lock released on error");
    let r = resume_sam::<CpuAutodiff, _>(env, Some(&d), &b, None, &dev, &|_| {}).unwrap();
    assert_eq!(r.interactions, 64);
    common::assert_same_logs(&a, &b, sam_metrics, name);
    let leftovers: Vec<String> = walk(&b)
        .into_iter()
        .filter(|p| p.contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    for d in [a, b] {
        std::fs::remove_dir_all(d).ok();
    }
}

fn walk(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(walk(&p));
        }
        out.push(p.display().to_string());
    }
    out
}

/// One test, so that the process-wide fault points of one case never fire in another.
#[test]
fn failed_writes_stop_the_run_clearly_and_resume_ends_as_uninterrupted() {
    let scenario = fail::FailScenario::setup();
    // The disk fills while the second checkpoint is written.
    sam_fault_then_resume(
        "sam::checkpoint",
        "return(ENOSPC)",
        "No space left on device",
        "sam-enospc",
    );
    // The logs become unwritable (permissions changed under the run).
    sam_fault_then_resume(
        "sam::log",
        "return(EACCES)",
        "Permission denied",
        "sam-eacces",
    );
    // GAIL: every file write fails from the third iteration on (its evaluation's best policy,
    // or the checkpoint).
    let d = demos("InvertedPendulum-v5");
    let dev = Default::default();
    let (a, b) = (fresh_dir("gail-enospc-a"), fresh_dir("gail-enospc-b"));
    train_gail::<CpuAutodiff, _>(env, Some(&d), gail_cfg(), &a, &dev, &|_| {}).unwrap();
    let arm = arm_after("sam::write", "return(ENOSPC)", 1536);
    let e = train_gail::<CpuAutodiff, _>(env, Some(&d), gail_cfg(), &b, &dev, &arm).unwrap_err();
    fail::remove("sam::write");
    assert_names_file(&e, &b, "No space left on device");
    assert!(b.join("checkpoints/iter-000000002/meta.json").is_file());
    let r = resume_gail::<CpuAutodiff, _>(env, Some(&d), &b, None, &dev, &|_| {}).unwrap();
    assert_eq!(r.interactions, 2048);
    common::assert_same_logs(&a, &b, gail_metrics, "GAIL");
    for d in [a, b] {
        std::fs::remove_dir_all(d).ok();
    }
    scenario.teardown();
}
