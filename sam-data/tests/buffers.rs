//! Replay, n-step, prioritised replay and GAE against hand-computed and independently computed values.

use rand::{Rng, SeedableRng, rngs::StdRng};
use sam_data::{
    DataError, NStep, PrioritizedReplay, ReplayBuffer, RolloutBuffer, RolloutStep, Transition,
};

fn push(buf: &mut ReplayBuffer, id: f32, reward: f32, terminated: bool, truncated: bool) {
    buf.push(Transition {
        obs: &[id],
        action: &[-id],
        reward,
        next_obs: &[id + 0.5],
        terminated,
        truncated,
    })
    .unwrap();
}

fn nstep(buf: &ReplayBuffer, i: usize, n: usize, gamma: f32) -> (f32, f32, f32, usize) {
    let b = buf
        .gather(&[i], Some(NStep::new(n, gamma).unwrap()))
        .unwrap();
    let ns = b.nstep.unwrap();
    (ns.returns[0], ns.discounts[0], ns.next_obs[0], ns.steps[0])
}

#[test]
fn nstep_stops_at_termination_and_at_the_newest_transition() {
    let mut buf = ReplayBuffer::new(10, 1, 1).unwrap();
    for (t, r) in [1.0, 2.0, 3.0, 4.0, 5.0].into_iter().enumerate() {
        push(&mut buf, t as f32, r, t == 2, false);
    }
    // 1 + 0.5*2 + 0.25*3, ends at the terminal step 2: no bootstrap.
    assert_eq!(nstep(&buf, 0, 3, 0.5), (2.75, 0.0, 2.5, 3));
    assert_eq!(nstep(&buf, 1, 3, 0.5), (3.5, 0.0, 2.5, 2));
    // Still-open episode: 4 + 0.5*5, shortened at the newest transition, bootstraps with 0.25.
    assert_eq!(nstep(&buf, 3, 3, 0.5), (6.5, 0.25, 4.5, 2));
    // n = 1 is the ordinary one-step target.
    assert_eq!(nstep(&buf, 3, 1, 0.5), (4.0, 0.5, 3.5, 1));
}

#[test]
fn truncation_bootstraps_termination_does_not() {
    let mut buf = ReplayBuffer::new(10, 1, 1).unwrap();
    for (t, r) in [1.0, 2.0, 3.0, 4.0].into_iter().enumerate() {
        push(&mut buf, t as f32, r, false, t == 2);
    }
    assert_eq!(nstep(&buf, 0, 5, 0.5), (2.75, 0.125, 2.5, 3));
    assert_eq!(nstep(&buf, 1, 5, 0.5), (3.5, 0.25, 2.5, 2));
    // The window does not run into the next episode.
    assert_eq!(nstep(&buf, 2, 5, 0.5), (3.0, 0.5, 2.5, 1));
}

#[test]
fn nstep_windows_follow_the_ring_across_wrap_around() {
    let mut buf = ReplayBuffer::new(4, 1, 1).unwrap();
    for t in 0..6 {
        push(&mut buf, t as f32, (t + 1) as f32, false, false);
    }
    // Slots now hold rewards [5, 6, 3, 4]; the newest is slot 1.
    assert_eq!(buf.len(), 4);
    assert_eq!(buf.newest(), Some(1));
    assert_eq!(nstep(&buf, 2, 3, 0.5), (3.0 + 2.0 + 1.25, 0.125, 4.5, 3));
    assert_eq!(nstep(&buf, 3, 5, 0.5), (4.0 + 2.5 + 1.5, 0.125, 5.5, 3));
    assert_eq!(nstep(&buf, 1, 5, 0.5), (6.0, 0.5, 5.5, 1));
}

/// Independent n-step computation over the chronological history.
fn naive_nstep(
    hist: &[(f32, bool, bool)],
    start: usize,
    n: usize,
    gamma: f32,
) -> (f32, f32, usize) {
    let (mut ret, mut k) = (0.0f32, 0);
    for (j, &(r, term, trunc)) in hist.iter().enumerate().skip(start).take(n) {
        ret += gamma.powi((j - start) as i32) * r;
        k += 1;
        if term || trunc {
            break;
        }
    }
    let last = hist[start + k - 1];
    (ret, if last.1 { 0.0 } else { gamma.powi(k as i32) }, k)
}

#[test]
fn nstep_matches_an_independent_computation_on_random_histories() {
    let mut rng = StdRng::seed_from_u64(3);
    let cap = 37;
    let mut buf = ReplayBuffer::new(cap, 1, 1).unwrap();
    let mut hist = Vec::new();
    for t in 0..150 {
        let r: f32 = rng.random_range(-1.0..1.0);
        let term = rng.random_bool(0.05);
        let trunc = !term && rng.random_bool(0.05);
        push(&mut buf, t as f32, r, term, trunc);
        hist.push((r, term, trunc));
    }
    // The ring holds hist[150 - cap..]; chronological step t lives in slot t % cap.
    for t in 150 - cap..150 {
        for n in [1, 5, 96] {
            let (ret, disc, _, k) = nstep(&buf, t % cap, n, 0.9);
            let (want_ret, want_disc, want_k) = naive_nstep(&hist, t, n, 0.9);
            assert_eq!(k, want_k, "t {t} n {n}");
            assert!(
                (ret - want_ret).abs() < 1e-5,
                "t {t} n {n}: {ret} vs {want_ret}"
            );
            assert!(
                (disc - want_disc).abs() < 1e-6,
                "t {t} n {n}: {disc} vs {want_disc}"
            );
        }
    }
}

#[test]
fn nstep_windows_with_recomputed_rewards_equal_stored_reward_targets() {
    let mut rng = StdRng::seed_from_u64(8);
    let cap = 23;
    let mut buf = ReplayBuffer::new(cap, 1, 1).unwrap();
    for t in 0..60 {
        let term = rng.random_bool(0.08);
        push(
            &mut buf,
            t as f32,
            rng.random_range(-1.0..1.0),
            term,
            !term && rng.random_bool(0.05),
        );
    }
    let idx: Vec<usize> = (0..cap).collect();
    let cfg = NStep::new(7, 0.9).unwrap();
    let w = buf.nstep_windows(&idx, cfg).unwrap();
    // "Recompute" each member's reward by reading it back from the buffer.
    let rewards: Vec<f32> = w
        .members
        .iter()
        .map(|&m| buf.get(m).unwrap().reward)
        .collect();
    let sums = w.discounted_sums(&rewards);
    let b = buf.gather(&idx, Some(cfg)).unwrap();
    let ns = b.nstep.unwrap();
    for (r, sum) in sums.iter().enumerate() {
        assert!((sum - ns.returns[r]).abs() < 1e-6);
        assert_eq!(w.discounts[r], ns.discounts[r]);
        assert_eq!(w.offsets[r + 1] - w.offsets[r], ns.steps[r]);
        assert_eq!(buf.get(w.last[r]).unwrap().next_obs, &ns.next_obs[r..r + 1]);
    }
}

#[test]
fn one_step_fields_and_errors() {
    let mut buf = ReplayBuffer::new(3, 2, 1).unwrap();
    let mut rng = StdRng::seed_from_u64(0);
    assert_eq!(buf.sample(4, None, &mut rng).unwrap_err(), DataError::Empty);
    let ok = Transition {
        obs: &[1.0, 2.0],
        action: &[0.5],
        reward: 1.5,
        next_obs: &[3.0, 4.0],
        terminated: true,
        truncated: false,
    };
    assert!(matches!(
        buf.push(Transition { obs: &[1.0], ..ok }),
        Err(DataError::Dim {
            what: "obs",
            expected: 2,
            got: 1
        })
    ));
    assert!(matches!(
        buf.push(Transition {
            action: &[f32::NAN],
            ..ok
        }),
        Err(DataError::NonFinite { what: "action", .. })
    ));
    assert!(matches!(
        buf.push(Transition {
            reward: f32::INFINITY,
            ..ok
        }),
        Err(DataError::NonFinite { what: "reward", .. })
    ));
    assert!(buf.is_empty(), "rejected transitions are not stored");
    buf.push(ok).unwrap();
    let b = buf.sample(2, None, &mut rng).unwrap();
    assert_eq!(b.obs, vec![1.0, 2.0, 1.0, 2.0]);
    assert_eq!(b.next_obs, vec![3.0, 4.0, 3.0, 4.0]);
    assert_eq!(b.actions, vec![0.5, 0.5]);
    assert_eq!(b.rewards, vec![1.5, 1.5]);
    assert_eq!(b.terminated, vec![true, true]);
    assert_eq!(b.weights, vec![1.0, 1.0]);
    assert!(matches!(
        buf.gather(&[1], None),
        Err(DataError::Index { index: 1, len: 1 })
    ));
    assert!(ReplayBuffer::new(0, 1, 1).is_err());
    assert!(NStep::new(0, 0.9).is_err());
    assert!(NStep::new(3, 1.5).is_err());
}

#[test]
fn uniform_sampling_is_seeded_and_uniform() {
    let mut buf = ReplayBuffer::new(4, 1, 1).unwrap();
    for t in 0..4 {
        push(&mut buf, t as f32, 0.0, false, false);
    }
    let a = buf
        .sample_indices(1000, &mut StdRng::seed_from_u64(9))
        .unwrap();
    let b = buf
        .sample_indices(1000, &mut StdRng::seed_from_u64(9))
        .unwrap();
    assert_eq!(a, b);
    let mut counts = [0usize; 4];
    for _ in 0..40 {
        for i in buf
            .sample_indices(1000, &mut StdRng::seed_from_u64(0))
            .unwrap()
        {
            counts[i] += 1;
        }
    }
    // Same seed each round: check only that all slots appear with plausible frequency.
    for c in counts {
        assert!((8000..12000).contains(&c), "{counts:?}");
    }
}

fn per_with(priorities: &[f64], alpha: f64) -> PrioritizedReplay {
    let mut per = PrioritizedReplay::new(8, 1, 1, alpha).unwrap();
    for t in 0..priorities.len() {
        per.push(Transition {
            obs: &[t as f32],
            action: &[0.0],
            reward: 0.0,
            next_obs: &[0.0],
            terminated: false,
            truncated: false,
        })
        .unwrap();
    }
    let idx: Vec<usize> = (0..priorities.len()).collect();
    per.update_priorities(&idx, priorities).unwrap();
    per
}

#[test]
fn prioritized_sampling_frequencies_are_proportional() {
    for alpha in [1.0, 0.3] {
        let p = [1.0, 2.0, 3.0, 4.0];
        let per = per_with(&p, alpha);
        let w: Vec<f64> = p.iter().map(|x: &f64| x.powf(alpha)).collect();
        let total: f64 = w.iter().sum();
        let mut rng = StdRng::seed_from_u64(1);
        let mut counts = [0usize; 4];
        let draws = 1000 * 32;
        for _ in 0..1000 {
            for &i in &per.sample(32, 1.0, None, &mut rng).unwrap().indices {
                counts[i] += 1;
            }
        }
        for i in 0..4 {
            let prob = w[i] / total;
            let expected = prob * draws as f64;
            let sd = (draws as f64 * prob * (1.0 - prob)).sqrt();
            assert!(
                (counts[i] as f64 - expected).abs() < 5.0 * sd,
                "alpha {alpha}: slot {i} drawn {} times, expected {expected:.0}",
                counts[i]
            );
        }
    }
}

#[test]
fn importance_weights_match_hand_computation() {
    // alpha 1: P = [0.2, 0.8], N = 2. w = (N P)^-beta / max = [2.5, 0.625] / 2.5 for beta 1.
    let per = per_with(&[1.0, 4.0], 1.0);
    let b = per
        .sample(64, 1.0, None, &mut StdRng::seed_from_u64(0))
        .unwrap();
    for (&i, &w) in b.indices.iter().zip(&b.weights) {
        let want = if i == 0 { 1.0 } else { 0.25 };
        assert!((w - want).abs() < 1e-6, "index {i}: weight {w}");
    }
    // beta 0.5: [sqrt(2.5), sqrt(0.625)] / sqrt(2.5) = [1, 0.5].
    let b = per
        .sample(64, 0.5, None, &mut StdRng::seed_from_u64(0))
        .unwrap();
    for (&i, &w) in b.indices.iter().zip(&b.weights) {
        let want = if i == 0 { 1.0 } else { 0.5 };
        assert!((w - want).abs() < 1e-6, "index {i}: weight {w}");
    }
}

#[test]
fn new_transitions_get_the_largest_priority_and_bad_updates_are_refused() {
    let mut per = per_with(&[1.0, 7.0], 0.3);
    per.push(Transition {
        obs: &[0.0],
        action: &[0.0],
        reward: 0.0,
        next_obs: &[0.0],
        terminated: false,
        truncated: false,
    })
    .unwrap();
    assert_eq!(per.priority(2), 7.0);
    assert!(per.update_priorities(&[0], &[f64::NAN]).is_err());
    assert!(per.update_priorities(&[0], &[0.0]).is_err());
    assert!(per.update_priorities(&[5], &[1.0]).is_err());
    assert!(per.update_priorities(&[0, 1], &[1.0]).is_err());
    assert_eq!(per.priority(0), 1.0, "failed updates change nothing");
    assert!(PrioritizedReplay::new(8, 1, 1, 1.5).is_err());
    assert!(
        per.sample(4, 2.0, None, &mut StdRng::seed_from_u64(0))
            .is_err()
    );
}

fn step(
    reward: f32,
    value: f32,
    terminated: bool,
    truncated: bool,
    final_value: Option<f32>,
) -> RolloutStep<'static> {
    RolloutStep {
        obs: &[0.0],
        action: &[0.0],
        reward,
        value,
        log_prob: 0.0,
        terminated,
        truncated,
        final_value,
    }
}

#[test]
fn gae_matches_hand_computation_with_termination_and_truncation() {
    let mut buf = RolloutBuffer::new(1, 1).unwrap();
    buf.push(step(1.0, 0.5, false, false, None)).unwrap();
    buf.push(step(0.0, 1.0, false, true, Some(2.0))).unwrap();
    buf.push(step(2.0, 0.0, true, false, None)).unwrap();
    buf.push(step(1.0, 1.0, false, false, None)).unwrap();
    buf.compute_gae(0.5, 0.9, 0.8).unwrap();
    // t3: 1 + 0.9*0.5 - 1 = 0.45
    // t2 (terminated): 2 - 0 = 2
    // t1 (truncated, bootstraps V_final = 2): 0 + 0.9*2 - 1 = 0.8, not chained to t2
    // t0: delta 1 + 0.9*1 - 0.5 = 1.4; A = 1.4 + 0.9*0.8*0.8 = 1.976
    let want_adv = [1.976, 0.8, 2.0, 0.45];
    let want_ret = [2.476, 1.8, 2.0, 1.45];
    for t in 0..4 {
        assert!(
            (buf.advantages()[t] - want_adv[t]).abs() < 1e-6,
            "{:?}",
            buf.advantages()
        );
        assert!(
            (buf.returns()[t] - want_ret[t]).abs() < 1e-6,
            "{:?}",
            buf.returns()
        );
    }
}

#[test]
fn gae_matches_the_definition_on_random_data() {
    let mut rng = StdRng::seed_from_u64(11);
    let (gamma, lambda) = (0.99f32, 0.95f32);
    let n = 200;
    let mut buf = RolloutBuffer::new(1, 1).unwrap();
    let mut rows = Vec::new();
    for _ in 0..n {
        let term = rng.random_bool(0.03);
        let trunc = !term && rng.random_bool(0.03);
        let (r, v, fv) = (
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        buf.push(step(r, v, term, trunc, trunc.then_some(fv)))
            .unwrap();
        rows.push((r, v, term, trunc, fv));
    }
    let last_value = 0.3;
    buf.compute_gae(last_value, gamma, lambda).unwrap();
    // A_t = sum_l (gamma lambda)^l delta_{t+l} within the episode.
    let delta = |t: usize| {
        let (r, v, term, trunc, fv) = rows[t];
        let next = if term {
            0.0
        } else if trunc {
            fv
        } else if t + 1 == n {
            last_value
        } else {
            rows[t + 1].1
        };
        r + gamma * next - v
    };
    for t in 0..n {
        let mut a = 0.0f64;
        let mut j = t;
        loop {
            a += f64::from((gamma * lambda).powi((j - t) as i32) * delta(j));
            if rows[j].2 || rows[j].3 || j + 1 == n {
                break;
            }
            j += 1;
        }
        assert!((f64::from(buf.advantages()[t]) - a).abs() < 1e-4, "t {t}");
    }
}

#[test]
fn rollout_validation() {
    let mut buf = RolloutBuffer::new(1, 1).unwrap();
    assert!(matches!(
        buf.push(step(0.0, 0.0, false, true, None)),
        Err(DataError::Invalid {
            name: "final_value",
            ..
        })
    ));
    assert!(buf.push(step(f32::NAN, 0.0, false, false, None)).is_err());
    assert_eq!(buf.compute_gae(0.0, 0.99, 0.95), Err(DataError::Empty));
    buf.push(step(0.0, 0.0, false, false, None)).unwrap();
    assert!(buf.compute_gae(0.0, 1.5, 0.95).is_err());
}

/// The recent window draws every one of the `w` newest transitions and nothing older, both
/// while the ring fills and after it wrapped; a window of 0 or of the whole buffer draws the
/// same indices as the uniform sampler from the same generator.
#[test]
fn recent_window_draws_exactly_the_newest_transitions() {
    let mut buf = ReplayBuffer::new(8, 1, 1).unwrap();
    let stored = |buf: &ReplayBuffer, i: usize| buf.get(i).unwrap().obs[0] as usize;
    let counts = |buf: &ReplayBuffer, w: usize, seed: u64| {
        let mut rng = StdRng::seed_from_u64(seed);
        let mut n = std::collections::BTreeMap::new();
        for i in buf.sample_recent_indices(4000, w, &mut rng).unwrap() {
            *n.entry(stored(buf, i)).or_insert(0usize) += 1;
        }
        n
    };
    assert!(matches!(
        buf.sample_recent_indices(4, 3, &mut StdRng::seed_from_u64(0)),
        Err(DataError::Empty)
    ));
    // Filling: steps 0..5 in slots 0..5; the 3 newest are steps 2, 3, 4.
    for t in 0..5 {
        push(&mut buf, t as f32, 0.0, false, false);
    }
    let n = counts(&buf, 3, 1);
    assert_eq!(n.keys().copied().collect::<Vec<_>>(), vec![2, 3, 4]);
    // Uniform: each of 3 about 4000 / 3 (a binomial sd of about 30).
    assert!(n.values().all(|&c| (1150..1520).contains(&c)), "{n:?}");
    // Wrapped: 13 pushes through 8 slots hold steps 5..=12 (step t in slot t % 8); the 5
    // newest, 8..=12, are in slots 0..5, the 7 newest reach back to slot 6.
    for t in 5..13 {
        push(&mut buf, t as f32, 0.0, false, false);
    }
    let n = counts(&buf, 5, 2);
    assert_eq!(
        n.keys().copied().collect::<Vec<_>>(),
        vec![8, 9, 10, 11, 12]
    );
    let n = counts(&buf, 7, 3);
    assert_eq!(
        n.keys().copied().collect::<Vec<_>>(),
        (6..13).collect::<Vec<_>>()
    );
    for w in [0, 8, 100] {
        let a = buf
            .sample_recent_indices(50, w, &mut StdRng::seed_from_u64(4))
            .unwrap();
        let b = buf
            .sample_indices(50, &mut StdRng::seed_from_u64(4))
            .unwrap();
        assert_eq!(a, b, "window {w}");
    }
}
