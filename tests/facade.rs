//! Cross-crate checks through the `sam` facade.

use sam::core::{Env, check_env};
use sam::envs::{ENV_IDS, make};

#[test]
fn facade_reaches_every_task() {
    for id in ENV_IDS {
        let mut env = make(id).unwrap();
        check_env(&mut env, 50).unwrap();
    }
}

#[test]
fn inverted_pendulum_reward_is_zero_only_on_the_terminating_step() {
    let mut env = make("InvertedPendulum-v5").unwrap();
    env.reset(Some(0)).unwrap();
    let mut ret = 0.0;
    let mut len = 0;
    loop {
        // A constant push topples the pole quickly.
        let step = env.step(&[1.0]).unwrap();
        ret += step.reward;
        len += 1;
        if step.done() {
            assert!(step.terminated && !step.truncated);
            assert_eq!(step.reward, 0.0);
            assert!(step.obs[1].abs() > 0.2);
            break;
        }
        assert_eq!(step.reward, 1.0);
    }
    assert_eq!(ret, f64::from(len - 1));
}
