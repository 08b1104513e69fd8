//! Tests of the discriminator: absorbing states, checkpoint files, training steps.

use super::network::add_instance_noise;
use super::*;
use crate::CpuAutodiff;
use crate::absorbing::{absorbing_state, widen};
use rand::SeedableRng;

/// The absorbing state only ever appears among the policy's rows, so the discriminator
/// learns that it is not the expert's: its logit falls below every real row's, for each of
/// five initialisations (-2.8 to -4.1 measured, against -1.7 to -0.6 for the policy-like
/// row), because the gradient penalty leaves out the interpolates with it; with them, seed
/// 0 gives -0.34, above the policy-like row's -1.48.
#[test]
fn the_discriminator_learns_that_the_absorbing_state_is_not_the_experts() {
    for seed in 0..5 {
        let r = absorbing_logits(seed);
        assert!(r[0] < r[1] && r[0] < r[2], "seed {seed}: {r:?}");
        assert!(r[0] < -2.5, "seed {seed}: {r:?}");
    }
}

/// The discriminator's checkpoint files hold its input statistics: a fresh discriminator
/// loading them gets both normalisers back exactly; without the statistics file (a
/// checkpoint of the format before it) the caller's `legacy` statistics are used, and
/// with neither, or with statistics of other dimensions, loading fails with a message.
#[test]
fn checkpoint_files_restore_the_statistics_or_fall_back_to_the_state_files() {
    use crate::records::{FileEntry, fnv1a};
    let dev = Default::default();
    let dir = std::env::temp_dir().join(format!("sam-disc-files-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let make = || {
        Discriminator::<CpuAutodiff>::new(3, 2, &[8], 0.1, true, RewardKind::Saturating, true, &dev)
            .with_action_normalization(true)
    };
    let mut d = make();
    d.obs_norm.update(&[1.0, 2.0, 3.0, -1.0, 0.5, 7.0]);
    d.act_norm
        .as_mut()
        .unwrap()
        .update(&[0.25, -0.5, 0.75, 1.0]);
    d.save_state(&StateWriter::new(&dir, "x-")).unwrap();
    let entry = |name: &str| {
        let bytes = std::fs::read(dir.join(name)).unwrap();
        FileEntry {
            name: name.into(),
            bytes: bytes.len() as u64,
            fnv1a: fnv1a(&bytes),
        }
    };
    let all: Vec<FileEntry> = ["x-disc.mpk", "x-disc_opt.mpk", "x-disc_norms.msgpack"]
        .iter()
        .map(|n| entry(n))
        .collect();
    let mut e = make();
    e.load_state(
        &DiscNorms::migrate(None, StateReader::new(&dir, "x-", &all)).unwrap(),
        &dev,
    )
    .unwrap();
    assert_eq!(e.obs_norm, d.obs_norm);
    assert_eq!(e.act_norm, d.act_norm);
    assert_eq!(e.obs_norm.stats.count(), 2.0);
    // The statistics file wins over legacy statistics when both exist.
    let mut other = ObsNormalizer::new(3);
    other.update(&[9.0, 9.0, 9.0]);
    let legacy = || DiscNorms {
        obs: other.clone(),
        act: None,
    };
    let mut e = make();
    e.load_state(
        &DiscNorms::migrate(Some(legacy()), StateReader::new(&dir, "x-", &all)).unwrap(),
        &dev,
    )
    .unwrap();
    assert_eq!(e.obs_norm, d.obs_norm);
    // An older checkpoint: no statistics file, the state file's statistics instead (no
    // action statistics in it: they start afresh).
    let old = &all[..2];
    let mut e = make();
    e.load_state(
        &DiscNorms::migrate(Some(legacy()), StateReader::new(&dir, "x-", old)).unwrap(),
        &dev,
    )
    .unwrap();
    assert_eq!(e.obs_norm, other);
    assert_eq!(e.act_norm, Some(ObsNormalizer::new(2)));
    let err = make()
        .load_state(
            &DiscNorms::migrate(None, StateReader::new(&dir, "x-", old)).unwrap(),
            &dev,
        )
        .unwrap_err();
    assert!(
        err.to_string().contains("neither in this file nor"),
        "{err}"
    );
    let wide = DiscNorms {
        obs: ObsNormalizer::new(4),
        act: None,
    };
    let err = make()
        .load_state(
            &DiscNorms::migrate(Some(wide), StateReader::new(&dir, "x-", old)).unwrap(),
            &dev,
        )
        .unwrap_err();
    assert!(
        err.to_string()
            .contains("of 4 observation dimensions, expected 3 and 2"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// With action normalisation the network sees each action as `(a - mean) / std` over the
/// policy and expert actions of the steps so far, beside the normalised observation, and the
/// scorer the same rows; without it the raw action. Hand-computed: observations {0, 2, 1,
/// 1} (mean 1, variance 0.5), actions {1, -1, 0.2, 0.2} (mean 0.1, variance 0.51), so the
/// row (2, 0.6) enters as (1 / sqrt(0.5), 0.5 / sqrt(0.51)).
#[test]
fn action_normalisation_feeds_standardised_actions_to_the_network_and_the_scorer() {
    let dev = Default::default();
    let training = DiscTraining {
        lr: 1e-3,
        label_smoothing: false,
        gp_coef: 10.0,
        entropy_coef: 0.0,
        input_noise: 0.0,
        gp_norm: GpNorm::PerSample,
        clip_norm: 5.0,
    };
    for on in [false, true] {
        let net = MlpConfig::new(2, vec![8], 1)
            .init_with_rng(&dev, &mut rand::rngs::StdRng::seed_from_u64(1));
        let mut d = Discriminator::<CpuAutodiff>::from_net(net, 1, 1, RewardKind::Logit, true)
            .with_action_normalization(on);
        let mut rng = rand::rngs::StdRng::seed_from_u64(0);
        let policy: (&[f32], &[f32]) = (&[0.0, 2.0], &[1.0, -1.0]);
        let expert: (&[f32], &[f32]) = (&[1.0, 1.0], &[0.2, 0.2]);
        step_one_part(&mut d, &training, 0, policy, expert, &mut rng);
        let x = d.inputs(&[2.0], &[0.6]);
        let want_act = if on {
            (0.5 / 0.51f64.sqrt()) as f32
        } else {
            0.6
        };
        assert!((x[0] - 0.5f32.sqrt().recip()).abs() < 1e-6, "{on}: {x:?}");
        assert!((x[1] - want_act).abs() < 1e-6, "{on}: {x:?}");
        if on {
            let stats = &d.act_norm.as_ref().unwrap().stats;
            assert_eq!(stats.count(), 4.0);
            assert!((stats.mean()[0] - 0.1).abs() < 1e-7);
            assert!((stats.var()[0] - 0.51).abs() < 1e-7);
        } else {
            assert!(d.act_norm.is_none());
        }
        let logit = values(d.net.valid().forward(tensor2(&x, 2, &dev)));
        assert_eq!(d.rewards(&[2.0], &[0.6], &dev), logit, "{on}");
    }
}

/// The logits at `s_a`, an expert-like row and a policy-like row after 1 500 steps.
fn absorbing_logits(seed: u64) -> Vec<f32> {
    let dev = Default::default();
    let net = MlpConfig::new(4, vec![32, 32], 1)
        .with_activation(Activation::LeakyRelu(0.1))
        .with_layer_norm(true)
        .with_init(Init::HeNormal)
        .init_with_rng(&dev, &mut rand::rngs::StdRng::seed_from_u64(seed));
    let mut d = Discriminator::<CpuAutodiff>::from_net(net, 3, 1, RewardKind::Logit, true)
        .with_absorbing_states(true);
    let mut rng = rand::rngs::StdRng::seed_from_u64(0);
    let training = DiscTraining {
        lr: 1e-3,
        label_smoothing: true,
        gp_coef: 10.0,
        entropy_coef: 0.0,
        input_noise: 0.0,
        gp_norm: GpNorm::PerSample,
        clip_norm: 5.0,
    };
    let s_a = absorbing_state(2);
    for step in 0..1500 {
        // Expert near the origin with small actions; policy spread out, a quarter absorbing.
        let (mut po, mut pa, mut eo, mut ea) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for i in 0..32 {
            if i % 4 == 0 {
                po.extend_from_slice(&s_a);
                pa.push(0.0);
            } else {
                po.extend(widen(
                    &[rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)],
                    2,
                ));
                pa.push(rng.random_range(-1.0..1.0));
            }
            eo.extend(widen(
                &[rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1)],
                2,
            ));
            ea.push(rng.random_range(-0.1..0.1));
        }
        step_one_part(&mut d, &training, step, (&po, &pa), (&eo, &ea), &mut rng);
    }
    d.rewards(
        &[s_a.clone(), widen(&[0.05, -0.05], 2), widen(&[0.9, 0.9], 2)].concat(),
        &[0.0, 0.0, 0.9],
        &dev,
    )
}

/// The loss and the bonus against the formulas written out in f64, the entropy from `D`
/// itself (`-D ln D - (1 - D) ln(1 - D)`), not from the logit form the code uses.
#[test]
fn the_discriminator_loss_and_its_entropy_bonus_equal_the_formulas() {
    type B = burn::backend::NdArray<f32>;
    let dev = Default::default();
    let (le, lp, y) = ([0.0f32, 2.0], [-1.0f32, 1.5], [1.0f32, 0.8]);
    let sp = |x: f64| (1.0 + x.exp()).ln();
    let loss_e = le
        .iter()
        .zip(&y)
        .map(|(&l, &y)| f64::from(y) * sp(-f64::from(l)) + (1.0 - f64::from(y)) * sp(f64::from(l)))
        .sum::<f64>()
        / 2.0;
    let loss_p = lp.iter().map(|&l| sp(f64::from(l))).sum::<f64>() / 2.0;
    let h = |l: f32| {
        let d = 1.0 / (1.0 + (-f64::from(l)).exp());
        -d * d.ln() - (1.0 - d) * (1.0 - d).ln()
    };
    let entropy = le.iter().chain(&lp).map(|&l| h(l)).sum::<f64>() / 4.0;
    let t = |v: &[f32]| tensor2::<B>(v, 1, &dev);
    let (loss, bonus) = discriminator_loss(t(&le), t(&lp), t(&y), 0.5);
    let (loss, bonus) = (values(loss)[0], values(bonus.unwrap())[0]);
    assert!((f64::from(loss) - (loss_e + loss_p)).abs() < 1e-6, "{loss}");
    assert!((f64::from(bonus) - 0.5 * entropy).abs() < 1e-6, "{bonus}");
    // H(0) = ln 2: at D = 1/2 the bonus is largest.
    assert!((h(0.0) - std::f64::consts::LN_2).abs() < 1e-12);
    let (_, none) = discriminator_loss(t(&le), t(&lp), t(&y), 0.0);
    assert!(none.is_none());
}

/// With the entropy bonus the discriminator stays less certain on two sets it can tell
/// apart: the gap `D(expert) - D(policy)` after 400 updates shrinks as the weight grows
/// (measured 0.998, 0.994, 0.806 for weights 0, 0.3, 1). On a row it tells apart, the
/// loss `-ln D - c H(D)` is smallest at a logit `l = 1 / (c D)`: about 1.3 (`D = 0.78`) for
/// `c = 1`, 3.4 (`D = 0.97`) for `c = 0.3`, which 400 updates do not reach yet.
#[test]
fn the_entropy_bonus_keeps_the_discriminator_from_certainty() {
    let gaps: Vec<f64> = [0.0, 0.3, 1.0]
        .iter()
        .map(|&c| separation(c, 0.0).0)
        .collect();
    assert!(gaps[0] > 0.99, "{gaps:?}");
    assert!(gaps[1] < gaps[0] && gaps[2] < gaps[1] - 0.1, "{gaps:?}");
    assert!(gaps[2] > 0.5, "{gaps:?}");
}

/// Instance noise blurs the two sets the discriminator trains on, so on the clean rows it
/// is less certain: the gap `D(expert) - D(policy)` after 400 updates falls as the noise
/// grows (the sets' centres are about 1.9 standard deviations apart in each of their 3
/// columns; gaps measured 0.998, 0.986, 0.861 for `sd` 0, 1, 2), and the last update's
/// statistics, taken on the noisy rows it trained on, show the overlap (0.50 for `sd = 2`).
#[test]
fn instance_noise_keeps_the_discriminator_from_certainty() {
    let gaps: Vec<(f64, f64)> = [0.0, 1.0, 2.0]
        .iter()
        .map(|&sd| separation(0.0, sd))
        .collect();
    assert!(gaps[0].0 > 0.99, "{gaps:?}");
    assert!(
        gaps[1].0 < gaps[0].0 && gaps[2].0 < gaps[1].0 - 0.1,
        "{gaps:?}"
    );
    assert!(gaps[2].0 > 0.5 && gaps[2].0 < 0.95, "{gaps:?}");
    // On the noisy rows the last update saw, the sets overlap more than on clean ones.
    assert!(gaps[2].1 < gaps[2].0 - 0.2, "{gaps:?}");
}

/// Instance noise leaves the absorbing indicator and absorbing rows as they are and adds
/// `N(0, sd^2)` to every other entry.
#[test]
fn instance_noise_spares_the_absorbing_indicator_and_rows() {
    // Rows of 2 observation columns + indicator, then 1 action column; row 1 absorbing.
    let rows = 2_000;
    let mut x = Vec::new();
    for r in 0..rows {
        if r % 2 == 1 {
            x.extend([0.0, 0.0, 1.0, 0.0]);
        } else {
            x.extend([1.0, -1.0, 0.0, 0.5]);
        }
    }
    let clean = x.clone();
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    add_instance_noise(&mut x, 4, 3, true, 0.3, &mut rng);
    let mut sq = 0.0f64;
    for (r, (row, c)) in x.chunks_exact(4).zip(clean.chunks_exact(4)).enumerate() {
        if r % 2 == 1 {
            assert_eq!(row, c, "absorbing row {r}");
        } else {
            assert_eq!(row[2], 0.0, "indicator of row {r}");
            for k in [0, 1, 3] {
                assert_ne!(row[k], c[k]);
                sq += f64::from(row[k] - c[k]).powi(2);
            }
        }
    }
    let sd = (sq / (3.0 * rows as f64 / 2.0)).sqrt();
    assert!((sd - 0.3).abs() < 0.015, "{sd}");
    // Without absorbing states every entry is noised.
    let mut y = clean.clone();
    add_instance_noise(&mut y, 4, 3, false, 0.3, &mut rng);
    assert!(y.iter().zip(&clean).all(|(a, b)| a != b));
}

/// `(D(expert) - D(policy))` on clean rows after 400 updates on separable sets, and the
/// same gap in the last update's statistics (on the rows it trained on).
fn separation(entropy_coef: f64, input_noise: f64) -> (f64, f64) {
    let dev = Default::default();
    let net = MlpConfig::new(3, vec![32, 32], 1)
        .with_activation(Activation::LeakyRelu(0.2))
        .with_layer_norm(true)
        .init_with_rng(&dev, &mut rand::rngs::StdRng::seed_from_u64(3));
    let mut d = Discriminator::<CpuAutodiff>::from_net(net, 2, 1, RewardKind::Saturating, true);
    let mut rng = rand::rngs::StdRng::seed_from_u64(0);
    let training = DiscTraining {
        lr: 1e-3,
        label_smoothing: false,
        gp_coef: 0.0,
        entropy_coef,
        input_noise,
        gp_norm: GpNorm::PerSample,
        clip_norm: 5.0,
    };
    // 32 rows of 2 observation and 1 action columns, uniform within 0.5 of `centre`.
    let draw = |centre: f32, rng: &mut rand::rngs::StdRng| -> (Vec<f32>, Vec<f32>) {
        let (mut obs, mut act) = (Vec::new(), Vec::new());
        for _ in 0..32 {
            obs.extend((0..2).map(|_| centre + rng.random_range(-0.5..0.5)));
            act.push(centre + rng.random_range(-0.5..0.5));
        }
        (obs, act)
    };
    let mut last = DiscStats::default();
    for step in 0..400 {
        let (eo, ea) = draw(1.0, &mut rng);
        let (po, pa) = draw(-1.0, &mut rng);
        last = step_one_part(&mut d, &training, step, (&po, &pa), (&eo, &ea), &mut rng);
    }
    let (eo, ea) = draw(1.0, &mut rng);
    let (po, pa) = draw(-1.0, &mut rng);
    let scorer = d.scorer();
    let dev = Default::default();
    // The saturating reward is -ln(1 - D), so D = 1 - exp(-r).
    let d_of = |obs: &[f32], act: &[f32]| {
        let r = scorer.rewards(obs, act, &dev);
        mean(&r.iter().map(|&r| 1.0 - (-r).exp()).collect::<Vec<_>>())
    };
    (
        d_of(&eo, &ea) - d_of(&po, &pa),
        last.d_expert - last.d_policy,
    )
}

/// One [`Discriminator::step`] on a single part: policy rows `(obs, act)`, expert rows
/// `(obs, act)`.
fn step_one_part(
    d: &mut Discriminator<CpuAutodiff>,
    training: &DiscTraining,
    step: usize,
    policy: (&[f32], &[f32]),
    expert: (&[f32], &[f32]),
    rng: &mut rand::rngs::StdRng,
) -> DiscStats {
    let mut parts = [DiscPart {
        policy_obs: policy.0,
        policy_act: policy.1,
        expert_obs: expert.0,
        expert_act: expert.1,
        rng,
    }];
    d.step(
        &mut parts,
        training,
        &crate::parallel::Single,
        step,
        &Default::default(),
    )
    .unwrap()
}
