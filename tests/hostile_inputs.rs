//! Seeded mutation fuzzing of every loader, in the default suite: thousands of byte-mutated
//! copies of valid files (demonstrations in the three npz layouts, configs, each kind of
//! checkpoint file) must each give `Ok` or an error with a message - never a panic - and never
//! allocate more than a bounded amount while being read (a counting global allocator measures
//! the peak of every input).
//!
//! The same decoders are `cargo fuzz` targets in `fuzz/` (docs/RELIABILITY.md) for open-ended
//! runs; this test keeps them from regressing in seconds.

mod common;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The system allocator, counting live bytes and their peak.
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
/// The largest peak of any input so far (for the report).
static WORST: AtomicUsize = AtomicUsize::new(0);

#[allow(unsafe_code)]
// SAFETY: every call is forwarded to `System` unchanged; only counters are added.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(l) };
        if !p.is_null() {
            let now = LIVE.fetch_add(l.size(), Ordering::Relaxed) + l.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(l) };
        if !p.is_null() {
            let now = LIVE.fetch_add(l.size(), Ordering::Relaxed) + l.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) };
        LIVE.fetch_sub(l.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        let q = unsafe { System.realloc(p, l, new) };
        if !q.is_null() {
            LIVE.fetch_sub(l.size(), Ordering::Relaxed);
            let now = LIVE.fetch_add(new, Ordering::Relaxed) + new;
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        q
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Largest allocation peak above the live bytes before the call that any single input may
/// cause: 96 MiB (the npz reader accepts entries up to 64 MiB before its compression-ratio
/// guard applies; everything else is bounded by its input's size).
const PEAK_LIMIT: usize = 96 << 20;

/// Runs `decode` on `input` and returns whether it was accepted; panics (failing the test) on a
/// panic inside, an error without a message, or an allocation peak above [`PEAK_LIMIT`].
fn check(what: &str, input: &[u8], decode: &dyn Fn(&[u8]) -> Result<(), String>) -> bool {
    let base = LIVE.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| decode(input)));
    let peak = PEAK.load(Ordering::Relaxed).saturating_sub(base);
    WORST.fetch_max(peak, Ordering::Relaxed);
    let r = r.unwrap_or_else(|_| {
        let path = std::env::temp_dir().join(format!("sam-hostile-{what}.bin"));
        std::fs::write(&path, input).unwrap();
        panic!(
            "{what}: the decoder panicked on the input saved as {}",
            path.display()
        )
    });
    assert!(
        peak <= PEAK_LIMIT,
        "{what}: {peak} bytes allocated for a {}-byte input",
        input.len()
    );
    match r {
        Ok(()) => true,
        Err(m) => {
            assert!(!m.trim().is_empty(), "{what}: an error without a message");
            false
        }
    }
}

/// One to three random mutations: bit flips, interesting bytes, large integers written over
/// lengths, truncation, deleted or duplicated ranges, a splice from another input.
fn mutate(rng: &mut StdRng, input: &[u8], other: &[u8]) -> Vec<u8> {
    let mut v = input.to_vec();
    for _ in 0..rng.random_range(1..=3) {
        if v.is_empty() {
            v.push(0);
        }
        let at = rng.random_range(0..v.len());
        match rng.random_range(0..7) {
            0 => {
                for _ in 0..rng.random_range(1..=8) {
                    let k = rng.random_range(0..v.len());
                    v[k] ^= 1 << rng.random_range(0..8);
                }
            }
            1 => v[at] = [0x00, 0xff, 0x7f, 0x80, b'9', b'-'][rng.random_range(0..6)],
            2 => {
                let big: [u64; 4] = [u64::from(u32::MAX), 1 << 40, i64::MAX as u64, 1 << 31];
                let bytes = big[rng.random_range(0..4)].to_le_bytes();
                let n = [2, 4, 8][rng.random_range(0..3)].min(v.len() - at);
                v[at..at + n].copy_from_slice(&bytes[..n]);
            }
            3 => v.truncate(at),
            4 => {
                let end = (at + rng.random_range(1..64)).min(v.len());
                v.drain(at..end);
            }
            5 => {
                let end = (at + rng.random_range(1..64)).min(v.len());
                let chunk = v[at..end].to_vec();
                let to = rng.random_range(0..=v.len());
                v.splice(to..to, chunk);
            }
            _ => {
                if !other.is_empty() {
                    let from = rng.random_range(0..other.len());
                    let end = (from + rng.random_range(1..256)).min(other.len());
                    let to = rng.random_range(0..=v.len());
                    v.splice(to..to, other[from..end].iter().copied());
                }
            }
        }
    }
    v
}

/// Mutates every seed input `per_seed` times; returns (inputs tried, accepted).
fn fuzz(
    what: &str,
    seeds: &[Vec<u8>],
    per_seed: usize,
    rng: &mut StdRng,
    decode: &dyn Fn(&[u8]) -> Result<(), String>,
) -> (usize, usize) {
    let (mut tried, mut ok) = (0, 0);
    for (k, s) in seeds.iter().enumerate() {
        let other = &seeds[(k + 1) % seeds.len()];
        for _ in 0..per_seed {
            let m = mutate(rng, s, other);
            tried += 1;
            ok += usize::from(check(what, &m, decode));
        }
    }
    (tried, ok)
}

/// An npz (baselines layout) whose `obs` entry holds `n` zero booleans, deflated.
fn bool_bomb(n: u64) -> Vec<u8> {
    use npyz::zip::{CompressionMethod, ZipWriter, write::FileOptions};
    use std::io::Write;
    let mut w = ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = FileOptions::default().compression_method(CompressionMethod::Deflated);
    for (key, descr, n) in [
        ("obs", "|b1", n),
        ("acs", "<f4", 1),
        ("rews", "<f4", 1),
        ("ep_rets", "<f4", 1),
    ] {
        w.start_file(format!("{key}.npy"), opts).unwrap();
        let dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': ({n},), }}");
        let pad = 64 - (10 + dict.len() + 1) % 64;
        let header = format!("{dict}{}\n", " ".repeat(pad));
        w.write_all(b"\x93NUMPY\x01\x00").unwrap();
        w.write_all(&(header.len() as u16).to_le_bytes()).unwrap();
        w.write_all(header.as_bytes()).unwrap();
        let zeros = vec![0u8; 1 << 20];
        let mut left = n * if descr == "|b1" { 1 } else { 4 };
        while left > 0 {
            let k = left.min(zeros.len() as u64) as usize;
            w.write_all(&zeros[..k]).unwrap();
            left -= k as u64;
        }
    }
    w.finish().unwrap().into_inner()
}

fn npz(bytes: &[u8]) -> Result<(), String> {
    sam::data::Demonstrations::from_reader(
        std::io::Cursor::new(bytes),
        "<mutated>",
        &sam::data::LoadOptions::default(),
    )
    .map(|_| ())
    .map_err(|e| e.to_string())
}

/// Files of a directory: `(name, bytes)`, by name.
type Files = Vec<(String, Vec<u8>)>;

fn files_in(dir: &Path) -> Files {
    let mut out: Files = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .filter(|e| e.path().is_file())
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    out.sort();
    out
}

/// The checkpoint of a tiny SAM run and of a tiny GAIL run on InvertedPendulum.
fn checkpoints() -> (Files, Files) {
    use sam::algos::{CpuAutodiff, GailConfig, SamConfig, train_gail, train_sam};
    let d = common::demos("InvertedPendulum-v5");
    let env = |_: usize| -> Result<Box<dyn sam::core::Env>, sam::algos::AlgoError> {
        Ok(Box::new(sam::envs::make("InvertedPendulum-v5").unwrap()))
    };
    let dev = Default::default();
    let sam_dir = common::fresh_dir("hostile-sam");
    let cfg = SamConfig {
        workers: 1,
        interactions: 4 * 6,
        train_steps: 2,
        eval_every: 3,
        eval_episodes: 1,
        ..SamConfig::default()
    };
    train_sam::<CpuAutodiff, _>(env, Some(&d), cfg, &sam_dir, &dev, &|_| {}).unwrap();
    let gail_dir = common::fresh_dir("hostile-gail");
    let cfg = GailConfig {
        workers: 1,
        rollout_steps: 64,
        g_steps: 1,
        interactions: 128,
        eval_episodes: 1,
        ..GailConfig::default()
    };
    train_gail::<CpuAutodiff, _>(env, Some(&d), cfg, &gail_dir, &dev, &|_| {}).unwrap();
    let last = |run: &Path| {
        let ck = run.join("checkpoints");
        let mut all: Vec<_> = std::fs::read_dir(&ck)
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .collect();
        all.sort();
        files_in(all.last().unwrap())
    };
    let out = (last(&sam_dir), last(&gail_dir));
    std::fs::remove_dir_all(sam_dir).ok();
    std::fs::remove_dir_all(gail_dir).ok();
    out
}

#[test]
fn mutated_files_give_errors_never_panics_or_unbounded_memory() {
    use sam::algos::fuzz;
    let mut rng = StdRng::seed_from_u64(17);
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut report = Vec::new();

    // Demonstrations: every fixture (the three layouts and the hostile ones) and a shipped file.
    let mut seeds: Vec<Vec<u8>> = files_in(&root.join("sam-data/tests/fixtures"))
        .into_iter()
        .filter(|(n, _)| n.ends_with(".npz"))
        .map(|(_, b)| b)
        .collect();
    seeds.push(std::fs::read(root.join("data/demos/Reacher-v5.npz")).unwrap());
    for s in &seeds {
        check("npz seed", s, &npz);
    }
    report.push((
        "npz demonstrations",
        fuzz("npz", &seeds, 150, &mut rng, &npz),
    ));
    // A bomb below the compression-ratio guard's size: 60 M boolean flags (57 MiB inflated,
    // ~60 KB on disk) would decode to 480 MB of f64; the file-size budget refuses it.
    let bomb = bool_bomb(60_000_000);
    assert!(bomb.len() < 200_000, "{} bytes", bomb.len());
    assert!(!check("bool bomb", &bomb, &|b| {
        let r = npz(b);
        assert!(r.as_ref().is_err_and(|m| m.contains("zip bomb")), "{r:?}");
        r
    }));

    // HDF5 demonstrations (Minari recorded by `minari`, D4RL and hostile files by h5py).
    let hdf5_dir = root.join("sam-data/tests/fixtures/hdf5");
    let mut hdf5_seeds: Vec<Vec<u8>> = files_in(&hdf5_dir)
        .into_iter()
        .filter(|(n, _)| n.ends_with(".hdf5"))
        .map(|(_, b)| b)
        .collect();
    hdf5_seeds
        .push(std::fs::read(hdf5_dir.join("minari/hopper-random-v0/data/main_data.hdf5")).unwrap());
    let hdf5 = |b: &[u8]| {
        sam::data::Demonstrations::from_hdf5_bytes(
            b.to_vec(),
            "<mutated>",
            &sam::data::LoadOptions::default(),
        )
        .map(|_| ())
        .map_err(|e| e.to_string())
    };
    report.push((
        "hdf5 demonstrations",
        fuzz("hdf5", &hdf5_seeds, 100, &mut rng, &hdf5),
    ));

    // Configs in TOML and JSON.
    let toml = "seed = 3\nworkers = 2\nnstep = 10\nactor_lr = 1e-4\nactor_hidden = [64, 64]\n\
                reward_source = \"discriminator\"\n[extra]\n"
        .as_bytes()
        .to_vec();
    let json = serde_json::to_vec(&sam::algos::SamConfig::default()).unwrap();
    let gail = serde_json::to_vec(&sam::algos::GailConfig::default()).unwrap();
    let config = |b: &[u8]| fuzz::config(b).map_err(|e| e.to_string());
    let config_seeds = [toml, json, gail];
    report.push((
        "configs",
        fuzz("config", &config_seeds, 300, &mut rng, &config),
    ));

    // Every kind of checkpoint file, each through its own decoder.
    let (sam_files, gail_files) = checkpoints();
    type Decoder = fn(&[u8]) -> Result<(), sam::algos::AlgoError>;
    let decoder = |name: &str| -> Option<Decoder> {
        Some(match name {
            "meta.json" => fuzz::checkpoint_meta,
            "learner-state.msgpack" => fuzz::sam_learner_state,
            n if n.starts_with('c') && n.ends_with("-state.msgpack") => fuzz::sam_collector_state,
            n if n.ends_with("-run.msgpack") => fuzz::run_state,
            n if n.starts_with('w') && n.ends_with("-state.msgpack") => fuzz::gail_state,
            "learner-actor.mpk" | "learner-actor_target.mpk" => fuzz::actor_record,
            _ => return None,
        })
    };
    // With SAM_FUZZ_CORPUS=DIR the valid inputs are also written as the seed corpus of the
    // `cargo fuzz` targets (tools/fuzz.sh): DIR/<target>/<name>, checkpoint files behind the
    // selector byte of their decoder in fuzz/fuzz_targets/checkpoint.rs.
    let corpus = std::env::var_os("SAM_FUZZ_CORPUS").map(std::path::PathBuf::from);
    let selector = |name: &str| -> Option<u8> {
        Some(match name {
            "meta.json" => 0,
            "learner-state.msgpack" => 1,
            n if n.starts_with('c') && n.ends_with("-state.msgpack") => 2,
            n if n.starts_with('w') && n.ends_with("-state.msgpack") => 3,
            n if n.ends_with("-run.msgpack") => 4,
            n if n.starts_with("learner-actor") && n.ends_with(".mpk") => 5,
            _ => return None,
        })
    };
    if let Some(dir) = &corpus {
        let write = |target: &str, name: &str, bytes: &[u8]| {
            let d = dir.join(target);
            std::fs::create_dir_all(&d).unwrap();
            std::fs::write(d.join(name), bytes).unwrap();
        };
        for (k, s) in seeds.iter().enumerate() {
            write("demos_npz", &format!("seed-{k}.npz"), s);
        }
        for (k, s) in hdf5_seeds.iter().enumerate() {
            write("demos_hdf5", &format!("seed-{k}.hdf5"), s);
        }
        for (k, s) in config_seeds.iter().enumerate() {
            write("config", &format!("seed-{k}"), s);
        }
        for (run, files) in [("sam", &sam_files), ("gail", &gail_files)] {
            for (name, bytes) in files {
                if let Some(sel) = selector(name) {
                    let mut b = vec![sel];
                    b.extend_from_slice(bytes);
                    write("checkpoint", &format!("{run}-{name}"), &b);
                }
            }
        }
    }
    let mut kinds = 0;
    for (name, bytes) in sam_files.iter().chain(&gail_files) {
        let Some(f) = decoder(name) else { continue };
        kinds += 1;
        let decode = move |b: &[u8]| f(b).map_err(|e| e.to_string());
        assert!(
            check(name, bytes, &decode),
            "{name}: the valid file must load"
        );
        let seeds = [bytes.clone()];
        report.push((
            "checkpoint file",
            fuzz(name, &seeds, 150, &mut rng, &decode),
        ));
    }
    assert!(kinds >= 6, "only {kinds} kinds of checkpoint file found");
    // Inputs the cargo-fuzz runs found crashing, kept as regressions: `<target>-<what>.bin`
    // (checkpoint inputs start with their decoder's selector byte).
    let decoders: [Decoder; 6] = [
        fuzz::checkpoint_meta,
        fuzz::sam_learner_state,
        fuzz::sam_collector_state,
        fuzz::gail_state,
        fuzz::run_state,
        fuzz::actor_record,
    ];
    for (name, bytes) in files_in(&root.join("tests/fixtures/fuzz")) {
        let (&sel, file) = bytes.split_first().unwrap();
        let f = decoders[usize::from(sel) % decoders.len()];
        assert!(
            !check(&name, file, &|b| f(b).map_err(|e| e.to_string())),
            "{name} must be refused"
        );
    }
    // A record of another network (the critic) where the actor is expected: refused, no panic.
    let critic = &sam_files
        .iter()
        .find(|f| f.0 == "learner-critic.mpk")
        .unwrap()
        .1;
    let as_actor = |b: &[u8]| fuzz::actor_record(b).map_err(|e| e.to_string());
    assert!(!check("critic as actor", critic, &as_actor));
    let tried: usize = report.iter().map(|r| r.1.0).sum();
    eprintln!(
        "{tried} mutated inputs, largest allocation peak {} KiB: {report:?}",
        WORST.load(Ordering::Relaxed) >> 10
    );
    assert!(tried >= 3_000);
}
