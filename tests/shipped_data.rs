//! The shipped expert demonstrations load, fit their tasks, and replaying each shipped expert
//! checkpoint reproduces the recorded episodes exactly (recording is deterministic: the first
//! episode resets with seed 0, later ones continue the env's stream).

use sam::algos::Cpu;
use sam::algos::nn::{load_actor, tensor2, values};
use sam::data::{Demonstrations, record};
use std::path::Path;

const TASKS: [&str; 5] = [
    "InvertedPendulum-v5",
    "InvertedDoublePendulum-v5",
    "Reacher-v5",
    "Hopper-v5",
    "Walker2d-v5",
];

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn shipped_demonstrations_load_and_fit_their_tasks() {
    for id in TASKS {
        let demos = Demonstrations::load(root().join(format!("data/demos/{id}.npz")))
            .unwrap_or_else(|e| panic!("{id}: {e}"));
        let env = sam::envs::make(id).unwrap();
        demos.check_env(&env).unwrap();
        let s = demos.stats().unwrap();
        assert_eq!(s.trajectories, 32, "{id}");
        assert_eq!(demos.env_id.as_deref(), Some(id));
        assert!(
            s.return_std.is_finite()
                && s.return_min <= s.return_mean
                && s.return_mean <= s.return_max
        );
    }
}

#[test]
fn replaying_the_expert_reproduces_the_demonstrations() {
    for id in TASKS {
        let demos = Demonstrations::load(root().join(format!("data/demos/{id}.npz"))).unwrap();
        let device = Default::default();
        let (actor, spec) = load_actor::<Cpu>(
            &root().join(format!("data/experts/{id}/actor.mpk")),
            &device,
        )
        .unwrap_or_else(|e| panic!("{id}: {e}"));
        let mut env = sam::envs::make(id).unwrap();
        let mut policy = |obs: &[f32]| values(actor.forward(tensor2(obs, spec.obs_dim, &device)));
        let replay = record(&mut env, &mut policy, 2, 0).unwrap();
        for k in 0..2 {
            let (a, b) = (&replay.trajectories[k], &demos.trajectories[k]);
            assert_eq!(a.len(), b.len(), "{id} episode {k}");
            assert!(
                (a.episode_return - b.episode_return).abs() < 1e-6,
                "{id} episode {k}: {} vs {}",
                a.episode_return,
                b.episode_return
            );
        }
    }
}
