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
