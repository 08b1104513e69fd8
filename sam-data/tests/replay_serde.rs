//! Replay memories survive a checkpoint round trip exactly, partly filled or wrapped around.

use rand::{SeedableRng, rngs::StdRng};
use sam_data::{NStep, PrioritizedReplay, ReplayBuffer, Transition};

fn fill(buf: &mut PrioritizedReplay, n: usize) {
    for t in 0..n {
        let o = [t as f32, -(t as f32)];
        let no = [t as f32 + 1.0, 0.5];
        buf.push(Transition {
            obs: &o,
            action: &[t as f32 * 0.1],
            reward: t as f32,
            next_obs: &no,
            terminated: t % 7 == 6,
            truncated: t % 11 == 10,
        })
        .unwrap();
    }
}

#[test]
fn round_trips_are_exact_and_compact() {
    for n in [0usize, 5, 37, 64, 90] {
        let mut buf = PrioritizedReplay::new(64, 2, 1, 0.3).unwrap();
        fill(&mut buf, n);
        // MessagePack, as checkpoints (JSON cannot hold the sum tree's infinities).
        let bytes = rmp_serde::to_vec(&buf).unwrap();
        let back: PrioritizedReplay = rmp_serde::from_slice(&bytes).unwrap();
        back.validate().unwrap();
        assert_eq!(back.buffer().len(), buf.buffer().len());
        if n == 0 {
            continue;
        }
        // Identical samples, n-step targets and importance weights from the same generator.
        let (mut r1, mut r2) = (StdRng::seed_from_u64(1), StdRng::seed_from_u64(1));
        let a = buf
            .sample(16, 1.0, Some(NStep::new(5, 0.9).unwrap()), &mut r1)
            .unwrap();
        let b = back
            .sample(16, 1.0, Some(NStep::new(5, 0.9).unwrap()), &mut r2)
            .unwrap();
        assert_eq!(a.indices, b.indices);
        assert_eq!(a.obs, b.obs);
        assert_eq!(a.weights, b.weights);
        assert_eq!(a.nstep.unwrap().returns, b.nstep.unwrap().returns);
        // Pushing more after the round trip continues identically.
        let (mut x, mut y) = (buf.clone(), back.clone());
        fill(&mut x, 10);
        fill(&mut y, 10);
        assert_eq!(
            rmp_serde::to_vec(&x).unwrap(),
            rmp_serde::to_vec(&y).unwrap()
        );
    }
    // Only the filled rows are stored.
    let mut small = PrioritizedReplay::new(100_000, 2, 1, 0.3).unwrap();
    fill(&mut small, 3);
    let json = serde_json::to_string(small.buffer()).unwrap();
    assert!(json.len() < 2_000, "{} bytes", json.len());
    // A damaged buffer is refused.
    let bad = json.replace("\"len\":3", "\"len\":4");
    assert!(serde_json::from_str::<ReplayBuffer>(&bad).is_err());
}

/// Across the tree's growth (1 024 leaves, doubled as rows arrive) and the ring's wrap, a
/// round trip rebuilds the same tree: identical samples and weights, and identical bytes after
/// pushing more into both.
#[test]
fn round_trips_across_tree_growth_are_exact() {
    for n in [1023usize, 1024, 1025, 2049, 6000] {
        let mut buf = PrioritizedReplay::new(5000, 2, 1, 0.6).unwrap();
        fill(&mut buf, n);
        let mut rng = StdRng::seed_from_u64(n as u64);
        // Uneven priorities, so that the sums are not trivially exact.
        for _ in 0..20 {
            let b = buf.sample(64, 0.4, None, &mut rng).unwrap();
            let p: Vec<f64> = b
                .indices
                .iter()
                .map(|&i| 0.1 + (i % 13) as f64 / 7.0)
                .collect();
            buf.update_priorities(&b.indices, &p).unwrap();
        }
        let back: PrioritizedReplay =
            rmp_serde::from_slice(&rmp_serde::to_vec(&buf).unwrap()).unwrap();
        back.validate().unwrap();
        let (mut r1, mut r2) = (StdRng::seed_from_u64(9), StdRng::seed_from_u64(9));
        for _ in 0..50 {
            let a = buf.sample(32, 1.0, None, &mut r1).unwrap();
            let b = back.sample(32, 1.0, None, &mut r2).unwrap();
            assert_eq!(a.indices, b.indices, "n = {n}");
            assert_eq!(a.weights, b.weights, "n = {n}");
        }
        let (mut x, mut y) = (buf.clone(), back);
        fill(&mut x, 1500);
        fill(&mut y, 1500);
        assert_eq!(
            rmp_serde::to_vec(&x).unwrap(),
            rmp_serde::to_vec(&y).unwrap(),
            "n = {n}"
        );
    }
}

/// Storage follows the rows stored, not the capacity: a buffer of a billion rows holding three
/// is a few hundred bytes in a checkpoint, and one read back from a file claiming such a
/// capacity allocates only what the file holds.
#[test]
fn memory_follows_the_rows_stored() {
    let mut huge = PrioritizedReplay::new(1_000_000_000, 2, 1, 0.6).unwrap();
    fill(&mut huge, 3);
    let bytes = rmp_serde::to_vec(&huge).unwrap();
    assert!(bytes.len() < 400, "{} bytes", bytes.len());
    let back: PrioritizedReplay = rmp_serde::from_slice(&bytes).unwrap();
    back.validate().unwrap();
    assert_eq!(back.len(), 3);
    assert_eq!(back.buffer().capacity(), 1_000_000_000);
}
