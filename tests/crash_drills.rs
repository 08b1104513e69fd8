//! Crash drills (`#[ignore]`d, ~7 minutes in the test profile; README says how to run them):
//! a child process training SAM, and one training GAIL, is killed with SIGKILL five times at random moments -
//! some while it writes a checkpoint - and resumed each time; the final `eval.csv`, metrics and
//! policy equal those of the uninterrupted run. And a run on a real, tiny filesystem that fills
//! up stops with the OS's error naming the file, and resumes once space is back.
//!
//! ```text
//! cargo test --workspace --test crash_drills -- --ignored --test-threads 1
//! ```
//!
//! The children are this test binary itself, started on the hidden test `drill_child` with the
//! run to make in environment variables.

mod common;

use common::{demos, fresh_dir, gail_metrics, sam_metrics};
use rand::{Rng, SeedableRng};
use sam::algos::{
    CpuAutodiff, GailConfig, SamConfig, resume_gail, resume_sam, train_gail, train_sam,
};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const ENV: &str = "InvertedPendulum-v5";

use common::inverted_pendulum as env;

/// A SAM run of ~20 s in release, checkpointing every 10 iterations (80 interactions).
fn sam_cfg() -> SamConfig {
    SamConfig {
        workers: 2,
        seed: 7,
        interactions: 3_200,
        eval_every: 50,
        eval_episodes: 3,
        checkpoint_every: 10,
        checkpoint_minutes: 0.0,
        ..SamConfig::default()
    }
}

/// A GAIL run of ~20 s in release, checkpointing every iteration.
fn gail_cfg() -> GailConfig {
    GailConfig {
        workers: 2,
        seed: 7,
        rollout_steps: 512,
        interactions: 40 * 2 * 512,
        eval_episodes: 3,
        checkpoint_every: 1,
        checkpoint_minutes: 0.0,
        ..GailConfig::default()
    }
}

/// The child side: trains or resumes the run the environment names, exits 0 on success and 3
/// with the error on stderr otherwise. Without `SAM_DRILL` it does nothing.
#[test]
#[ignore = "a child process of the drills below"]
fn drill_child() {
    let (Ok(algo), Ok(dir), Ok(mode)) = (
        std::env::var("SAM_DRILL"),
        std::env::var("SAM_DRILL_DIR"),
        std::env::var("SAM_DRILL_MODE"),
    ) else {
        return;
    };
    let d = demos(ENV);
    let dev = Default::default();
    let dir = Path::new(&dir);
    let quiet = &|_: &sam::algos::run::Progress| {};
    let done = match (algo.as_str(), mode.as_str()) {
        ("sam", "new") => {
            train_sam::<CpuAutodiff, _>(env, Some(&d), sam_cfg(), dir, &dev, quiet).map(|_| ())
        }
        ("sam", _) => {
            resume_sam::<CpuAutodiff, _>(env, Some(&d), dir, None, &dev, quiet).map(|_| ())
        }
        ("gail", "new") => {
            train_gail::<CpuAutodiff, _>(env, Some(&d), gail_cfg(), dir, &dev, quiet).map(|_| ())
        }
        _ => resume_gail::<CpuAutodiff, _>(env, Some(&d), dir, None, &dev, quiet).map(|_| ()),
    };
    if let Err(e) = done {
        eprintln!("drill child error: {e}");
        std::process::exit(3);
    }
    std::process::exit(0);
}

fn spawn(algo: &str, dir: &Path, mode: &str) -> Child {
    Command::new(std::env::current_exe().unwrap())
        .args(["--ignored", "--exact", "drill_child", "--nocapture"])
        .env("SAM_DRILL", algo)
        .env("SAM_DRILL_DIR", dir)
        .env("SAM_DRILL_MODE", mode)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Runs a child to its end and returns its exit code and stderr.
fn finish(c: Child) -> (Option<i32>, String) {
    let out = c.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Whether a checkpoint is being written in `dir` (a staging directory exists).
fn staging(dir: &Path) -> bool {
    std::fs::read_dir(dir.join("checkpoints")).is_ok_and(|rd| {
        rd.flatten()
            .any(|e| e.file_name().to_string_lossy().starts_with(".iter-"))
    })
}

/// Five SIGKILLs at random moments (every other one as soon as a checkpoint is being
/// written), five resumes, then the run to its end: equal to the uninterrupted run.
fn drill(algo: &str, seed: u64) {
    let reference = fresh_dir(&format!("drill-{algo}-ref"));
    let (code, err) = finish(spawn(algo, &reference, "new"));
    assert_eq!(code, Some(0), "uninterrupted run failed: {err}");
    let dir = fresh_dir(&format!("drill-{algo}"));
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let (mut kills, mut in_checkpoint) = (0, 0);
    let mut mode = "new";
    while kills < 5 {
        let mut c = spawn(algo, &dir, mode);
        let start = Instant::now();
        if kills % 2 == 1 {
            while !staging(&dir) && c.try_wait().unwrap().is_none() {
                assert!(
                    start.elapsed() < Duration::from_secs(120),
                    "no checkpoint written"
                );
                std::thread::sleep(Duration::from_micros(200));
            }
        } else {
            let wait = Duration::from_millis(rng.random_range(300..3_000));
            while start.elapsed() < wait && c.try_wait().unwrap().is_none() {
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        assert!(
            c.try_wait().unwrap().is_none(),
            "the run ended before kill {}: {}",
            kills + 1,
            finish(c).1
        );
        in_checkpoint += usize::from(staging(&dir));
        c.kill().unwrap(); // SIGKILL
        c.wait().unwrap();
        kills += 1;
        mode = "resume";
    }
    let (code, err) = finish(spawn(algo, &dir, "resume"));
    assert_eq!(code, Some(0), "final resume failed: {err}");
    assert!(
        in_checkpoint >= 2,
        "only {in_checkpoint} kills inside a checkpoint write"
    );
    let metrics = if algo == "sam" {
        sam_metrics
    } else {
        gail_metrics
    };
    common::assert_same_logs(&reference, &dir, metrics, algo);
    let policy = if algo == "sam" {
        "actor.mpk"
    } else {
        "policy.mpk"
    };
    assert_eq!(
        params(&reference, policy),
        params(&dir, policy),
        "{algo}: final policy"
    );
    eprintln!(
        "{algo}: {kills} kills ({in_checkpoint} inside a checkpoint write), result identical"
    );
    for d in [reference, dir] {
        std::fs::remove_dir_all(d).ok();
    }
}

/// The parameters of a saved policy (records carry random parameter ids: compare values).
fn params(dir: &Path, file: &str) -> Vec<f32> {
    let dev = Default::default();
    let stem = dir.join(file.trim_end_matches(".mpk"));
    if file.starts_with("actor") {
        let (a, _) = sam::algos::nn::load_actor::<sam::algos::Cpu>(&stem, &dev).unwrap();
        sam::algos::optim::flat_params(&a)
    } else {
        let (p, _) = sam::algos::nn::load_policy::<sam::algos::Cpu>(&stem, &dev).unwrap();
        sam::algos::optim::flat_params(&p)
    }
}

#[test]
#[ignore = "crash drill, ~3 min"]
fn sam_survives_five_sigkills() {
    drill("sam", 1);
}

#[test]
#[ignore = "crash drill, ~3 min"]
fn gail_survives_five_sigkills() {
    drill("gail", 2);
}

/// A real full disk: the run trains on a 6 MiB tmpfs; once its first checkpoint exists, a file
/// takes all the free space; the run must stop with `No space left on device` naming a file of
/// the run; with the file deleted, the resumed run ends as the uninterrupted one. Needs root
/// (to mount); without it the test says so and passes unless `SAM_REQUIRE_TMPFS=1` (CI sets it).
#[test]
#[ignore = "disk-full drill, needs root"]
fn a_full_disk_stops_the_run_clearly_and_resume_completes_it() {
    let mnt = fresh_dir("tmpfs");
    std::fs::create_dir_all(&mnt).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=6m", "tmpfs"])
        .arg(&mnt)
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        assert!(
            std::env::var("SAM_REQUIRE_TMPFS").is_err(),
            "could not mount a tmpfs (root needed)"
        );
        eprintln!("skipped: mounting a tmpfs needs root");
        return;
    }
    struct Unmount<'a>(&'a Path);
    impl Drop for Unmount<'_> {
        fn drop(&mut self) {
            let _ = Command::new("umount").arg(self.0).status();
        }
    }
    let _unmount = Unmount(&mnt);
    let reference = fresh_dir("diskfull-ref");
    let (code, err) = finish(spawn("sam", &reference, "new"));
    assert_eq!(code, Some(0), "uninterrupted run failed: {err}");
    let run = mnt.join("run");
    let mut c = spawn("sam", &run, "new");
    let start = Instant::now();
    while !run.join("checkpoints/iter-000000010/meta.json").is_file() {
        assert!(
            c.try_wait().unwrap().is_none(),
            "the run ended before its first checkpoint: {}",
            finish(c).1
        );
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no first checkpoint"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    let filler = mnt.join("filler");
    {
        use std::io::Write;
        let mut f = std::fs::File::create(&filler).unwrap();
        let block = vec![0u8; 4096];
        while f.write_all(&block).is_ok() {}
        let _ = f.sync_all();
    }
    let (code, err) = finish(c);
    assert_eq!(code, Some(3), "the run should stop with an error: {err}");
    assert!(
        err.contains("No space left on device") && err.contains(&run.display().to_string()),
        "{err}"
    );
    std::fs::remove_file(&filler).unwrap();
    let (code, err) = finish(spawn("sam", &run, "resume"));
    assert_eq!(code, Some(0), "resume after freeing space failed: {err}");
    common::assert_same_logs(&reference, &run, sam_metrics, "full disk");
    std::fs::remove_dir_all(reference).ok();
}
