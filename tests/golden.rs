//! Golden runs: a short run of every trainer (SAM with the paper's and the `td3bc` settings on
//! InvertedPendulum, SAM on Hopper with full 96-step windows, GAIL-TRPO, GAIL-PPO, BC, TD3) whose
//! outputs are committed in `tests/golden/<case>/`: `eval.csv` as written, `metrics.csv`
//! without its wall-clock columns, and the final policy's parameters (count and FNV-1a hash of
//! their bits). Every rerun must give them to the bit; a difference fails with the first
//! differing row.
//!
//! The files were made with kernels at `x86-64-v3` (`sam::algos::run::simd_level()`), which is
//! where this workspace's kernels run on every x86-64 CPU with AVX2 and FMA, AVX-512 ones
//! included (`third_party/README.md`). On a machine whose kernels run at another level (no AVX2,
//! or aarch64) the runs are other, equally valid realisations and the comparison is skipped
//! with a note. `SAM_GOLDEN_WRITE=1 cargo test --test golden` rewrites the files (after a change
//! that is meant to change the runs; say why in the commit).

mod common;

use sam::algos::bc::BcConfig;
use sam::algos::gail::PolicyOptimizer;
use sam::algos::sam::SamPreset;
use sam::algos::td3::Td3Config;
use sam::algos::{Cpu, CpuAutodiff, GailConfig, SamConfig};
use std::path::{Path, PathBuf};

/// The kernel level the committed files were made at.
const GOLDEN_LEVEL: &str = "x86-64-v3";

fn golden_dir(case: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(case)
}

/// `metrics.csv` without the columns that measure time (`wall_seconds`, `*_per_second`).
fn metrics_without_time(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| header[i] != "wall_seconds" && !header[i].ends_with("_per_second"))
        .collect();
    let row = |l: &str| {
        let f: Vec<&str> = l.split(',').collect();
        keep.iter().map(|&i| f[i]).collect::<Vec<_>>().join(",")
    };
    let mut out = row(&header.join(","));
    out.push('\n');
    for l in lines {
        out.push_str(&row(l));
        out.push('\n');
    }
    out
}

/// Count and FNV-1a hash of the bits of a saved policy's parameters (`stem`: `actor`,
/// `actor_final`, `policy`): the saved file also holds burn's random parameter ids, which differ
/// between runs.
fn params_digest(dir: &Path, stem: &str) -> String {
    let dev = Default::default();
    let params = if stem.starts_with("actor") {
        let (a, _) = sam::algos::nn::load_actor::<Cpu>(&dir.join(stem), &dev).unwrap();
        sam::algos::optim::flat_params(&a)
    } else {
        let (p, _) = sam::algos::nn::load_policy::<Cpu>(&dir.join(stem), &dev).unwrap();
        sam::algos::optim::flat_params(&p)
    };
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in &params {
        for b in p.to_bits().to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    format!("{stem}: {} parameters, fnv1a64 {h:016x}\n", params.len())
}

/// What a case's run left that must not change: file name -> contents.
fn outputs(dir: &Path, policy: &str) -> Vec<(&'static str, String)> {
    let mut out = vec![
        (
            "eval.csv",
            std::fs::read_to_string(dir.join("eval.csv")).unwrap(),
        ),
        ("metrics.csv", metrics_without_time(dir)),
        ("params.txt", params_digest(dir, policy)),
    ];
    if dir.join("eval_online.csv").is_file() {
        out.push((
            "eval_online.csv",
            std::fs::read_to_string(dir.join("eval_online.csv")).unwrap(),
        ));
    }
    out
}

/// Compares (or with `SAM_GOLDEN_WRITE=1` writes) a case's outputs against its golden files.
fn check(case: &str, dir: &Path, policy: &str) {
    let level = sam::algos::run::simd_level();
    let golden = golden_dir(case);
    let got = outputs(dir, policy);
    if std::env::var_os("SAM_GOLDEN_WRITE").is_some() {
        assert_eq!(
            level, GOLDEN_LEVEL,
            "golden files are made at {GOLDEN_LEVEL}"
        );
        std::fs::create_dir_all(&golden).unwrap();
        for (name, text) in &got {
            std::fs::write(golden.join(name), text).unwrap();
        }
        eprintln!("{case}: golden files written to {}", golden.display());
        return;
    }
    if level != GOLDEN_LEVEL {
        eprintln!(
            "{case}: kernels at {level}, golden files at {GOLDEN_LEVEL}: a run of another level \
             is another realisation, not compared"
        );
        return;
    }
    for (name, text) in &got {
        let path = golden.join(name);
        let want = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{}: {e} (SAM_GOLDEN_WRITE=1 makes it)", path.display()));
        if &want == text {
            continue;
        }
        let (w, g): (Vec<&str>, Vec<&str>) = (want.lines().collect(), text.lines().collect());
        let row = (0..w.len().max(g.len()))
            .find(|&i| w.get(i) != g.get(i))
            .unwrap_or(0);
        panic!(
            "{case}: {name} differs from {} first at line {} (of {} committed, {} now):\n  \
             committed: {}\n  this run:  {}",
            path.display(),
            row + 1,
            w.len(),
            g.len(),
            w.get(row).unwrap_or(&"(none)"),
            g.get(row).unwrap_or(&"(none)")
        );
    }
}

fn sam_case(case: &str, env_id: &str, cfg: SamConfig) {
    let dir = common::fresh_dir(&format!("golden-{case}"));
    sam::algos::train_sam::<CpuAutodiff, _>(
        sam::env_factory(env_id),
        Some(&common::demos(env_id)),
        cfg,
        &dir,
        &Default::default(),
        &|_| {},
    )
    .unwrap();
    check(case, &dir, "actor");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn golden_sam_inverted_pendulum() {
    let cfg = SamConfig {
        workers: 2,
        interactions: 1200,
        eval_every: 25,
        eval_episodes: 3,
        ..SamConfig::default()
    };
    sam_case("sam-ip", "InvertedPendulum-v5", cfg);
}

/// The twin critic, target smoothing, delayed actor, policy average (`eval_online.csv`) and the
/// behavioural-cloning term.
#[test]
fn golden_sam_td3bc_inverted_pendulum() {
    let cfg = SamConfig {
        workers: 2,
        interactions: 800,
        eval_every: 25,
        eval_episodes: 2,
        seed: 3,
        ..SamConfig::preset(SamPreset::Td3Bc)
    };
    sam_case("sam-td3bc-ip", "InvertedPendulum-v5", cfg);
}

/// A few Hopper iterations past the point where every worker's 96-step windows are full.
#[test]
fn golden_sam_hopper() {
    let cfg = SamConfig {
        workers: 4,
        interactions: 2400,
        eval_every: 10,
        eval_episodes: 1,
        seed: 1,
        ..SamConfig::default()
    };
    sam_case("sam-hopper", "Hopper-v5", cfg);
}

fn gail_case(case: &str, optimizer: PolicyOptimizer) {
    let dir = common::fresh_dir(&format!("golden-{case}"));
    let cfg = GailConfig {
        optimizer,
        workers: 2,
        rollout_steps: 512,
        // Two iterations of 3 policy steps on 2 x 512 steps each.
        interactions: 2 * 3 * 2 * 512,
        eval_episodes: 3,
        seed: 2,
        ..GailConfig::default()
    };
    sam::algos::train_gail::<CpuAutodiff, _>(
        sam::env_factory("InvertedPendulum-v5"),
        Some(&common::demos("InvertedPendulum-v5")),
        cfg,
        &dir,
        &Default::default(),
        &|_| {},
    )
    .unwrap();
    check(case, &dir, "policy");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn golden_gail_trpo_inverted_pendulum() {
    gail_case("gail-trpo-ip", PolicyOptimizer::Trpo);
}

#[test]
fn golden_gail_ppo_inverted_pendulum() {
    gail_case("gail-ppo-ip", PolicyOptimizer::Ppo);
}

#[test]
fn golden_bc_hopper() {
    let dir = common::fresh_dir("golden-bc");
    let cfg = BcConfig {
        epochs: 4,
        eval_every: 2,
        eval_episodes: 2,
        seed: 4,
        ..BcConfig::default()
    };
    let mut env = sam::envs::make("Hopper-v5").unwrap();
    sam::algos::train_bc::<CpuAutodiff>(
        &mut env,
        &common::demos("Hopper-v5"),
        cfg,
        &dir,
        &Default::default(),
        &|_| {},
    )
    .unwrap();
    check("bc-hopper", &dir, "policy");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn golden_td3_inverted_pendulum() {
    let dir = common::fresh_dir("golden-td3");
    let cfg = Td3Config {
        hidden: vec![64, 64],
        batch_size: 64,
        buffer_size: 10_000,
        start_steps: 400,
        total_steps: 1200,
        eval_every: 400,
        eval_episodes: 2,
        seed: 5,
        ..Td3Config::default()
    };
    let mut env = sam::envs::make("InvertedPendulum-v5").unwrap();
    let mut eval_env = sam::envs::make("InvertedPendulum-v5").unwrap();
    sam::algos::train_td3::<CpuAutodiff, _, _>(
        &mut env,
        &mut eval_env,
        cfg,
        &dir,
        &Default::default(),
        &mut |_| {},
    )
    .unwrap();
    let info = sam::algos::run::RunInfo::load(&dir).unwrap();
    assert_eq!(
        (info.algorithm.as_str(), info.seed, info.interactions),
        ("td3", 5, 1200)
    );
    assert_eq!(info.simd.as_deref(), Some(sam::algos::run::simd_level()));
    check("td3-ip", &dir, "actor_final");
    std::fs::remove_dir_all(&dir).ok();
}
