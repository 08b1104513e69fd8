//! Behaviour of the registered environments: spaces, specs, seeding, time limits, errors.

use sam_envs::{ENV_IDS, Env, EnvError, EnvsError, PhysicsEnv, check_env, make, make_unlimited};

#[test]
fn spaces_and_specs_match_gymnasium_v5() {
    // id, obs dim, action dim, action bound, max steps, threshold
    let table = [
        ("InvertedPendulum-v5", 4, 1, 3.0, 1000, Some(950.0)),
        ("InvertedDoublePendulum-v5", 9, 1, 1.0, 1000, Some(9100.0)),
        ("Reacher-v5", 10, 2, 1.0, 50, Some(-3.75)),
        ("Hopper-v5", 11, 3, 1.0, 1000, Some(3800.0)),
        ("Walker2d-v5", 17, 6, 1.0, 1000, None),
    ];
    for (id, obs, act, bound, steps, threshold) in table {
        let env = make(id).unwrap();
        assert_eq!(env.spec().id, id);
        assert_eq!(env.observation_space().dim(), obs, "{id}");
        assert_eq!(env.action_space().dim(), act, "{id}");
        assert!(
            env.action_space().low().iter().all(|&l| l == -bound),
            "{id}"
        );
        assert!(
            env.action_space().high().iter().all(|&h| h == bound),
            "{id}"
        );
        assert_eq!(env.spec().max_episode_steps, Some(steps), "{id}");
        assert_eq!(env.spec().reward_threshold, threshold, "{id}");
    }
}

#[test]
fn every_task_passes_check_env() {
    for id in ENV_IDS {
        let mut env = make(id).unwrap();
        let report = check_env(&mut env, 300).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(report.steps, 600);
    }
}

#[test]
fn unknown_id_lists_known_ids() {
    let Err(err) = make("Humanoid-v5") else {
        panic!("Humanoid is not registered")
    };
    assert!(matches!(err, EnvsError::UnknownId { .. }));
    let msg = err.to_string();
    for id in ENV_IDS {
        assert!(msg.contains(id), "{msg}");
    }
}

#[test]
fn bad_actions_are_errors() {
    let mut env = make("Hopper-v5").unwrap();
    assert!(matches!(env.step(&[0.0; 3]), Err(EnvError::NeedsReset(_))));
    env.reset(Some(0)).unwrap();
    assert!(matches!(
        env.step(&[0.0; 2]),
        Err(EnvError::ActionDim {
            expected: 3,
            got: 2,
            ..
        })
    ));
    assert!(matches!(
        env.step(&[0.0, f32::INFINITY, 0.0]),
        Err(EnvError::NonFiniteAction { index: 1, .. })
    ));
    assert!(matches!(
        env.step(&[f32::NAN, 0.0, 0.0]),
        Err(EnvError::NonFiniteAction { index: 0, .. })
    ));
    // After rejected actions the episode goes on normally.
    assert!(env.step(&[0.0; 3]).is_ok());
}

#[test]
fn bad_states_are_errors() {
    let mut env = make("Walker2d-v5").unwrap();
    assert!(matches!(
        env.set_state(&[0.0; 8], &[0.0; 9]),
        Err(EnvError::StateDim {
            what: "qpos",
            expected: 9,
            got: 8
        })
    ));
    assert!(matches!(
        env.set_state(&[0.0; 9], &[f64::NAN; 9]),
        Err(EnvError::NonFiniteState {
            what: "qvel",
            index: 0,
            ..
        })
    ));
}

#[test]
fn diverging_simulation_is_an_error_not_a_silent_reset() {
    let mut env = make("Hopper-v5").unwrap();
    env.reset(Some(0)).unwrap();
    let qpos = env.qpos().to_vec();
    let mut qvel = env.qvel().to_vec();
    qvel[3] = 1e12; // beyond MuJoCo's mjMAXVAL: mj_step raises mjWARN_BADQVEL and resets
    env.set_state(&qpos, &qvel).unwrap();
    let err = env.step(&[0.0; 3]).unwrap_err();
    assert!(matches!(err, EnvError::Unstable { .. }), "{err}");
    assert!(err.to_string().contains("BADQVEL"), "{err}");
    assert!(matches!(env.step(&[0.0; 3]), Err(EnvError::NeedsReset(_))));
    env.reset(None).unwrap();
    assert!(env.step(&[0.0; 3]).is_ok());
}

#[test]
fn seeding_is_reproducible() {
    for id in ENV_IDS {
        let mut a = make(id).unwrap();
        let mut b = make(id).unwrap();
        assert_eq!(a.reset(Some(5)).unwrap(), b.reset(Some(5)).unwrap(), "{id}");
        assert_eq!(a.reset(None).unwrap(), b.reset(None).unwrap(), "{id}");
        assert_ne!(a.reset(Some(5)).unwrap(), a.reset(Some(6)).unwrap(), "{id}");
        // Never seeded behaves as seed 0.
        let mut c = make(id).unwrap();
        assert_eq!(c.reset(None).unwrap(), a.reset(Some(0)).unwrap(), "{id}");
    }
}

#[test]
fn reset_noise_has_gymnasium_ranges() {
    let mut hopper = make("Hopper-v5").unwrap();
    let init_z = 1.25;
    for seed in 0..50 {
        hopper.reset(Some(seed)).unwrap();
        let q = hopper.qpos();
        assert!((q[0]).abs() <= 5e-3 && (q[1] - init_z).abs() <= 5e-3);
        assert!(q[2..].iter().all(|v| v.abs() <= 5e-3));
        assert!(hopper.qvel().iter().all(|v| v.abs() <= 5e-3));
    }
    let mut reacher = make("Reacher-v5").unwrap();
    for seed in 0..50 {
        reacher.reset(Some(seed)).unwrap();
        let q = reacher.qpos();
        assert!(q[0].abs() <= 0.1 && q[1].abs() <= 0.1);
        assert!(q[2].hypot(q[3]) < 0.2, "goal inside the 0.2 disc");
        assert_eq!(&reacher.qvel()[2..], &[0.0, 0.0]);
        assert!(reacher.qvel()[..2].iter().all(|v| v.abs() <= 0.005));
    }
    let mut pendulum = make("InvertedPendulum-v5").unwrap();
    for seed in 0..50 {
        let obs = pendulum.reset(Some(seed)).unwrap();
        assert!(obs.iter().all(|v| v.abs() <= 0.01));
    }
}

#[test]
fn time_limit_truncates_without_terminating() {
    let mut env = make("Reacher-v5").unwrap();
    env.reset(Some(0)).unwrap();
    for t in 1..=50 {
        let step = env.step(&[0.1, -0.1]).unwrap();
        assert!(!step.terminated);
        assert_eq!(step.truncated, t == 50, "step {t}");
    }
    // The unlimited variant never truncates.
    let mut env = make_unlimited("Reacher-v5").unwrap();
    env.reset(Some(0)).unwrap();
    for _ in 0..60 {
        assert!(!env.step(&[0.0, 0.0]).unwrap().truncated);
    }
}

#[test]
fn hopper_standing_still_gets_healthy_reward_then_falls() {
    let mut env = make("Hopper-v5").unwrap();
    env.reset(Some(3)).unwrap();
    let first = env.step(&[0.0; 3]).unwrap();
    // Healthy reward 1 plus a small forward velocity term, no control cost.
    assert!((first.reward - 1.0).abs() < 0.2, "{}", first.reward);
    let mut steps = 1;
    while !env.step(&[1.0, 1.0, 1.0]).unwrap().terminated {
        steps += 1;
        assert!(steps < 1000, "full-torque hopper should fall");
    }
}

/// Every task's `random_return` is what its documented measurement gives: the mean over 100
/// uniformly random episodes, seed 0 (`rollout --env ID --episodes 100 --seed 0`).
#[test]
fn random_returns_are_the_measured_means_of_100_random_episodes() {
    for id in ENV_IDS {
        let mut env = make(id).unwrap();
        let stated = env.spec().random_return.unwrap();
        let returns = sam_core::random_policy_returns(env.as_mut(), 100, 0).unwrap();
        let mean = returns.iter().sum::<f64>() / returns.len() as f64;
        assert!(
            (mean - stated).abs() < 1e-3,
            "{id}: measured {mean}, stated {stated}"
        );
        // The normalised score puts the random policy at 0 and the expert at 1.
        let spec = env.spec();
        assert!(spec.normalized_score(stated, stated + 100.0).unwrap().abs() < 1e-12);
        assert_eq!(
            spec.normalized_score(stated + 100.0, stated + 100.0),
            Some(1.0)
        );
    }
}
