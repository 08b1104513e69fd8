//! Demonstration files written by numpy (tools/gen_demo_fixtures.py), round trips, selection,
//! statistics, validation and recording.

use sam_core::{TimeLimit, testing::PointEnv};
use sam_data::{DemoError, Demonstrations, Layout, LoadOptions, record};
use std::io::Cursor;
use std::path::PathBuf;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn obs(i: usize, t: usize) -> [f32; 3] {
    [i as f32, t as f32, 0.5 + i as f32]
}

fn act(i: usize, t: usize) -> [f32; 2] {
    [(i as f64 + t as f64 / 10.0) as f32, -(t as f32)]
}

fn rew(i: usize, t: usize) -> f64 {
    i as f64 + t as f64 / 100.0
}

#[test]
fn sam_layout_written_by_numpy_loads_exactly() {
    for name in ["sam_layout.npz", "sam_layout_compressed.npz"] {
        let d = Demonstrations::load(fixture(name)).unwrap();
        assert_eq!((d.len(), d.obs_dim, d.act_dim), (3, 3, 2));
        assert_eq!(d.transitions(), 12);
        for (i, (traj, len)) in d.trajectories.iter().zip([5, 3, 4]).enumerate() {
            assert_eq!(traj.len(), len);
            assert_eq!(traj.episode_length, len);
            for t in 0..len {
                assert_eq!(&traj.obs[t * 3..t * 3 + 3], &obs(i, t));
                assert_eq!(&traj.next_obs[t * 3..t * 3 + 3], &obs(i, t + 1));
                assert_eq!(&traj.actions[t * 2..t * 2 + 2], &act(i, t));
                assert_eq!(traj.rewards[t], rew(i, t));
            }
            let last = len - 1;
            // Trajectory 1 has no done flag: it was cut, not terminated.
            assert_eq!(traj.terminated[last], i != 1, "{name} traj {i}");
            assert_eq!(traj.truncated[last], i == 1, "{name} traj {i}");
            assert!(traj.terminated[..last].iter().all(|&x| !x));
            let want: f64 = (0..len).map(|t| rew(i, t)).sum();
            assert!((traj.episode_return - want).abs() < 1e-12);
        }
    }
}

#[test]
fn a_done_on_the_step_limit_is_a_truncation() {
    let opts = LoadOptions {
        max_episode_steps: Some(5),
        ..LoadOptions::default()
    };
    let d = Demonstrations::load_with(fixture("sam_layout.npz"), &opts).unwrap();
    assert!(d.trajectories[0].truncated[4] && !d.trajectories[0].terminated[4]);
    assert!(
        d.trajectories[2].terminated[3],
        "a done before the limit stays a termination"
    );
}

#[test]
fn baselines_layouts_load() {
    let d = Demonstrations::load(fixture("baselines_layout.npz")).unwrap();
    assert_eq!(
        (d.len(), d.transitions(), d.obs_dim, d.act_dim),
        (2, 8, 3, 2)
    );
    let t1 = &d.trajectories[1];
    assert_eq!(&t1.obs[6..9], &obs(1, 2));
    assert_eq!(
        &t1.next_obs[6..9],
        &obs(1, 3),
        "next_obs is the following observation"
    );
    assert_eq!(
        &t1.next_obs[9..12],
        &obs(1, 3),
        "the last repeats its own observation"
    );
    assert!(t1.truncated[3] && !t1.terminated[3]);
    assert!(
        (t1.episode_return - (0..4).map(|t| rew(1, t) as f32 as f64).sum::<f64>()).abs() < 1e-5
    );

    let d = Demonstrations::load(fixture("baselines_flat_starts.npz")).unwrap();
    assert_eq!(
        d.trajectories.iter().map(|t| t.len()).collect::<Vec<_>>(),
        vec![4, 3]
    );
    assert_eq!(&d.trajectories[1].actions[..2], &act(1, 0));
}

#[test]
fn explicit_layout_is_honoured() {
    let opts = LoadOptions {
        layout: Some(Layout::Baselines),
        ..LoadOptions::default()
    };
    let err = Demonstrations::load_with(fixture("sam_layout.npz"), &opts).unwrap_err();
    assert!(
        matches!(err, DemoError::MissingKey { key: "obs", .. }),
        "{err}"
    );
}

#[test]
fn native_round_trip_is_lossless() {
    let d = Demonstrations::load(fixture("sam_layout.npz")).unwrap();
    let dir = std::env::temp_dir().join(format!("sam-demos-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("round.npz");
    d.save(&path).unwrap();
    let back = Demonstrations::load(&path).unwrap();
    assert_eq!(back, d);
    // Subsampled trajectories are not contiguous: next_obs is stored in full.
    let sub = d.subsample(2, 1).unwrap();
    sub.save(&path).unwrap();
    assert_eq!(Demonstrations::load(&path).unwrap(), sub);
    // Recorded demonstrations keep env id and spaces through the file.
    let mut env = TimeLimit::new(PointEnv::new(), 10);
    let mut brake = |o: &[f32]| vec![(-o[0] - o[1]).clamp(-1.0, 1.0)];
    let rec = record(&mut env, &mut brake, 2, 3).unwrap();
    rec.save(&path).unwrap();
    let back = Demonstrations::load(&path).unwrap();
    assert_eq!(back, rec);
    assert_eq!(back.env_id.as_deref(), Some("Point-v0"));
    assert!(back.action_space.is_some() && back.observation_space.is_some());
    assert!(
        std::fs::read_dir(&dir).unwrap().count() == 1,
        "no temporary file left behind"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn recording_is_deterministic_given_the_seed() {
    let run = |seed| {
        let mut env = TimeLimit::new(PointEnv::new(), 15);
        let mut brake = |o: &[f32]| vec![(-o[0] - o[1]).clamp(-1.0, 1.0)];
        record(&mut env, &mut brake, 3, seed).unwrap()
    };
    assert_eq!(run(1), run(1));
    assert_ne!(run(1), run(2));
    let d = run(1);
    assert!(
        d.trajectories
            .iter()
            .all(|t| t.truncated[14] && t.len() == 15)
    );
}

#[test]
fn selection_and_statistics() {
    let d = Demonstrations::load(fixture("sam_layout.npz")).unwrap();
    let s = d.stats().unwrap();
    let rets: Vec<f64> = [5usize, 3, 4]
        .iter()
        .enumerate()
        .map(|(i, &n)| (0..n).map(|t| rew(i, t)).sum())
        .collect();
    let mean = rets.iter().sum::<f64>() / 3.0;
    let std = (rets.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / 3.0).sqrt();
    assert_eq!(
        (s.trajectories, s.transitions, s.length_min, s.length_max),
        (3, 12, 3, 5)
    );
    assert!((s.return_mean - mean).abs() < 1e-12 && (s.return_std - std).abs() < 1e-12);
    assert_eq!(s.return_min, rets[0]);
    assert_eq!(s.return_max, rets[2]);
    let text = s.to_string();
    for key in [
        "trajectories: 3",
        "transitions: 12",
        "return_mean: ",
        "return_std: ",
        "return_min: ",
        "return_max: ",
    ] {
        assert!(text.lines().any(|l| l.starts_with(key)), "{text}");
    }

    assert_eq!(
        d.first(2).unwrap().trajectories,
        d.trajectories[..2].to_vec()
    );
    assert!(d.first(4).is_err() && d.first(0).is_err());
    let r = d.random(2, 5).unwrap();
    assert_eq!(r, d.random(2, 5).unwrap());
    assert_eq!(r.len(), 2);

    let sub = d.subsample(2, 9).unwrap();
    for (full, part) in d.trajectories.iter().zip(&sub.trajectories) {
        assert_eq!(
            part.len(),
            full.len().div_ceil(2).min(full.len())
                - usize::from(part.obs[1] as usize % 2 == 1 && full.len() % 2 == 1)
        );
        // Kept rows are every 2nd step from the offset; returns describe the full episode.
        let offset = part.obs[1] as usize;
        assert!(offset < 2);
        for (j, t) in (offset..full.len()).step_by(2).enumerate() {
            assert_eq!(part.obs[j * 3 + 1], t as f32);
        }
        assert_eq!(part.episode_return, full.episode_return);
    }
    assert!(d.subsample(0, 0).is_err());

    let (train, val) = d.split(0.34, 1).unwrap();
    assert_eq!((train.len(), val.len()), (2, 1));
    let mut all: Vec<_> = train
        .trajectories
        .iter()
        .chain(&val.trajectories)
        .map(|t| t.obs[0])
        .collect();
    all.sort_by(f32::total_cmp);
    assert_eq!(all, vec![0.0, 1.0, 2.0]);
    assert!(d.split(1.0, 0).is_err());
}

#[test]
fn mismatched_env_is_an_error() {
    let d = Demonstrations::load(fixture("sam_layout.npz")).unwrap();
    let env = PointEnv::new();
    let err = d.check_env(&env).unwrap_err();
    assert!(
        matches!(
            err,
            DemoError::EnvMismatch {
                what: "observation",
                expected: 2,
                got: 3,
                ..
            }
        ),
        "{err}"
    );
}

fn load_err(name: &str) -> DemoError {
    Demonstrations::load(fixture(name)).unwrap_err()
}

#[test]
fn broken_files_give_clear_errors() {
    let e = load_err("sam_object_arrays.npz");
    assert!(matches!(e, DemoError::Pickled { .. }), "{e}");
    assert!(e.to_string().contains("tools/convert_object_npz.py"), "{e}");
    let e = load_err("missing_key.npz");
    assert!(
        matches!(
            e,
            DemoError::MissingKey {
                key: "env_rews",
                ..
            }
        ),
        "{e}"
    );
    let e = load_err("nan_reward.npz");
    assert!(matches!(e, DemoError::NonFinite { .. }), "{e}");
    assert!(e.to_string().contains("env_rews"), "{e}");
    let e = load_err("ragged.npz");
    assert!(matches!(e, DemoError::Shape { .. }), "{e}");
    let e = load_err("bad_lengths.npz");
    assert!(matches!(e, DemoError::Inconsistent { .. }), "{e}");
    let e = load_err("does_not_exist.npz");
    assert!(matches!(e, DemoError::Io { .. }), "{e}");
}

#[test]
fn empty_truncated_and_corrupt_bytes_are_errors() {
    let good = std::fs::read(fixture("sam_layout.npz")).unwrap();
    let opts = LoadOptions::default();
    let load = |bytes: Vec<u8>| Demonstrations::from_reader(Cursor::new(bytes), "test", &opts);
    assert!(matches!(load(Vec::new()), Err(DemoError::NotNpz { .. })));
    for cut in [10, good.len() / 2, good.len() - 30] {
        let r = load(good[..cut].to_vec());
        assert!(r.is_err(), "a file cut at {cut} bytes must not load");
    }
    // Flip bytes inside the stored data: the zip CRC or the npy header catches it.
    let mut bad = good.clone();
    for b in &mut bad[200..260] {
        *b ^= 0x5a;
    }
    assert!(load(bad).is_err());
    assert!(matches!(
        load(b"not a zip at all".to_vec()),
        Err(DemoError::NotNpz { .. })
    ));
}

#[test]
fn absurd_header_sizes_are_refused_before_allocating() {
    // A well-formed archive whose ep_lens header claims 10^15 rows (8 PB) of 24 stored bytes.
    let err = Demonstrations::load(fixture("absurd_header.npz")).unwrap_err();
    assert!(
        matches!(
            err,
            DemoError::TooLarge {
                limit_what: "the archive entry",
                ..
            }
        ),
        "{err}"
    );
    // A header byte flipped in a stored entry is caught by the CRC.
    let mut bytes = std::fs::read(fixture("sam_layout.npz")).unwrap();
    let needle = b"'shape': (3,)";
    let pos = bytes
        .windows(needle.len())
        .position(|w| w == needle)
        .unwrap();
    bytes[pos + 10] = b'9';
    let err = Demonstrations::from_reader(Cursor::new(bytes), "test", &LoadOptions::default())
        .unwrap_err();
    assert!(matches!(err, DemoError::NotNpz { .. }), "{err}");
    let opts = LoadOptions {
        max_array_bytes: 16,
        ..LoadOptions::default()
    };
    let err = Demonstrations::load_with(fixture("sam_layout.npz"), &opts).unwrap_err();
    assert!(matches!(err, DemoError::TooLarge { .. }), "{err}");
}

/// A baselines-layout npz whose `obs` entry honestly declares `elements` f32 zeros
/// (`4 * elements` bytes that deflate to a few hundred kilobytes); `acs`, `rews` and `ep_rets`
/// hold one zero each.
fn zip_bomb(elements: u64) -> Vec<u8> {
    use npyz::zip::{CompressionMethod, ZipWriter, write::FileOptions};
    use std::io::Write;
    let mut w = ZipWriter::new(Cursor::new(Vec::new()));
    let opts = FileOptions::default()
        .compression_method(CompressionMethod::Deflated)
        .large_file(true);
    for (key, n) in [("obs", elements), ("acs", 1), ("rews", 1), ("ep_rets", 1)] {
        w.start_file(format!("{key}.npy"), opts).unwrap();
        let dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({n},), }}");
        let pad = 64 - (10 + dict.len() + 1) % 64;
        let header = format!("{dict}{}\n", " ".repeat(pad));
        w.write_all(b"\x93NUMPY\x01\x00").unwrap();
        w.write_all(&(header.len() as u16).to_le_bytes()).unwrap();
        w.write_all(header.as_bytes()).unwrap();
        let zeros = vec![0u8; 1 << 20];
        let mut left = 4 * n;
        while left > 0 {
            let k = left.min(zeros.len() as u64) as usize;
            w.write_all(&zeros[..k]).unwrap();
            left -= k as u64;
        }
    }
    w.finish().unwrap().into_inner()
}

#[test]
fn a_zip_bomb_is_refused_before_it_inflates() {
    // 400 MB of zeros in ~400 KB: refused by the compression-ratio guard, without inflating.
    let bytes = zip_bomb(100_000_000);
    assert!(bytes.len() < 2 << 20, "{} bytes", bytes.len());
    let err =
        Demonstrations::from_reader(Cursor::new(bytes.clone()), "bomb", &LoadOptions::default())
            .unwrap_err()
            .to_string();
    assert!(err.contains("zip bomb") && err.contains("`obs`"), "{err}");
    // With a limit below the declared size, the limit refuses it first, naming the option.
    let opts = LoadOptions {
        max_array_bytes: 64 << 20,
        ..LoadOptions::default()
    };
    let err = Demonstrations::from_reader(Cursor::new(bytes), "bomb", &opts).unwrap_err();
    assert!(
        matches!(
            err,
            DemoError::TooLarge {
                limit_what: "LoadOptions::max_array_bytes",
                ..
            }
        ),
        "{err}"
    );
    // Small highly compressible entries (flags of zeros) are not bombs: this file is read and
    // refused for its shapes only.
    let err = Demonstrations::from_reader(
        Cursor::new(zip_bomb(1_000_000)),
        "zeros",
        &LoadOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(!err.contains("zip bomb"), "{err}");
}

#[test]
fn recording_an_env_that_never_ends_stops_with_an_error() {
    // PointEnv alone has no step limit, and a braking actor keeps it from ever leaving.
    let mut env = PointEnv::new();
    let mut brake = |obs: &[f32]| vec![(-obs[0] - obs[1]).clamp(-1.0, 1.0)];
    let err = record(&mut env, &mut brake, 1, 0).unwrap_err().to_string();
    assert!(err.contains("TimeLimit"), "{err}");
    assert!(
        err.contains(&sam_data::MAX_UNLIMITED_EPISODE.to_string()),
        "{err}"
    );
}
