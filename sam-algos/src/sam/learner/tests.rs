//! Tests of the batched learner: updates, targets, the actor's losses, statistics, equivalence
//! with per-worker updates.

use super::*;
use crate::CpuAutodiff;
use crate::optim::{LrSchedule, flat_params};
use crate::parallel::{Single, ThreadGroup};
use crate::sam::SamPreset;
use sam_core::testing::PointEnv;
use sam_data::Trajectory;

type B = CpuAutodiff;

fn cfg() -> SamConfig {
    SamConfig {
        workers: 2,
        batch_size: 8,
        buffer_size: 200,
        nstep: 4,
        rollout_steps: 12,
        ..SamConfig::default()
    }
}

fn expert() -> Demonstrations {
    let steps = 10;
    let obs: Vec<f32> = (0..=steps).flat_map(|t| [t as f32 * 0.1, -0.05]).collect();
    let traj = Trajectory {
        obs: obs[..steps * 2].to_vec(),
        actions: (0..steps).map(|t| (t as f32 * 0.3).sin()).collect(),
        rewards: vec![0.0; steps],
        next_obs: obs[2..].to_vec(),
        terminated: vec![false; steps],
        truncated: (0..steps).map(|t| t + 1 == steps).collect(),
        episode_return: 0.0,
        episode_length: steps,
    };
    Demonstrations {
        env_id: None,
        obs_dim: 2,
        act_dim: 1,
        observation_space: None,
        action_space: None,
        trajectories: vec![traj],
    }
}

/// The learner of collectors `ranks` after one rollout and `steps` training steps.
fn trained<G: AllReduce>(
    group: G,
    ranks: std::ops::Range<usize>,
    steps: usize,
) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let dev = Default::default();
    let c = cfg();
    let env = PointEnv::new();
    let space = sam_core::Env::action_space(&env).clone();
    let nets = SamNetworks::<B>::new(2, &space, &c, &dev);
    let demos = expert();
    let mut learner =
        SamLearner::<B, G>::new(nets, 2, &space, Some(&demos), c.clone(), group, &dev).unwrap();
    let mut collectors: Vec<_> = ranks
        .map(|k| {
            Collector::new(k, Box::new(PointEnv::new()), &learner.ac.acting, &c, &dev).unwrap()
        })
        .collect();
    learner.start(&mut collectors).unwrap();
    learner.collect(&mut collectors).unwrap();
    for _ in 0..steps {
        learner.train_step(&mut collectors).unwrap();
    }
    (
        flat_params(&learner.ac.actor),
        flat_params(&learner.ac.critic),
        flat_params(&learner.reward.discriminator().unwrap().net),
    )
}

/// The collectors of the tests' learners.
type TestCollector = Collector<
    <B as AutodiffBackend>::InnerBackend,
    <DeterministicActor<B> as AutodiffModule<B>>::InnerModule,
>;

/// A one-thread learner of config `c` and its two collectors, started (nothing collected).
fn started(c: &SamConfig) -> (SamLearner<B, Single>, Vec<TestCollector>) {
    let dev = Default::default();
    let space = sam_core::Env::action_space(&PointEnv::new()).clone();
    let nets = SamNetworks::<B>::new(2, &space, c, &dev);
    let demos = expert();
    let learner =
        SamLearner::<B, Single>::new(nets, 2, &space, Some(&demos), c.clone(), Single, &dev)
            .unwrap();
    let mut collectors: Vec<_> = (0..2)
        .map(|k| Collector::new(k, Box::new(PointEnv::new()), &learner.ac.acting, c, &dev).unwrap())
        .collect();
    learner.start(&mut collectors).unwrap();
    (learner, collectors)
}

/// DAC: bootstrap values at the absorbing state are its exact value `r(s_a, 0) / (1 - gamma)`
/// under the current reward; the others are the target networks'.
#[test]
fn the_absorbing_state_is_worth_its_reward_forever() {
    use crate::absorbing::absorbing_state;
    use sam_data::{ReplayBuffer, Transition};
    let dev = Default::default();
    let c = SamConfig {
        absorbing_states: true,
        reward_scale: 2.0,
        ..cfg()
    };
    let space = sam_core::Env::action_space(&PointEnv::new()).clone();
    let nets = SamNetworks::<B>::new(2, &space, &c, &dev);
    let parts = nets.into_parts(2, 1, &c);
    let scorer = parts.reward.scorer();
    let abs = absorbing_state(2);
    let mut buf = ReplayBuffer::new(8, 3, 1).unwrap();
    let rows: [(&[f32], f32, &[f32], bool); 3] = [
        (&[0.3, 0.1, 0.0], 0.5, &[0.4, 0.2, 0.0], false),
        (&[0.4, 0.2, 0.0], 0.5, &abs, false),
        (&abs, 0.0, &abs, true),
    ];
    for (obs, action, next_obs, truncated) in rows {
        buf.push(Transition {
            obs,
            action: &[action],
            reward: 1.0,
            next_obs,
            terminated: false,
            truncated,
        })
        .unwrap();
    }
    let idx = [0, 1, 2];
    let batch = buf.gather(&idx, None).unwrap();
    let windows = buf
        .nstep_windows(&idx, NStep::new(1, c.gamma).unwrap())
        .unwrap();
    let lasts = buf.gather(&windows.last, None).unwrap();
    let sub = SubBatch {
        batch,
        windows,
        lasts,
        target_noise: Vec::new(),
        expert_obs: Vec::new(),
        expert_act: Vec::new(),
    };
    let q: Vec<f32> = (1..=6).map(|k| k as f32).collect();
    let out = absorbing_bootstrap(&scorer, &[sub], q, &c, (3, 1), &dev).unwrap();
    let r_a = score_rows(&scorer, (&abs, &[0.0], &abs), &[0.0], &dev).unwrap()[0];
    assert!(r_a != 0.0);
    let v = 2.0 * r_a / (1.0 - c.gamma);
    // 1-step rows then 1-step "n-step" rows: only the first bootstraps from a real state.
    assert_eq!(out, vec![1.0, v, v, 4.0, v, v]);
}

/// Behavioural cloning with absorbing states merges the expert's observations (not their
/// indicator) into the statistics.
#[test]
fn cloning_with_absorbing_states_keeps_the_statistics_of_the_observations() {
    let dev = Default::default();
    let c = SamConfig {
        absorbing_states: true,
        bc_epochs: 1,
        ..cfg()
    };
    let space = sam_core::Env::action_space(&PointEnv::new()).clone();
    let nets = SamNetworks::<B>::new(2, &space, &c, &dev);
    let demos = expert();
    let mut learner =
        SamLearner::<B, Single>::new(nets, 2, &space, Some(&demos), c, Single, &dev).unwrap();
    learner.behavioural_cloning(1).unwrap();
    let mean = learner.obs_norm.stats.mean();
    assert!(
        (mean[0] - 0.45).abs() < 1e-6 && (mean[1] + 0.05).abs() < 1e-6,
        "{mean:?}"
    );
}

/// On one learner with stored rewards the reward updates run alongside the actor-critic
/// updates; the result is the same as running them one after the other.
#[test]
fn reward_updates_alongside_the_actor_critic_equal_them_in_turn() {
    let run = |overlap: bool| {
        let (mut learner, mut collectors) = started(&SamConfig {
            rescore_rewards: false,
            ..cfg()
        });
        assert!(learner.overlap);
        learner.overlap = overlap;
        for _ in 0..3 {
            learner.collect(&mut collectors).unwrap();
            for _ in 0..4 {
                learner.train_step(&mut collectors).unwrap();
            }
        }
        (
            flat_params(&learner.ac.actor),
            flat_params(&learner.ac.critic),
            flat_params(&learner.reward.discriminator().unwrap().net),
            learner.last.disc,
        )
    };
    crate::parallel::in_pool(2, || {
        let (a, b) = (run(true), run(false));
        assert_eq!(a.0, b.0);
        assert_eq!(a.1, b.1);
        assert_eq!(a.2, b.2);
        assert_eq!(a.3, b.3);
    })
    .unwrap();
}

/// A reward update's window draws each collector's policy rows from its newest
/// transitions only (the whole replay with 0), and the expert rows as before.
#[test]
fn the_discriminator_window_draws_the_newest_policy_rows() {
    let draw = |window: usize| {
        // The window is the caller's (a training step's updates may differ), not the
        // config's.
        let (mut learner, mut collectors) = started(&SamConfig {
            batch_size: 64,
            ..cfg()
        });
        for _ in 0..3 {
            learner.collect(&mut collectors).unwrap();
        }
        let drawn = learner.draw_disc_batches(&mut collectors, window).unwrap();
        (drawn, collectors)
    };
    let (drawn, collectors) = draw(5);
    for (d, c) in drawn.iter().zip(&collectors) {
        let buf = c.replay.buffer();
        assert!(buf.len() > 20, "{} rows", buf.len());
        let newest = buf.newest().unwrap();
        let mut seen = d.batch.indices.clone();
        seen.sort_unstable();
        seen.dedup();
        let mut want: Vec<usize> = (0..5).map(|k| newest - k).collect();
        want.sort_unstable();
        assert_eq!(seen, want);
        for (r, &i) in d.batch.indices.iter().enumerate() {
            assert_eq!(&d.batch.obs[r * 2..r * 2 + 2], buf.get(i).unwrap().obs);
        }
        assert_eq!(d.expert_obs.len(), 64 * 2);
    }
    let (drawn, collectors) = draw(0);
    for (d, c) in drawn.iter().zip(&collectors) {
        let oldest_recent = c.replay.buffer().newest().unwrap() - 4;
        assert!(d.batch.indices.iter().any(|&i| i < oldest_recent));
    }
}

/// The reward updates of a training step and their windows, for both ways of using one.
#[test]
fn each_reward_update_draws_from_its_window() {
    let with = |disc_policy_window, disc_window_rows| SamConfig {
        d_steps: 2,
        disc_policy_window,
        disc_window_rows,
        ..SamConfig::default()
    };
    use DiscWindowRows::{Extra, Replace};
    assert_eq!(reward_update_windows(&with(0, Replace)), vec![0, 0]);
    assert_eq!(reward_update_windows(&with(0, Extra)), vec![0, 0]);
    assert_eq!(reward_update_windows(&with(50, Replace)), vec![50, 50]);
    assert_eq!(reward_update_windows(&with(50, Extra)), vec![50, 0, 50, 0]);
}

/// A window as large as the replay draws as the whole replay: `Replace` trains as the
/// paper's sampler and `Extra` as twice its reward updates, parameter for parameter; a
/// small window changes the run.
#[test]
fn a_window_of_the_whole_replay_trains_as_the_uniform_sampler() {
    let params = |c: SamConfig| {
        let l = learner_after(&c, 3, 0.0);
        let disc = flat_params(&l.reward.discriminator().unwrap().net);
        (flat_params(&l.ac.actor), flat_params(&l.ac.critic), disc)
    };
    // Re-scored rewards: the discriminator's updates reach the critic within the test.
    let base = SamConfig {
        rescore_rewards: true,
        ..cfg()
    };
    let whole = base.buffer_size;
    let paper = params(base.clone());
    let replace = params(SamConfig {
        disc_policy_window: whole,
        ..base.clone()
    });
    assert_eq!(paper, replace);
    let twice = params(SamConfig {
        d_steps: 2,
        ..base.clone()
    });
    let extra = params(SamConfig {
        disc_policy_window: whole,
        disc_window_rows: DiscWindowRows::Extra,
        ..base.clone()
    });
    assert_eq!(twice, extra);
    assert_ne!(paper, twice);
    let small = params(SamConfig {
        disc_policy_window: 3,
        ..base
    });
    assert_ne!(paper, small);
}

/// Actor and critic parameters after `steps` training steps of a one-collector learner
/// with config `c` and critic `twin` (a twin critic) or the paper's.
fn params_after(c: &SamConfig, steps: usize) -> (Vec<f32>, Vec<f32>) {
    params_after_at(c, steps, 0.0)
}

/// [`params_after`] with the budget's fraction `progress` spent (`set_progress`).
fn params_after_at(c: &SamConfig, steps: usize, progress: f64) -> (Vec<f32>, Vec<f32>) {
    let learner = learner_after(c, steps, progress);
    (
        flat_params(&learner.ac.actor),
        flat_params(&learner.ac.critic),
    )
}

/// A one-collector learner (twin-critic parts) after `steps` training steps.
fn learner_after(
    c: &SamConfig,
    steps: usize,
    progress: f64,
) -> SamLearner<B, Single, DeterministicActor<B>, TwinQ<B>> {
    let dev = Default::default();
    let space = sam_core::Env::action_space(&PointEnv::new()).clone();
    let nets = SamNetworks::<B>::new(2, &space, c, &dev);
    let demos = expert();
    let parts = nets.into_twin_parts(2, &space, c, &dev);
    let mut learner =
        SamLearner::with_parts(parts, 2, &space, Some(&demos), c.clone(), Single, &dev).unwrap();
    let mut collectors =
        vec![Collector::new(0, Box::new(PointEnv::new()), &learner.ac.acting, c, &dev).unwrap()];
    learner.start(&mut collectors).unwrap();
    learner.collect(&mut collectors).unwrap();
    learner.set_progress(progress);
    for _ in 0..steps {
        learner.train_step(&mut collectors).unwrap();
    }
    learner
}

#[test]
fn the_policy_average_follows_the_actor_at_its_rate_and_leaves_training_unchanged() {
    // One actor update per training step: the average after k steps is
    // sum_i w_i * actor_i with the weights of an exponential moving average.
    let c = SamConfig {
        workers: 1,
        g_steps: 1,
        ..cfg()
    };
    let r = 0.25;
    let avg = SamConfig {
        policy_average: r,
        ..c.clone()
    };
    let actors: Vec<Vec<f32>> = (0..3).map(|k| params_after(&c, k).0).collect();
    let l = learner_after(&avg, 2, 0.0);
    let got = flat_params(l.ac.average.as_ref().unwrap());
    let rf = r as f32;
    let want: Vec<f32> = (0..got.len())
        .map(|j| {
            let a1 = actors[0][j] * (1.0 - rf) + actors[1][j] * rf;
            a1 * (1.0 - rf) + actors[2][j] * rf
        })
        .collect();
    assert!(max_diff(&got, &want) < 1e-6, "{}", max_diff(&got, &want));
    assert!(
        max_diff(&got, &actors[2]) > 1e-4,
        "the average lags the actor"
    );
    // Training is the run without an average, bit for bit.
    assert_eq!(params_after(&avg, 2), params_after(&c, 2));
    // The average is what is evaluated; without one, the online actor is.
    let obs = [0.3f32, -0.2];
    let eval = |p: &<DeterministicActor<B> as AutodiffModule<B>>::InnerModule| {
        values(p.act(tensor2(&l.norm_obs(&obs), 2, &Default::default())))
    };
    assert_eq!(l.act_eval(&obs), eval(l.ac.average.as_ref().unwrap()));
    assert_ne!(l.act_eval(&obs), eval(&l.ac.acting));
    assert_eq!(l.act_online(&obs), eval(&l.ac.acting));
    let plain = learner_after(&c, 2, 0.0);
    assert!(plain.ac.average.is_none());
    assert_eq!(plain.act_eval(&obs), eval(&plain.ac.acting));
    // A rate outside [0, 1] is refused with the field's name.
    for bad in [-0.1, 1.5, f64::NAN] {
        let e = SamConfig {
            policy_average: bad,
            ..c.clone()
        }
        .validate()
        .unwrap_err();
        assert!(e.to_string().contains("policy_average"), "{e}");
    }
}

#[test]
fn the_linear_schedule_scales_the_actor_and_critic_rates_by_the_budget_left() {
    let c = SamConfig {
        workers: 1,
        ..cfg()
    };
    let linear = SamConfig {
        lr_schedule: LrSchedule::Linear,
        ..c.clone()
    };
    // A quarter of the budget spent: the rates are 3/4 of the configured ones.
    let slow = SamConfig {
        actor_lr: c.actor_lr * 0.75,
        critic_lr: c.critic_lr * 0.75,
        ..c.clone()
    };
    assert_eq!(params_after_at(&linear, 2, 0.25), params_after(&slow, 2));
    assert_ne!(params_after(&slow, 2), params_after(&c, 2));
    // Constant ignores the progress; at the end of the budget the linear rates are 0 and
    // the actor stays where it started (the critic's output layer still follows Pop-Art).
    assert_eq!(params_after_at(&c, 2, 0.25), params_after(&c, 2));
    assert_eq!(params_after_at(&linear, 2, 1.0).0, params_after(&c, 0).0);
}

#[test]
fn a_delayed_actor_updates_only_every_actor_delay_th_update() {
    let c = SamConfig {
        workers: 1,
        actor_delay: 6,
        ..SamPreset::Td3.config_with(cfg())
    };
    // Updates 0 and 6 move the actor (training steps 1 and 3 of 3 updates each); 1-5 not.
    let (a1, c1) = params_after(&c, 1);
    let (a2, c2) = params_after(&c, 2);
    let (a3, _) = params_after(&c, 3);
    assert_eq!(a1, a2);
    assert!(max_diff(&a2, &a3) > 0.0);
    assert!(max_diff(&c1, &c2) > 0.0);
    // Without the delay the second training step moves the actor.
    let (b1, _) = params_after(
        &SamConfig {
            actor_delay: 1,
            ..c.clone()
        },
        1,
    );
    let (b2, _) = params_after(
        &SamConfig {
            actor_delay: 1,
            ..c
        },
        2,
    );
    assert!(max_diff(&b1, &b2) > 0.0);
}

#[test]
fn the_actor_waits_for_actor_warmup_updates_while_the_critic_and_its_target_learn() {
    let c = SamConfig {
        workers: 1,
        actor_warmup: 6,
        ..cfg()
    };
    // 3 updates per training step: updates 0-5 (steps 1 and 2) leave the actor as it was
    // built, update 6 (step 3) is its first.
    let (a0, c0) = params_after(&c, 0);
    let (a2, c2) = params_after(&c, 2);
    let (a3, _) = params_after(&c, 3);
    assert_eq!(a0, a2);
    assert!(max_diff(&a2, &a3) > 0.0);
    assert!(max_diff(&c0, &c2) > 0.0);
    let target = |steps| flat_params(&learner_after(&c, steps, 0.0).ac.critic_target);
    assert!(max_diff(&target(0), &target(2)) > 0.0);
    // Without the warm-up the first training step moves the actor.
    let (b1, _) = params_after(
        &SamConfig {
            actor_warmup: 0,
            ..c
        },
        1,
    );
    assert!(max_diff(&a0, &b1) > 0.0);
}

#[test]
fn observation_statistics_from_the_demonstrations_stay_fixed() {
    // The expert's observations: x = 0.0, 0.1, ..., 0.9 and y = -0.05.
    let fixed = SamConfig {
        workers: 1,
        obs_stats_from_demos: true,
        bc_epochs: 1,
        ..cfg()
    };
    let mut learner = learner_after(&fixed, 2, 0.0);
    learner.behavioural_cloning(1).unwrap();
    let stats = &learner.obs_norm.stats;
    assert_eq!(stats.count(), 10.0);
    assert!((stats.mean()[0] - 0.45).abs() < 1e-6, "{:?}", stats.mean());
    assert!((stats.mean()[1] + 0.05).abs() < 1e-6, "{:?}", stats.mean());
    assert!((stats.var()[0] - 0.0825).abs() < 1e-6, "{:?}", stats.var());
    // Running statistics count the collected observations too.
    let running = learner_after(
        &SamConfig {
            obs_stats_from_demos: false,
            ..fixed.clone()
        },
        2,
        0.0,
    );
    assert_eq!(running.obs_norm.stats.count(), 12.0);
    // It needs the normalisation it fixes, and demonstrations.
    let err = SamConfig {
        normalize_obs: false,
        ..fixed.clone()
    }
    .validate()
    .unwrap_err();
    assert!(err.to_string().contains("obs_stats_from_demos"), "{err}");
    let dev = Default::default();
    let space = sam_core::Env::action_space(&PointEnv::new()).clone();
    let env_reward = SamConfig {
        reward_source: RewardSource::Environment,
        ..fixed
    };
    let nets = SamNetworks::<B>::new(2, &space, &env_reward, &dev);
    let err = SamLearner::<B, Single>::new(nets, 2, &space, None, env_reward, Single, &dev)
        .err()
        .unwrap();
    assert!(err.to_string().contains("demonstrations"), "{err}");
}

#[test]
fn target_smoothing_adds_clipped_scaled_noise_and_clips_to_the_box() {
    let bounds = (vec![-1.0, 0.0], vec![1.0, 4.0]);
    let s = TargetSmoothing {
        std: 0.2,
        clip: 0.5,
        bounds: &bounds,
    };
    // Half-ranges 1 and 2: noise std 0.2 and 0.4, clipped at 0.5 and 1.0.
    let mut a = vec![0.0, 1.0, 0.9, 3.5, -0.2, 2.0];
    s.apply(&mut a, &[1.0, 1.0, 10.0, 10.0, -10.0, -1.0]);
    let want = [0.2, 1.4, 1.0, 4.0, -0.7, 1.6];
    for (x, w) in a.iter().zip(want) {
        assert!((x - w).abs() < 1e-6, "{a:?}");
    }
}

/// The actor's gradient in return units is the same through the critic before and after
/// Pop-Art rescales its output layer, which is what lets it be taken before the rescaling.
#[test]
fn the_actor_gradient_in_return_units_ignores_the_popart_rescale() {
    let dev = Default::default();
    let c = cfg();
    let space = sam_core::Env::action_space(&PointEnv::new()).clone();
    let nets = SamNetworks::<B>::new(2, &space, &c, &dev);
    let obs = [0.3f32, -0.2, 1.1, 0.4, -0.7, 0.05, 0.0, 2.0];
    let (old, new) = ((1.5, 4.0), (-2.0, 9.0));
    let grad = |critic: QNetwork<B>, sigma: f64| {
        ActorGradient::<B, _, _> {
            actor: nets.actor.clone(),
            critic: QNetwork::from_inner(critic.valid()),
            q_scale: sigma as f32,
            device: dev,
            bc: None,
        }
        .run(&obs, 2)
    };
    let (before, loss_before, _) = grad(nets.critic.clone(), old.1);
    let (after, loss_after, _) = grad(nets.critic.clone().rescale_output(old, new), new.1);
    assert!(max_diff(&before.values, &after.values) < 1e-5);
    assert!(before.values.iter().any(|g| g.abs() > 1e-3));
    // The losses are `-mean(Q - mu)` in return units: they differ by the means' shift.
    assert!((loss_after - loss_before - (new.0 - old.0)).abs() < 1e-4);
    // Without the scale (the earlier build's normalised output) the gradients differ.
    let (unscaled, ..) = grad(nets.critic.clone().rescale_output(old, new), 1.0);
    assert!(max_diff(&before.values, &unscaled.values) > 1e-3);
}

/// `actor_bc_alpha`'s loss is TD3+BC's: `-alpha * mean Q / mean |Q| + mean (mu(s_E) -
/// a_E)^2` (Q in return units), its gradient that of the critic's term scaled by
/// `alpha / mean |Q|` plus the squared error's, and the error is reported.
#[test]
fn the_behavioural_cloning_term_is_td3_plus_bc_s_loss() {
    let dev = Default::default();
    let space = sam_core::Env::action_space(&PointEnv::new()).clone();
    let nets = SamNetworks::<B>::new(2, &space, &cfg(), &dev);
    let obs = [0.3f32, -0.2, 1.1, 0.4, -0.7, 0.05, 0.0, 2.0];
    let (e_obs, e_act) = (
        vec![0.5f32, 0.5, -1.0, 0.2, 0.1, -0.3],
        vec![0.4f32, -0.8, 0.0],
    );
    let scale = 2.5f32;
    let grad = |alpha: Option<f64>| {
        ActorGradient::<B, _, _> {
            actor: nets.actor.clone(),
            critic: QNetwork::from_inner(nets.critic.valid()),
            q_scale: scale,
            device: dev,
            bc: alpha.map(|alpha| BcRows {
                obs: e_obs.clone(),
                act: e_act.clone(),
                act_dim: 1,
                alpha,
            }),
        }
        .run(&obs, 2)
    };
    // By hand: Q(s, mu(s)) in return units on the four replay rows, the actor's error on
    // the three expert rows.
    let (actor, critic) = (nets.actor.valid(), nets.critic.valid());
    let o = tensor2::<<B as AutodiffBackend>::InnerBackend>(&obs, 2, &dev);
    let q: Vec<f32> = values(critic.actor_value(o.clone(), actor.act(o)))
        .iter()
        .map(|v| v * scale)
        .collect();
    let (q_mean, q_abs) = (
        q.iter().sum::<f32>() / 4.0,
        q.iter().map(|v| v.abs()).sum::<f32>() / 4.0,
    );
    let pred = values(actor.act(tensor2::<<B as AutodiffBackend>::InnerBackend>(
        &e_obs, 2, &dev,
    )));
    let err = pred
        .iter()
        .zip(&e_act)
        .map(|(p, a)| (p - a).powi(2))
        .sum::<f32>()
        / 3.0;
    let (g_q, loss_q, bc_q) = grad(None);
    assert!((loss_q + f64::from(q_mean)).abs() < 1e-5);
    assert_eq!(bc_q, 0.0);
    let alpha = 2.5;
    let (g1, loss1, bc1) = grad(Some(alpha));
    let (g0, loss0, bc0) = grad(Some(0.0));
    assert!(
        (bc1 - f64::from(err)).abs() < 1e-6 && bc1 > 1e-3,
        "{bc1} {err}"
    );
    assert_eq!(bc0, bc1);
    let want = -alpha * f64::from(q_mean / q_abs) + f64::from(err);
    assert!((loss1 - want).abs() < 1e-5, "{loss1} {want}");
    assert!((loss0 - f64::from(err)).abs() < 1e-6);
    // The gradient: the squared error's (alpha = 0) plus the critic's scaled by
    // alpha / mean |Q|.
    let lambda = alpha as f32 / q_abs;
    let want: Vec<f32> = g0
        .values
        .iter()
        .zip(&g_q.values)
        .map(|(b, q)| b + lambda * q)
        .collect();
    assert!(
        max_diff(&g1.values, &want) < 1e-5,
        "{}",
        max_diff(&g1.values, &want)
    );
    assert!(max_diff(&g0.values, &g_q.values) > 1e-3);
}

/// With `actor_bc_alpha` the learner draws expert rows for the actor, whose actions on the
/// expert's observations then approach the expert's faster than the critic alone moves
/// them; the term needs demonstrations and a valid alpha.
#[test]
fn the_behavioural_cloning_term_pulls_the_actor_towards_the_expert() {
    let c = SamConfig {
        workers: 1,
        actor_lr: 1e-2,
        ..cfg()
    };
    let bc = SamConfig {
        actor_bc_alpha: 0.1,
        ..c.clone()
    };
    let demos = expert();
    let (e_obs, e_act) = demos.flat_obs_actions();
    let error = |l: &SamLearner<B, Single, DeterministicActor<B>, TwinQ<B>>| {
        e_obs
            .chunks_exact(2)
            .zip(&e_act)
            .map(|(o, a)| f64::from((l.act_online(o)[0] - a).powi(2)))
            .sum::<f64>()
            / e_act.len() as f64
    };
    let start = error(&learner_after(&c, 0, 0.0));
    let plain = learner_after(&c, 8, 0.0);
    let cloned = learner_after(&bc, 8, 0.0);
    assert_eq!(plain.stats().bc_loss, 0.0);
    assert!(cloned.stats().bc_loss > 0.0);
    assert!(
        error(&cloned) < 0.5 * start && error(&cloned) < 0.5 * error(&plain),
        "start {start}, critic alone {}, with the term {}",
        error(&plain),
        error(&cloned)
    );
    let space = sam_core::Env::action_space(&PointEnv::new()).clone();
    let env_reward = SamConfig {
        reward_source: RewardSource::Environment,
        ..bc.clone()
    };
    let dev = Default::default();
    let nets = SamNetworks::<B>::new(2, &space, &env_reward, &dev);
    let err = SamLearner::new(nets, 2, &space, None, env_reward, Single, &dev)
        .err()
        .expect("no demonstrations to clone");
    assert!(err.to_string().contains("actor_bc_alpha"), "{err}");
    for alpha in [-1.0, f64::NAN] {
        let err = SamConfig {
            actor_bc_alpha: alpha,
            ..cfg()
        }
        .validate()
        .unwrap_err();
        assert!(err.to_string().contains("actor_bc_alpha"), "{err}");
    }
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// One learner over both collectors' stacked sub-batches equals two learner threads (one
/// collector each) averaging their gradients: the same parameters after a training step
/// (1 discriminator and 3 actor-critic updates, Pop-Art on), to float rounding.
#[test]
fn the_batched_learner_equals_averaged_per_worker_gradients() {
    let batched = trained(Single, 0..2, 1);
    let per_worker: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = ThreadGroup::new(2)
            .into_iter()
            .map(|g| {
                s.spawn(move || {
                    let r = g.rank();
                    trained(g, r..r + 1, 1)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    // The two threads hold identical replicas.
    assert_eq!(per_worker[0], per_worker[1]);
    let untrained = trained(Single, 0..2, 0);
    for (name, a, b, init) in [
        ("actor", &batched.0, &per_worker[0].0, &untrained.0),
        ("critic", &batched.1, &per_worker[0].1, &untrained.1),
        ("discriminator", &batched.2, &per_worker[0].2, &untrained.2),
    ] {
        let d = max_diff(a, b);
        assert!(d < 1e-6, "{name}: max difference {d}");
        // ... and the step did move them (Adam: ~lr per parameter).
        assert!(max_diff(a, init) > 1e-5, "{name} unchanged");
    }
}

/// `rescore_rewards = false`: the rows a rollout stores get the discriminator's reward of
/// that moment, and keep it through later discriminator updates; with re-scoring the
/// targets use the current discriminator's rewards instead.
#[test]
fn stored_rewards_are_scored_at_collection_and_kept() {
    let dev = Default::default();
    let c = SamConfig {
        rescore_rewards: false,
        ..cfg()
    };
    let (mut learner, mut collectors) = started(&c);
    learner.collect(&mut collectors).unwrap();
    // What the discriminator of collection time gives the stored rows.
    let score_now = |l: &SamLearner<B, Single>, col: &Collector<_, _>| {
        let slots: Vec<usize> = (0..col.replay.buffer().len()).collect();
        let rows = col.replay.buffer().gather(&slots, None).unwrap();
        score_rows(
            &l.reward.scorer(),
            (&rows.obs, &rows.actions, &rows.next_obs),
            &rows.rewards,
            &dev,
        )
        .unwrap()
    };
    let at_collection: Vec<Vec<f32>> = collectors
        .iter()
        .map(|col| score_now(&learner, col))
        .collect();
    for (col, want) in collectors.iter().zip(&at_collection) {
        assert_eq!(col.replay.buffer().len(), c.rollout_steps);
        assert_eq!(&col.stored_rewards(), want);
    }
    for _ in 0..3 {
        learner.train_step(&mut collectors).unwrap();
    }
    for (col, want) in collectors.iter().zip(&at_collection) {
        assert_eq!(&col.stored_rewards(), want, "stored rewards kept");
        let now = score_now(&learner, col);
        assert!(max_diff(&now, want) > 1e-6, "the discriminator did move");
    }
    // The next rollout's rows are scored by the discriminator of their collection.
    learner.collect(&mut collectors).unwrap();
    for col in &collectors {
        let stored = col.stored_rewards();
        let now = score_now(&learner, col);
        let n = c.rollout_steps;
        assert_eq!(stored[n..], now[n..]);
    }
}
