//! Building blocks against hand-computed values and finite differences.

use burn::backend::{Autodiff, NdArray};
use burn::module::AutodiffModule;
use burn::tensor::{Tensor, TensorData};
use sam_algos::adversarial::*;
use sam_algos::nn::*;
use sam_algos::noise::*;
use sam_algos::normalize::*;
use sam_algos::optim::*;

type B = NdArray<f32>;
type AD = Autodiff<NdArray<f32>>;

fn t2<BB: burn::tensor::backend::Backend>(v: &[f32], cols: usize) -> Tensor<BB, 2> {
    Tensor::from_data(
        TensorData::new(v.to_vec(), [v.len() / cols, cols]),
        &Default::default(),
    )
}

fn params(m: &Mlp<B>) -> Vec<f32> {
    m.layers
        .iter()
        .flat_map(|l| {
            let mut v = values(l.weight.val());
            v.extend(values(l.bias.as_ref().unwrap().val().unsqueeze_dim::<2>(0)));
            v
        })
        .collect()
}

#[test]
fn polyak_blends_parameters() {
    let dev = Default::default();
    let mut rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(12);
    let online: Mlp<AD> = MlpConfig::new(3, vec![4], 2).init_with_rng(&dev, &mut rng);
    let other: Mlp<AD> = MlpConfig::new(3, vec![4], 2).init_with_rng(&dev, &mut rng);
    let target = other.valid();
    let before = params(&target);
    let src = params(&online.valid());
    let mixed = polyak_update::<AD, _>(target.clone(), &online, 0.25);
    for ((m, b), s) in params(&mixed).iter().zip(&before).zip(&src) {
        assert!((m - (0.75 * b + 0.25 * s)).abs() < 1e-6);
    }
    let copied = polyak_update::<AD, _>(target, &online, 1.0);
    assert_eq!(params(&copied), src);
}

#[test]
fn deterministic_policy_gradient_climbs_a_fixed_critic() {
    use burn::optim::{GradientsParams, Optimizer};
    use sam_core::BoxSpace;
    let dev = Default::default();
    let space = BoxSpace::new(vec![-1.0], vec![1.0]).unwrap();
    let mut init_rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(11);
    let mut actor = DeterministicActor::<AD>::with_rng(
        2,
        &space,
        &[16, 16],
        Activation::Relu,
        false,
        Init::Default,
        &dev,
        &mut init_rng,
    );
    // Critic fitted to Q(s, a) = -(a - 0.5)^2 by regression first.
    let mut q = QNetwork::<AD>::with_rng(
        2,
        1,
        &[32, 32],
        Activation::Relu,
        false,
        Init::Default,
        &dev,
        &mut init_rng,
    );
    let mut qopt = adam::<AD, QNetwork<AD>>();
    let mut rng_state = 1u64;
    let mut rnd = move || {
        rng_state = rng_state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((rng_state >> 33) as f32 / (1u64 << 31) as f32) * 2.0 - 1.0
    };
    for _ in 0..1500 {
        let obs: Vec<f32> = (0..64 * 2).map(|_| rnd()).collect();
        let act: Vec<f32> = (0..64).map(|_| rnd()).collect();
        let y: Vec<f32> = act.iter().map(|a| -(a - 0.5) * (a - 0.5)).collect();
        let pred = q.forward(t2(&obs, 2), t2(&act, 1));
        let loss = (pred - t2::<AD>(&y, 1)).powi_scalar(2).mean();
        let g = GradientsParams::from_grads(loss.backward(), &q);
        q = qopt.step(1e-3, q, g);
    }
    let mut aopt = adam::<AD, DeterministicActor<AD>>();
    for _ in 0..300 {
        let obs: Vec<f32> = (0..64 * 2).map(|_| rnd()).collect();
        let o = t2::<AD>(&obs, 2);
        let loss = -q.forward(o.clone(), actor.forward(o)).mean();
        let g = GradientsParams::from_grads(loss.backward(), &actor);
        actor = aopt.step(1e-3, actor, g);
    }
    let a = values(actor.valid().forward(t2(&[0.1, -0.3, 0.7, 0.2], 2)));
    for x in a {
        assert!(
            (x - 0.5).abs() < 0.1,
            "actor should move to the critic's argmax 0.5, got {x}"
        );
    }
}

/// A small layer-norm network from its own generator: burn's backend seed is process-global,
/// and the tests of this file run in parallel threads.
fn mlp_ln(seed: u64) -> Mlp<AD> {
    use rand::SeedableRng;
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    MlpConfig::new(4, vec![6, 5], 1)
        .with_activation(Activation::LeakyRelu(0.2))
        .with_layer_norm(true)
        .init_with_rng(&Default::default(), &mut rng)
}

#[test]
fn explicit_input_gradient_matches_autodiff_and_finite_differences() {
    let net = mlp_ln(3);
    let x: Vec<f32> = vec![0.3, -1.2, 0.8, 0.05, -0.4, 0.9, 1.5, -0.7];
    // burn's own input gradient.
    let xt = t2::<AD>(&x, 4).require_grad();
    let y = net.forward(xt.clone());
    let grads = y.sum().backward();
    let auto = values(xt.grad(&grads).unwrap());
    // Ours, as tensor ops.
    let (y, trace) = net.forward_trace(t2::<AD>(&x, 4));
    let ours = values(net.input_gradient(&trace, y.ones_like()));
    // Central finite differences on the inner backend in f64 precision of the input.
    let inner = net.valid();
    let f = |v: &[f32]| -> f64 {
        values(inner.forward(t2::<B>(v, 4)))
            .iter()
            .map(|&a| f64::from(a))
            .sum()
    };
    for i in 0..x.len() {
        assert!(
            (ours[i] - auto[i]).abs() < 1e-5,
            "input {i}: ours {} autodiff {}",
            ours[i],
            auto[i]
        );
        let h = 1e-2f32;
        let (mut p, mut m) = (x.clone(), x.clone());
        p[i] += h;
        m[i] -= h;
        let fd = (f(&p) - f(&m)) / (2.0 * f64::from(h));
        assert!(
            (f64::from(ours[i]) - fd).abs() < 2e-3,
            "input {i}: ours {} fd {fd}",
            ours[i]
        );
    }
}

#[test]
fn gradient_penalty_parameter_gradients_match_finite_differences() {
    use burn::module::Param;
    use burn::optim::GradientsParams;
    let net = mlp_ln(5);
    let x: Vec<f32> = vec![
        0.3, -1.2, 0.8, 0.05, -0.4, 0.9, 1.5, -0.7, 0.2, 0.1, -0.3, 0.6,
    ];
    for norm in [GpNorm::PerSample, GpNorm::Batch] {
        let gp = gradient_penalty(&net, t2::<AD>(&x, 4), norm, 10.0);
        let grads = GradientsParams::from_grads(gp.backward(), &net);
        let w = net.layers[0].weight.val();
        let g: Vec<f32> = values(grads.get::<B, 2>(net.layers[0].weight.id).unwrap());
        let w0 = values(w.clone().inner());
        let eval = |wv: Vec<f32>| -> f64 {
            let mut n2 = net.valid();
            n2.layers[0].weight = Param::from_tensor(t2::<B>(&wv, 6));
            f64::from(
                values(gradient_penalty(&n2, t2::<B>(&x, 4), norm, 10.0).unsqueeze_dim::<2>(0))[0],
            )
        };
        for k in [0usize, 5, 11, 17, 23] {
            let h = 1e-2f32;
            let (mut p, mut m) = (w0.clone(), w0.clone());
            p[k] += h;
            m[k] -= h;
            let fd = (eval(p) - eval(m)) / (2.0 * f64::from(h));
            let tol = 2e-2 * fd.abs().max(1.0);
            assert!(
                (f64::from(g[k]) - fd).abs() < tol,
                "{norm:?} weight {k}: analytic {} fd {fd}",
                g[k]
            );
        }
    }
}

#[test]
fn gradient_penalty_is_zero_for_unit_slope_and_hand_computed_otherwise() {
    use burn::module::Param;
    // D(x) = w . x + b with ||w|| = 2 everywhere: per-sample penalty = coef * (2 - 1)^2.
    let dev = Default::default();
    let mut net: Mlp<B> = MlpConfig::new(2, vec![], 1)
        .with_activation(Activation::Identity)
        .init(&dev);
    net.layers[0].weight = Param::from_tensor(t2::<B>(&[1.2, 1.6], 1));
    let x = t2::<B>(&[0.0, 1.0, 5.0, -3.0], 2);
    let p =
        values(gradient_penalty(&net, x.clone(), GpNorm::PerSample, 10.0).unsqueeze_dim::<2>(0))[0];
    assert!((p - 10.0).abs() < 1e-4, "{p}");
    // Batch norm: gradient matrix [[1.2, 1.6], [1.2, 1.6]] has Frobenius norm 2 sqrt(2).
    let p = values(gradient_penalty(&net, x.clone(), GpNorm::Batch, 10.0).unsqueeze_dim::<2>(0))[0];
    let want = 10.0 * (2.0 * 2f32.sqrt() - 1.0).powi(2);
    assert!((p - want).abs() < 1e-3, "{p} vs {want}");
    // Weighted (rows of weight 0 left out): the batch norm over the first row's gradient alone
    // is ||(1.2, 1.6)|| = 2; with every row left out the per-sample penalty is 0.
    use sam_algos::adversarial::gradient_penalty_weighted;
    let pw = |norm, w: &[f32]| {
        values(
            gradient_penalty_weighted(&net, x.clone(), norm, 10.0, 1, Some(w))
                .unsqueeze_dim::<2>(0),
        )[0]
    };
    assert!((pw(GpNorm::Batch, &[1.0, 0.0]) - 10.0).abs() < 1e-4);
    assert!((pw(GpNorm::Batch, &[1.0, 1.0]) - want).abs() < 1e-3);
    assert!((pw(GpNorm::PerSample, &[0.0, 1.0]) - 10.0).abs() < 1e-4);
    assert_eq!(pw(GpNorm::PerSample, &[0.0, 0.0]), 0.0);
    net.layers[0].weight = Param::from_tensor(t2::<B>(&[0.6, 0.8], 1));
    let p = values(gradient_penalty(&net, x, GpNorm::PerSample, 10.0).unsqueeze_dim::<2>(0))[0];
    assert!(p.abs() < 1e-6, "{p}");
}

#[test]
fn pop_art_rescaling_preserves_outputs() {
    let net = mlp_ln(7).valid();
    let x = t2::<B>(&[0.3, -1.2, 0.8, 0.05, -0.4, 0.9, 1.5, -0.7], 4);
    let mut popart = PopArt::default();
    popart.update(&[1.0, 3.0, 5.0]);
    let before_stats = popart.mean_std();
    let before: Vec<f32> = popart.denormalize(&values(net.forward(x.clone())));
    let (old, new) = popart.update(&[50.0, 70.0, -20.0, 100.0]);
    assert_eq!(old, before_stats);
    assert_ne!(old, new);
    let rescaled = PopArt::rescale(net, old, new);
    let after = popart.denormalize(&values(rescaled.forward(x)));
    for (a, b) in after.iter().zip(&before) {
        assert!((a - b).abs() <= 1e-5 * b.abs().max(1.0), "{a} vs {b}");
    }
    // Hand check of the statistics: 7 targets, mean 209/7.
    let (mu, _) = new;
    assert!((mu - 209.0 / 7.0).abs() < 1e-9);
}

#[test]
fn flat_grads_round_trip_and_global_norm_clipping() {
    use burn::optim::GradientsParams;
    let net = mlp_ln(9);
    let loss = net.forward(t2::<AD>(&[0.1, 0.2, 0.3, 0.4], 4)).sum();
    let grads = GradientsParams::from_grads(loss.backward(), &net);
    let flat = FlatGrads::from_grads::<AD, _>(&net, &grads);
    let back = FlatGrads::from_grads::<AD, _>(&net, &flat.to_params::<AD>(&Default::default()));
    assert_eq!(flat, back, "flatten -> register -> flatten is exact");
    let mut clipped = flat.clone();
    let norm = clipped.clip_global_norm(0.5);
    assert!((norm - flat.norm()).abs() < 1e-12);
    if norm > 0.5 {
        assert!((clipped.norm() - 0.5).abs() < 1e-5);
        let r = clipped.values[0] / flat.values[0];
        assert!((f64::from(r) - 0.5 / norm).abs() < 1e-5);
    }
}

#[test]
fn noise_processes() {
    use rand::{SeedableRng, rngs::StdRng};
    let mut p = AdaptiveParamNoise::new(0.1, 0.2);
    p.adapt(0.5);
    assert!((p.std - 0.1 / 1.01).abs() < 1e-12);
    p.adapt(0.1);
    assert!((p.std - 0.1).abs() < 1e-12);
    assert!((AdaptiveParamNoise::distance(&[1.0, 2.0], &[1.0, 0.0]) - 2f64.sqrt()).abs() < 1e-12);
    let net = mlp_ln(2).valid();
    let mut rng = StdRng::seed_from_u64(0);
    let noisy = p.perturb(&net, &mut rng);
    let (a, b) = (params(&net), params(&noisy));
    let diff: Vec<f32> = a.iter().zip(&b).map(|(x, y)| y - x).collect();
    let sd = (diff.iter().map(|d| d * d).sum::<f32>() / diff.len() as f32).sqrt();
    assert!((sd - 0.1).abs() < 0.03, "perturbation std {sd}");
    assert_eq!(
        values(net.norms[0].gamma.val().unsqueeze_dim::<2>(0)),
        values(noisy.norms[0].gamma.val().unsqueeze_dim::<2>(0))
    );
    // OU: mean reversion of the state without noise.
    let mut ou = OuNoise::new(1, 0.0, 0.15, 0.01);
    let mut a = [0.0f32];
    ou.apply(&mut a, &mut rng);
    assert_eq!(ou.state(), &[0.0]);
}

#[test]
fn weight_decay_reaches_hidden_weights_only() {
    use burn::optim::GradientsParams;
    let net = mlp_ln(4);
    let loss = net.hidden_weight_l2() * 1e-3;
    let grads = GradientsParams::from_grads(loss.backward(), &net);
    for (k, layer) in net.layers.iter().enumerate() {
        let g = grads.get::<B, 2>(layer.weight.id);
        if k < net.depth() {
            let (g, w) = (values(g.unwrap()), values(layer.weight.val().inner()));
            for (a, b) in g.iter().zip(&w) {
                assert!((a - 1e-3 * b).abs() < 1e-9);
            }
        } else {
            assert!(g.is_none(), "the output layer is not decayed");
        }
        assert!(
            grads.get::<B, 1>(layer.bias.as_ref().unwrap().id).is_none(),
            "biases are not decayed"
        );
    }
    assert_eq!(net.hidden_weight_ids().len(), 2);
}

#[test]
fn clipped_step_moves_by_the_clipped_gradient() {
    use burn::module::AutodiffModule;
    use burn::optim::{GradientsParams, SgdConfig};
    // No layer norm, so that `params` covers every parameter.
    let mut rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(13);
    let net: Mlp<AD> =
        MlpConfig::new(4, vec![6, 5], 1).init_with_rng(&Default::default(), &mut rng);
    let before = params(&net.valid());
    let loss = net.forward(t2::<AD>(&[1.0, 2.0, 3.0, 4.0], 4)).sum() * 100.0;
    let grads = GradientsParams::from_grads(loss.backward(), &net);
    let flat = FlatGrads::from_grads::<AD, _>(&net, &grads);
    let mut sgd = SgdConfig::new().init();
    let (after, norm) = step_clipped(&mut sgd, 0.1, net, &grads, 1.0, &Default::default());
    assert!((norm - flat.norm()).abs() < 1e-9 && norm > 1.0);
    let moved: f64 = params(&after.valid())
        .iter()
        .zip(&before)
        .map(|(a, b)| f64::from(a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    // SGD with lr 0.1 on a gradient of global norm 1 moves the parameters by exactly 0.1.
    assert!((moved - 0.1).abs() < 1e-4, "moved {moved}");
}

#[test]
fn a_fresh_network_and_its_clones_are_the_same_network() {
    // burn's initialisers are lazy; a clone taken before first use must not draw anew.
    let dev = Default::default();
    for init in [Init::Default, Init::HeNormal, Init::XavierUniform] {
        let net: Mlp<B> = MlpConfig::new(3, vec![5, 4], 2)
            .with_layer_norm(true)
            .with_init(init)
            .init(&dev);
        let copy = net.clone();
        assert_eq!(params(&net), params(&copy), "{init:?}");
    }
    let space = sam_core::BoxSpace::new(vec![-2.0, -0.5], vec![2.0, 0.5]).unwrap();
    let actor: DeterministicActor<B> =
        DeterministicActor::new(3, &space, &[8], Activation::Relu, true, Init::Default, &dev);
    let target = actor.clone();
    let obs = t2::<B>(&[0.3, -1.0, 2.0, 1.5, 0.0, -0.7], 3);
    assert_eq!(
        values(actor.forward(obs.clone())),
        values(target.forward(obs))
    );
}
