//! Environments stepped concurrently from several threads give the same trajectories as alone.

use rand::{SeedableRng, rngs::StdRng};
use sam::core::Env;

fn rollout(id: &str, env: &mut dyn Env) -> Vec<f32> {
    let mut rng = StdRng::seed_from_u64(5);
    let space = env.action_space().clone();
    let mut out = env.reset(Some(1)).unwrap();
    for _ in 0..300 {
        let s = env.step(&space.sample(&mut rng)).unwrap();
        out.extend_from_slice(&s.obs);
        if s.done() {
            out.extend(env.reset(None).unwrap());
        }
    }
    let _ = id;
    out
}

#[test]
fn concurrent_envs_are_deterministic() {
    for id in sam::envs::ENV_IDS {
        let alone = rollout(id, &mut sam::envs::make(id).unwrap());
        let envs: Vec<_> = (0..4).map(|_| sam::envs::make(id).unwrap()).collect();
        let handles: Vec<_> = envs
            .into_iter()
            .map(|mut e| std::thread::spawn(move || rollout(id, &mut e)))
            .collect();
        for h in handles {
            assert_eq!(h.join().unwrap(), alone, "{id}");
        }
    }
}
