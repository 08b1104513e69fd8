//! Checkpoints and resume: training 2N iterations equals training N, checkpointing, resuming
//! and training N more; killed writers, damaged files and mismatched runs are handled.

mod common;

use common::sam_metrics as metrics;
use sam::algos::adversarial::RewardKind;
use sam::algos::optim::LrSchedule;
use sam::algos::sam::SamPreset;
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
        seed: 11,
        interactions: 2 * 4 * 8, // 8 iterations
        train_steps: 2,
        buffer_size: 500,
        nstep: 5,
        eval_every: 3,
        eval_episodes: 2,
        param_noise_adapt_every: 3,
        checkpoint_every: 4,
        keep_checkpoints: 2,
        ..SamConfig::default()
    }
}

fn env_maker(id: &'static str) -> impl Fn(usize) -> Result<Box<dyn sam::core::Env>, AlgoError> {
    move |_| Ok(Box::new(sam::envs::make(id).unwrap()))
}

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("sam-resume-test-{name}-{}", std::process::id()))
}

fn read(dir: &Path, f: &str) -> Vec<u8> {
    std::fs::read(dir.join(f)).unwrap()
}

#[test]
fn resuming_from_a_checkpoint_equals_an_uninterrupted_run() {
    resume_equals_uninterrupted(1, SamPreset::Rescore, false, 0.0, LrSchedule::Constant);
}

/// With the rewards stored at collection (`rescore_rewards = false`) the stored rewards are
/// part of the state: a resumed run that re-scored its replay would diverge.
#[test]
fn resuming_with_stored_rewards_equals_an_uninterrupted_run() {
    resume_equals_uninterrupted(1, SamPreset::Paper, false, 0.0, LrSchedule::Constant);
}

/// The `td3` preset: a twin critic (its two heads and their Adam state in the checkpoint),
/// target-policy noise drawn from the collectors' generators, and the actor's update delay
/// counted from the restored training step.
#[test]
fn resuming_a_td3_preset_run_equals_an_uninterrupted_run() {
    resume_equals_uninterrupted(1, SamPreset::Td3, false, 0.0, LrSchedule::Constant);
}

/// The `td3bc` preset: the actor's behavioural-cloning term draws its expert rows with each
/// collector's replay generator, so a resume must restore those draws too (and the preset's
/// policy average, here at a rate that moves it within the short run).
#[test]
fn resuming_a_td3bc_preset_run_equals_an_uninterrupted_run() {
    resume_equals_uninterrupted(1, SamPreset::Td3Bc, false, 0.05, LrSchedule::Constant);
}

/// The same with the two collectors split over two learner threads (each thread writes its
/// collector's files; thread 0 the learner's).
#[test]
fn resuming_a_two_thread_run_equals_an_uninterrupted_one() {
    resume_equals_uninterrupted(2, SamPreset::Rescore, false, 0.0, LrSchedule::Constant);
}

/// DAC's absorbing states with the logit reward (and the discriminator's action
/// normalisation): the absorbing transitions are in the saved replay memories, the
/// normalisers' layout and the discriminator's action statistics in the state file.
#[test]
fn resuming_an_absorbing_states_run_equals_an_uninterrupted_run() {
    resume_equals_uninterrupted(1, SamPreset::Paper, true, 0.0, LrSchedule::Constant);
}

/// A slow average of the actor as the evaluated policy (`policy_average`): the average is in
/// the checkpoint, so the resumed run's evaluations and saved actor are the uninterrupted
/// run's.
#[test]
fn resuming_a_run_with_a_policy_average_equals_an_uninterrupted_run() {
    resume_equals_uninterrupted(1, SamPreset::Paper, false, 0.05, LrSchedule::Constant);
}

/// The exploration noises annealed over the budget (`noise_schedule = "linear"`): the schedule's
/// clock is set before each collection from the iteration, so a resumed run's rollouts use the
/// uninterrupted run's noise scales.
#[test]
fn resuming_a_run_with_a_noise_schedule_equals_an_uninterrupted_run() {
    resume_equals_uninterrupted(1, SamPreset::Paper, false, 0.0, LrSchedule::Linear);
}

/// A finished run extended to a longer budget (`interactions` of `resume_sam`) is the run of
/// that budget from the start: the same logs, final actor, `config.json` and `run.json`. The
/// shorter budget ends on an evaluation round (6 iterations, `eval_every = 3`), so `eval.csv`
/// has no extra round either.
#[test]
fn extending_a_finished_run_equals_a_run_of_the_longer_budget() {
    let (a, b) = (tmp("extend-long"), tmp("extend-short"));
    let d = demos();
    let dev = Default::default();
    let long = SamConfig {
        interactions: 2 * 4 * 12,
        keep_checkpoints: 4,
        ..cfg()
    };
    let short = SamConfig {
        interactions: 2 * 4 * 6,
        ..long.clone()
    };
    assert!(!long.depends_on_budget());
    for (c, dir) in [(long, &a), (short, &b)] {
        train_sam::<CpuAutodiff, _>(
            env_maker("InvertedPendulum-v5"),
            Some(&d),
            c,
            dir,
            &dev,
            &|_| {},
        )
        .unwrap();
    }
    assert!(b.join("actor.mpk").is_file());
    assert_ne!(read(&a, "eval.csv"), read(&b, "eval.csv"));
    let resume = |interactions: Option<usize>| {
        resume_sam::<CpuAutodiff, _>(
            env_maker("InvertedPendulum-v5"),
            Some(&d),
            &b,
            interactions,
            &dev,
            &|_| {},
        )
        .unwrap()
    };
    let load = |d: &Path| {
        let (actor, _) =
            sam::algos::nn::load_actor::<sam::algos::Cpu>(&d.join("actor"), &dev).unwrap();
        sam::algos::optim::flat_params(&actor)
    };
    // The extended run `b` against the long run `a`: logs (but timings), configs, final actor.
    let same_as_long = |when: &str| {
        assert_eq!(metrics(&a), metrics(&b), "metrics.csv identical {when}");
        for f in ["eval.csv", "config.json", "run.json"] {
            assert_eq!(read(&a, f), read(&b, f), "{f} identical {when}");
        }
        assert!(load(&a) == load(&b), "final actor identical {when}");
    };
    assert_eq!(resume(Some(96)).interactions, 96);
    same_as_long("after the extension");
    let log = std::fs::read_to_string(b.join("resume.log")).unwrap();
    assert!(
        log.contains("budget changed from 48 to 96 interactions"),
        "{log}"
    );
    // Killed after the budget changed, before the extension's first checkpoint (iteration 8):
    // a plain resume goes on to the new budget from the shorter run's last checkpoint.
    let ck = b.join("checkpoints");
    for f in ["iter-000000008", "iter-000000012"] {
        std::fs::remove_dir_all(ck.join(f)).unwrap();
    }
    for f in ["actor.mpk", "actor.json", "obs_norm.json"] {
        std::fs::remove_file(b.join(f)).unwrap();
    }
    assert!(ck.join("iter-000000006").is_dir());
    assert_eq!(resume(None).interactions, 96);
    same_as_long("after the killed extension's plain resume");
    for d in [a, b] {
        std::fs::remove_dir_all(d).ok();
    }
}

fn resume_equals_uninterrupted(
    threads: usize,
    preset: SamPreset,
    absorbing: bool,
    policy_average: f64,
    noise_schedule: LrSchedule,
) {
    let name = |x: &str| {
        tmp(&format!(
            "{x}{threads}{preset}{absorbing}{policy_average}{noise_schedule:?}"
        ))
    };
    let (a, b) = (name("a"), name("b"));
    let d = demos();
    let dev = Default::default();
    let cfg = || SamConfig {
        threads,
        absorbing_states: absorbing,
        disc_normalize_actions: absorbing,
        policy_average,
        noise_schedule,
        reward: if absorbing {
            RewardKind::Logit
        } else {
            SamConfig::default().reward
        },
        ..preset.config_with(cfg())
    };
    train_sam::<CpuAutodiff, _>(
        env_maker("InvertedPendulum-v5"),
        Some(&d),
        cfg(),
        &a,
        &dev,
        &|_| {},
    )
    .unwrap();
    train_sam::<CpuAutodiff, _>(
        env_maker("InvertedPendulum-v5"),
        Some(&d),
        cfg(),
        &b,
        &dev,
        &|_| {},
    )
    .unwrap();
    let ck = b.join("checkpoints");
    assert!(ck.join("iter-000000004").join("meta.json").is_file());
    assert!(ck.join("iter-000000008").join("meta.json").is_file());
    // Simulate a crash after iteration 4: the final checkpoint and outputs are gone, a killed
    // writer left a half-written staging directory, and the logs ran past the checkpoint.
    std::fs::remove_dir_all(ck.join("iter-000000008")).unwrap();
    std::fs::create_dir_all(ck.join(".iter-000000006.tmp")).unwrap();
    std::fs::write(
        ck.join(".iter-000000006.tmp").join("w0-actor.mpk"),
        b"partial",
    )
    .unwrap();
    std::fs::remove_file(b.join("actor.mpk")).unwrap();
    let r = resume_sam::<CpuAutodiff, _>(
        env_maker("InvertedPendulum-v5"),
        Some(&d),
        &b,
        None,
        &dev,
        &|_| {},
    )
    .unwrap();
    assert_eq!(r.interactions, 64);
    assert_eq!(
        metrics(&a),
        metrics(&b),
        "metrics.csv identical except timings"
    );
    assert_eq!(
        read(&a, "eval.csv"),
        read(&b, "eval.csv"),
        "eval.csv identical"
    );
    if policy_average > 0.0 {
        assert_eq!(
            read(&a, "eval_online.csv"),
            read(&b, "eval_online.csv"),
            "the online actor's evaluations identical"
        );
        assert!(read(&a, "eval_online.csv").len() > 100);
    } else {
        assert!(!a.join("eval_online.csv").exists());
    }
    // The records carry random parameter ids; the values must be identical.
    let load = |d: &Path| {
        let (actor, _) =
            sam::algos::nn::load_actor::<sam::algos::Cpu>(&d.join("actor"), &dev).unwrap();
        sam::algos::optim::flat_params(&actor)
    };
    assert!(load(&a) == load(&b), "final actor identical");
    assert!(
        !ck.join(".iter-000000006.tmp").exists(),
        "stale staging removed"
    );
    for d in [a, b] {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn damaged_or_mismatched_checkpoints_are_refused_clearly() {
    let dir = tmp("bad");
    let d = demos();
    let dev = Default::default();
    // Resuming a run that never checkpointed.
    std::fs::create_dir_all(&dir).unwrap();
    match resume_sam::<CpuAutodiff, _>(
        env_maker("InvertedPendulum-v5"),
        Some(&d),
        &dir,
        None,
        &dev,
        &|_| {},
    ) {
        Err(AlgoError::Checkpoint { detail, .. }) => {
            assert!(detail.contains("no complete checkpoint"))
        }
        other => panic!("{other:?}"),
    }
    train_sam::<CpuAutodiff, _>(
        env_maker("InvertedPendulum-v5"),
        Some(&d),
        cfg(),
        &dir,
        &dev,
        &|_| {},
    )
    .unwrap();
    // Another task.
    match resume_sam::<CpuAutodiff, _>(env_maker("Hopper-v5"), None, &dir, None, &dev, &|_| {}) {
        Err(e @ AlgoError::Checkpoint { .. }) => {
            assert!(
                e.to_string().contains("trained on InvertedPendulum-v5"),
                "{e}"
            )
        }
        other => panic!("{other:?}"),
    }
    // Other demonstrations.
    let other = d.random(8, 99).unwrap();
    match resume_sam::<CpuAutodiff, _>(
        env_maker("InvertedPendulum-v5"),
        Some(&other),
        &dir,
        None,
        &dev,
        &|_| {},
    ) {
        Err(e @ AlgoError::Checkpoint { .. }) => {
            assert!(e.to_string().contains("demonstrations differ"), "{e}")
        }
        other => panic!("{other:?}"),
    }
    // A damaged file in the newest checkpoint: the resume falls back to the previous intact
    // one, says so, sets the damaged one aside and ends as the uninterrupted run did.
    let (eval_before, metrics_before) = (read(&dir, "eval.csv"), metrics(&dir));
    let damage = |ck: &Path, file: &str| {
        let p = ck.join(file);
        let mut bytes = std::fs::read(&p).unwrap();
        let k = bytes.len() / 2;
        bytes[k] ^= 0x40;
        std::fs::write(&p, bytes).unwrap();
    };
    let ckpts = dir.join("checkpoints");
    let newest = ckpts.join("iter-000000008");
    damage(&newest, "learner-critic.mpk");
    // The checkpoint resumed from says it was written on a CPU of another SIMD level: the
    // resume goes on and notes it (meta.json itself is not checksummed).
    let meta_path = ckpts.join("iter-000000004").join("meta.json");
    let mut meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&meta_path).unwrap()).unwrap();
    assert_eq!(meta["simd"], sam::algos::run::simd_level(), "recorded");
    meta["simd"] = "x86-64-v2".into();
    std::fs::write(&meta_path, serde_json::to_string(&meta).unwrap()).unwrap();
    let resume = || {
        resume_sam::<CpuAutodiff, _>(
            env_maker("InvertedPendulum-v5"),
            Some(&d),
            &dir,
            None,
            &dev,
            &|_| {},
        )
    };
    let r = resume().unwrap();
    assert_eq!(r.interactions, 64);
    assert_eq!(read(&dir, "eval.csv"), eval_before, "eval.csv as before");
    assert_eq!(metrics(&dir), metrics_before, "metrics.csv as before");
    let log = std::fs::read_to_string(dir.join("resume.log")).unwrap();
    assert!(
        log.contains("iter-000000008 is damaged")
            && log.contains("learner-critic.mpk")
            && log.contains("resuming from iter-000000004"),
        "{log}"
    );
    assert_eq!(
        log.contains("written on a CPU whose kernels run at x86-64-v2"),
        sam::algos::run::simd_level() != "x86-64-v2",
        "{log}"
    );
    assert!(ckpts.join("damaged-iter-000000008").is_dir(), "set aside");
    assert!(
        newest.join("meta.json").is_file(),
        "iteration 8 written again"
    );
    // Every checkpoint damaged (one cut short, one changed): refused, listing both.
    let p = ckpts.join("iter-000000004").join("meta.json");
    let text = std::fs::read_to_string(&p).unwrap();
    let cut = ckpts.join("iter-000000004").join("learner-actor.mpk");
    let len = std::fs::metadata(&cut).unwrap().len();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&cut)
        .unwrap()
        .set_len(len / 2)
        .unwrap();
    damage(&newest, "learner-actor.mpk");
    match resume() {
        Err(e @ AlgoError::Checkpoint { .. }) => {
            let m = e.to_string();
            assert!(
                m.contains("no intact checkpoint")
                    && m.contains("iter-000000004")
                    && m.contains("iter-000000008")
                    && m.contains("bytes, meta.json says"),
                "{m}"
            )
        }
        other => panic!("{other:?}"),
    }
    assert!(text.contains("learner-actor.mpk"));
    // Repair both (the damage was a flipped byte and a cut) for the format check below.
    damage(&newest, "learner-actor.mpk");
    std::fs::remove_dir_all(ckpts.join("iter-000000004")).unwrap();
    // A checkpoint of an earlier layout (format 3: one generator per collector) is refused
    // clearly, and so is one of a later version.
    let meta = newest.join("meta.json");
    let text = std::fs::read_to_string(&meta).unwrap();
    assert!(text.contains("\"format\": 5"), "{text}");
    for (format, says) in [
        (3, "start the run again"),
        (6, "is newer than this version"),
    ] {
        let changed = text.replace("\"format\": 5", &format!("\"format\": {format}"));
        std::fs::write(&meta, changed).unwrap();
        match resume_sam::<CpuAutodiff, _>(
            env_maker("InvertedPendulum-v5"),
            Some(&d),
            &dir,
            Some(96),
            &dev,
            &|_| {},
        ) {
            Err(e @ AlgoError::Checkpoint { .. }) => {
                let m = e.to_string();
                assert!(
                    m.contains(&format!("format {format}"))
                        && m.contains("formats 4 to 5")
                        && m.contains(says),
                    "{m}"
                )
            }
            other => panic!("{other:?}"),
        }
    }
    std::fs::remove_dir_all(dir).ok();
}
