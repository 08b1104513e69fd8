//! HDF5 demonstrations (feature `hdf5`): a Minari dataset recorded by the `minari` package's
//! own `DataCollector` on Gymnasium's Hopper-v5, D4RL-style files written by h5py, and hostile
//! files (tools/gen_hdf5_fixtures.py writes them all, and `expected.json` with what h5py reads).
#![cfg(feature = "hdf5")]

use sam_data::{DemoError, Demonstrations, Layout, LoadOptions};
use serde_json::Value;
use std::path::PathBuf;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/hdf5")
        .join(name)
}

fn minari_dir() -> PathBuf {
    fixture("minari/hopper-random-v0")
}

fn expected() -> Value {
    let text = std::fs::read_to_string(fixture("expected.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn floats(v: &Value) -> Vec<f32> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect()
}

fn load_err(name: &str) -> String {
    match Demonstrations::load(fixture(name)) {
        Ok(d) => panic!("{name} loaded ({} trajectories)", d.len()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_minari_dataset_loads_with_the_episodes_minari_recorded() {
    let want = expected();
    let eps = want["episodes"].as_array().unwrap();
    // The dataset directory, its data/ directory and the HDF5 file itself name the same data.
    let by_dir = Demonstrations::load(minari_dir()).unwrap();
    let by_data = Demonstrations::load(minari_dir().join("data")).unwrap();
    let by_file = Demonstrations::load(minari_dir().join("data/main_data.hdf5")).unwrap();
    assert_eq!(by_dir, by_data);
    assert_eq!(by_dir, by_file);
    let d = by_dir;
    assert_eq!(d.env_id.as_deref(), Some("Hopper-v5"));
    assert_eq!((d.obs_dim, d.act_dim, d.len()), (11, 3, eps.len()));
    let act = d.action_space.as_ref().unwrap();
    assert_eq!(act.low(), &[-1.0; 3]);
    assert_eq!(act.high(), &[1.0; 3]);
    let obs = d.observation_space.as_ref().unwrap();
    assert!(obs.low().iter().all(|x| *x == f32::NEG_INFINITY));
    for (t, e) in d.trajectories.iter().zip(eps) {
        let n = e["length"].as_u64().unwrap() as usize;
        assert_eq!((t.len(), t.episode_length), (n, n));
        // numpy sums pairwise, sam in order: equal to rounding.
        let want = e["return"].as_f64().unwrap();
        assert!(
            (t.episode_return - want).abs() < 1e-12 * want.abs(),
            "{want}"
        );
        assert_eq!(t.obs[..11], floats(&e["first_obs"])[..]);
        assert_eq!(t.next_obs[(n - 1) * 11..], floats(&e["last_next_obs"])[..]);
        assert_eq!(t.actions[..3], floats(&e["first_action"])[..]);
        // next_obs[t] is obs[t + 1] inside the episode.
        assert_eq!(t.next_obs[..(n - 1) * 11], t.obs[11..]);
        assert_eq!(t.terminated[n - 1], e["terminated"].as_bool().unwrap());
        assert_eq!(t.truncated[n - 1], e["truncated"].as_bool().unwrap());
        assert!(t.terminated[..n - 1].iter().all(|&x| !x));
    }
    let stats = d.stats().unwrap();
    assert_eq!(stats.transitions, 122);
    assert_eq!((stats.length_min, stats.length_max), (23, 73));
}

#[test]
fn a_d4rl_file_holds_the_same_transitions_as_the_minari_dataset() {
    let m = Demonstrations::load(minari_dir()).unwrap();
    let d = Demonstrations::load(fixture("d4rl_hopper_random.hdf5")).unwrap();
    assert_eq!(d.env_id, None);
    assert_eq!((d.obs_dim, d.act_dim, d.len()), (11, 3, 3));
    for (a, b) in m.trajectories.iter().zip(&d.trajectories) {
        assert_eq!(a.obs, b.obs);
        assert_eq!(a.next_obs, b.next_obs);
        assert_eq!(a.actions, b.actions);
        assert_eq!((&a.terminated, &a.truncated), (&b.terminated, &b.truncated));
        // The D4RL file stores rewards as float32.
        for (x, y) in a.rewards.iter().zip(&b.rewards) {
            assert_eq!(*x as f32, *y as f32);
        }
    }
    // Asking for the layout explicitly gives the same; asking for an npz layout is refused.
    let opts = LoadOptions {
        layout: Some(Layout::D4rl),
        ..LoadOptions::default()
    };
    let explicit = Demonstrations::load_with(fixture("d4rl_hopper_random.hdf5"), &opts).unwrap();
    assert_eq!(explicit, d);
    let opts = LoadOptions {
        layout: Some(Layout::Sam),
        ..LoadOptions::default()
    };
    let err = Demonstrations::load_with(fixture("d4rl_hopper_random.hdf5"), &opts)
        .unwrap_err()
        .to_string();
    assert!(err.contains("not the Sam layout"), "{err}");
}

#[test]
fn a_d4rl_file_without_next_observations_repeats_the_last_one() {
    let full = Demonstrations::load(fixture("d4rl_hopper_random.hdf5")).unwrap();
    let d = Demonstrations::load(fixture("d4rl_no_next.hdf5")).unwrap();
    for (a, b) in full.trajectories.iter().zip(&d.trajectories) {
        let n = a.len();
        assert_eq!(a.obs, b.obs);
        assert_eq!(a.next_obs[..(n - 1) * 11], b.next_obs[..(n - 1) * 11]);
        assert_eq!(b.next_obs[(n - 1) * 11..], b.obs[(n - 1) * 11..]);
        // float32 flags read as flags.
        assert_eq!((&a.terminated, &a.truncated), (&b.terminated, &b.truncated));
    }
    // A step limit in the options ends episodes the file does not mark.
    let opts = LoadOptions {
        max_episode_steps: Some(10),
        ..LoadOptions::default()
    };
    let cut = Demonstrations::load_with(fixture("d4rl_no_next.hdf5"), &opts).unwrap();
    assert!(cut.trajectories.iter().all(|t| t.len() <= 10));
    assert_eq!(cut.transitions(), 122);
}

#[test]
fn hostile_files_are_refused_with_what_is_wrong() {
    let e = load_err("minari_dict_obs.hdf5");
    assert!(
        e.contains("episode_1/observations") && e.contains("dict"),
        "{e}"
    );
    let e = load_err("minari_missing_rewards.hdf5");
    assert!(
        e.contains("`rewards`") && e.contains("Minari") && e.contains("observations"),
        "{e}"
    );
    let e = load_err("minari_ragged.hdf5");
    assert!(
        e.contains("episode_0") && e.contains("one observation more"),
        "{e}"
    );
    let e = load_err("minari_nan.hdf5");
    assert!(
        e.contains("episode_1/observations") && e.contains("NaN"),
        "{e}"
    );
    let e = load_err("minari_bad_sum.hdf5");
    assert!(e.contains("episode_2") && e.contains("rewards_sum"), "{e}");
    // Declared sizes are checked before anything is read.
    let e = load_err("huge_declared.hdf5");
    assert!(e.contains("max_array_bytes"), "{e}");
    let e = load_err("budget_bomb.hdf5");
    assert!(e.contains("likely decompression bomb"), "{e}");
    // An npz file is still read as npz, and an npz layout asked of HDF5 is refused above.
    assert_eq!(
        Demonstrations::load(fixture("../sam_layout.npz"))
            .unwrap()
            .len(),
        3
    );
    let dir = std::env::temp_dir().join(format!("sam-hdf5-empty-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let e = Demonstrations::load(&dir).unwrap_err().to_string();
    assert!(e.contains("data/main_data.hdf5"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_corrupted_minari_file_gives_an_error_never_a_panic() {
    let bytes = std::fs::read(minari_dir().join("data/main_data.hdf5")).unwrap();
    let dir = std::env::temp_dir().join(format!("sam-hdf5-corrupt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("main_data.hdf5");
    let mut refused = 0;
    // Truncations at 40 points and 200 seeded byte changes: each loads or is refused with a
    // message (a panic fails the test).
    let mut state = 0x9e37_79b9_7f4a_7c15_u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for i in 0..240 {
        let mut b = bytes.clone();
        if i < 40 {
            b.truncate(bytes.len() * i / 40);
        } else {
            for _ in 0..1 + next() % 8 {
                let at = (next() % b.len() as u64) as usize;
                b[at] = next() as u8;
            }
        }
        std::fs::write(&path, &b).unwrap();
        match Demonstrations::load(&path) {
            Ok(d) => assert!(d.transitions() > 0),
            Err(e) => {
                assert!(!e.to_string().is_empty());
                refused += 1;
            }
        }
    }
    // Every truncation is refused, with what the HDF5 reader said.
    assert!(refused >= 40, "{refused}");
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let e = Demonstrations::load(&path).unwrap_err();
    assert!(matches!(e, DemoError::Hdf5 { .. }), "{e:?}");
    assert!(e.to_string().contains("main_data.hdf5"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_minari_dataset_written_from_our_npz_loads_to_the_same_trajectories() {
    // tools/npz_to_minari.py data/demos/InvertedPendulum-v5.npz ... --episodes 2: the `minari`
    // package wrote it from the shipped expert demonstrations.
    let shipped =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/demos/InvertedPendulum-v5.npz");
    let npz = Demonstrations::load(shipped).unwrap().first(2).unwrap();
    let m = Demonstrations::load(fixture("minari/sam/invertedpendulum/expert-v0")).unwrap();
    assert_eq!(m.env_id, npz.env_id);
    assert_eq!((m.obs_dim, m.act_dim), (npz.obs_dim, npz.act_dim));
    assert_eq!(m.trajectories, npz.trajectories);
}
