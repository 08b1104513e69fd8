//! `Env::snapshot` / `Env::restore` continue an episode bit for bit, on every task.

use rand::{Rng, SeedableRng, rngs::StdRng};
use sam_core::{Env, EnvError};
use sam_envs::{ENV_IDS, make};

/// Runs `n` steps of the given actions, resetting (unseeded) when an episode ends; returns every
/// observation and reward.
fn run(env: &mut dyn Env, actions: &[Vec<f32>]) -> Vec<(Vec<f32>, f64, bool, bool)> {
    let mut out = Vec::new();
    for a in actions {
        let s = env.step(a).unwrap();
        let done = s.done();
        out.push((s.obs, s.reward, s.terminated, s.truncated));
        if done {
            let o = env.reset(None).unwrap();
            out.push((o, 0.0, false, false));
        }
    }
    out
}

#[test]
fn restored_envs_continue_bit_identically() {
    for id in ENV_IDS {
        let mut rng = StdRng::seed_from_u64(7);
        let mut env = make(id).unwrap();
        env.reset(Some(3)).unwrap();
        let dim = env.action_space().dim();
        let mut act = |n: usize| -> Vec<Vec<f32>> {
            (0..n)
                .map(|_| (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect())
                .collect()
        };
        // Reach a mid-episode state after at least one reset (exercises the generator replay).
        let warmup = act(1500);
        run(env.as_mut(), &warmup);
        let snap = env.snapshot().unwrap();
        let actions = act(400);
        let original = run(env.as_mut(), &actions);
        let mut fresh = make(id).unwrap();
        fresh.restore(&snap).unwrap();
        let resumed = run(fresh.as_mut(), &actions);
        assert_eq!(original, resumed, "{id}: restored env diverged");
        // Right after a reset, too.
        env.reset(None).unwrap();
        let snap = env.snapshot().unwrap();
        let actions = act(50);
        let original = run(env.as_mut(), &actions);
        let mut fresh = make(id).unwrap();
        fresh.restore(&snap).unwrap();
        assert_eq!(original, run(fresh.as_mut(), &actions), "{id} after reset");
    }
}

#[test]
fn snapshots_of_another_env_are_refused() {
    let mut hopper = make("Hopper-v5").unwrap();
    hopper.reset(Some(0)).unwrap();
    let snap = hopper.snapshot().unwrap();
    let mut walker = make("Walker2d-v5").unwrap();
    match walker.restore(&snap) {
        Err(e @ EnvError::Snapshot { .. }) => assert!(e.to_string().contains("Hopper-v5")),
        other => panic!("{other:?}"),
    }
    // A damaged snapshot (missing state) is refused, not half-applied.
    let mut bad = snap.clone();
    bad.reals.truncate(3);
    assert!(matches!(
        make("Hopper-v5").unwrap().restore(&bad),
        Err(EnvError::Snapshot { .. })
    ));
}
