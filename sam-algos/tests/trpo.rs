//! TRPO's pieces against exact references: Fisher-vector products against a dense Fisher
//! matrix built from per-sample Jacobians and against finite differences of the KL gradient;
//! the forward-mode pass against finite differences; conjugate gradient and the line search on
//! hand-solved cases; a real TRPO step stays inside the trust region.

use burn::module::AutodiffModule;
use burn::optim::GradientsParams;
use burn::tensor::Tensor;
use rand::{Rng, SeedableRng, rngs::StdRng};
use sam_algos::adversarial::RewardSource;
use sam_algos::gail::trpo::{
    FisherPoint, backtracking_line_search, conjugate_gradient, fisher_vector_product,
    trust_region_step,
};
use sam_algos::gail::{GailWorker, PolicyOptimizer};
use sam_algos::nn::{Activation, GaussianPolicy, MlpConfig, tensor2, values};
use sam_algos::optim::{FlatGrads, ParamLayout, flat_params, set_flat_params};
use sam_algos::parallel::Single;
use sam_algos::{CpuAutodiff, GailConfig};
use sam_core::{BoxSpace, StochasticPolicy};
use sam_data::{RolloutBuffer, RolloutStep};

type B = CpuAutodiff;
type I = sam_algos::Cpu;

fn tiny_policy(rng: &mut StdRng) -> GaussianPolicy<B> {
    let cfg = GaussianPolicy::<B>::config(3, 2, &[4], Activation::Tanh)
        .with_output_init(Some(sam_algos::nn::Init::Orthogonal(1.0)));
    let mut p = GaussianPolicy::<B>::with_rng(&cfg, 0.0, &Default::default(), rng);
    // A non-trivial log-std, so that 1/sigma^2 weighting is exercised.
    let layout = ParamLayout::of(&p);
    let mut theta = flat_params(&p);
    let r = layout.range(p.log_std.id).unwrap();
    theta[r.start] = 0.3;
    theta[r.start + 1] = -0.4;
    p = set_flat_params(p, &theta);
    p
}

fn random_obs(rng: &mut StdRng, n: usize) -> Vec<f32> {
    (0..n * 3).map(|_| rng.random_range(-1.5..1.5)).collect()
}

/// Dense Fisher of the mean KL from per-sample Jacobians (one backward pass per output).
fn dense_fisher(policy: &GaussianPolicy<B>, obs: &[f32], n: usize) -> Vec<Vec<f64>> {
    let device = Default::default();
    let layout = ParamLayout::of(policy);
    let p = layout.len();
    let log_std = values(policy.log_std.val().inner().unsqueeze_dim::<2>(0));
    let mut f = vec![vec![0.0f64; p]; p];
    for i in 0..n {
        for (j, &ls) in log_std.iter().enumerate() {
            let x = tensor2::<B>(&obs[i * 3..(i + 1) * 3], 3, &device);
            let mu = policy.mean(x);
            let out = mu.slice([0..1, j..j + 1]).sum();
            let grads = GradientsParams::from_grads(out.backward(), policy);
            let row = FlatGrads::from_grads::<B, _>(policy, &grads).values;
            let w = (-2.0 * f64::from(ls)).exp() / n as f64;
            for a in 0..p {
                for b in 0..p {
                    f[a][b] += w * f64::from(row[a]) * f64::from(row[b]);
                }
            }
        }
    }
    for k in layout.range(policy.log_std.id).unwrap() {
        f[k][k] += 2.0;
    }
    f
}

#[test]
fn fisher_vector_products_match_a_dense_fisher_matrix() {
    let mut rng = StdRng::seed_from_u64(3);
    let policy = tiny_policy(&mut rng);
    let n = 5;
    let obs = random_obs(&mut rng, n);
    let f = dense_fisher(&policy, &obs, n);
    let p = f.len();
    let x = tensor2::<I>(&obs, 3, &Default::default());
    let damping = 0.1;
    for trial in 0..(p + 3) {
        // Every basis vector, then a few random directions.
        let v: Vec<f32> = if trial < p {
            (0..p).map(|k| if k == trial { 1.0 } else { 0.0 }).collect()
        } else {
            (0..p).map(|_| rng.random_range(-1.0..1.0)).collect()
        };
        let fv = fisher_vector_product(&policy, x.clone(), &v, damping);
        for a in 0..p {
            let want: f64 =
                (0..p).map(|b| f[a][b] * f64::from(v[b])).sum::<f64>() + damping * f64::from(v[a]);
            let got = f64::from(fv[a]);
            assert!(
                (got - want).abs() <= 1e-5 * (1.0 + want.abs()),
                "trial {trial} row {a}: {got} vs {want}"
            );
        }
    }
}

/// The kept-point products of a TRPO step against the plain ones, bit for bit: tanh (the GAIL
/// policy's), identity (linear) and a tanh output layer, two hidden layers, 64 observations,
/// several vectors; leaky ReLU has no kept form and must take the plain path (same values).
#[test]
fn fisher_point_products_equal_the_plain_products_bit_for_bit() {
    let mut rng = StdRng::seed_from_u64(11);
    let cases = [
        (Activation::Tanh, Activation::Identity, true),
        (Activation::Identity, Activation::Identity, true),
        (Activation::Tanh, Activation::Tanh, true),
        (Activation::LeakyRelu(0.2), Activation::Identity, false),
    ];
    for (hidden, output, kept) in cases {
        let cfg = GaussianPolicy::<B>::config(3, 2, &[8, 6], hidden)
            .with_output_activation(output)
            .with_output_init(Some(sam_algos::nn::Init::Orthogonal(1.0)));
        let policy = GaussianPolicy::<B>::with_rng(&cfg, -0.2, &Default::default(), &mut rng);
        let obs = (0..64 * 3)
            .map(|_| rng.random_range(-2.0..2.0))
            .collect::<Vec<f32>>();
        let x = tensor2::<I>(&obs, 3, &Default::default());
        assert_eq!(
            policy.valid().net.point(x.clone()).is_some(),
            kept,
            "{hidden:?}"
        );
        let fisher = FisherPoint::new(&policy, x.clone());
        let p = ParamLayout::of(&policy).len();
        for trial in 0..4 {
            let v: Vec<f32> = (0..p).map(|_| rng.random_range(-1.0..1.0)).collect();
            let want = fisher_vector_product(&policy, x.clone(), &v, 0.1);
            let got = fisher.product(&policy, &v, 0.1);
            let bits = |f: &[f32]| f.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&got),
                bits(&want),
                "{hidden:?}/{output:?} trial {trial}"
            );
            assert!(want.iter().any(|x| x.abs() > 1e-3), "a non-trivial product");
        }
        // The linearised forward pass outputs exactly the forward pass.
        if let Some(point) = policy.valid().net.point(x.clone()) {
            let a = values(policy.net.forward(Tensor::from_inner(x.clone())));
            let b = values(policy.net.forward_at(Tensor::from_inner(x.clone()), &point));
            assert_eq!(a, b);
        }
    }
}

/// Mean KL(pi_old || pi_theta) and its gradient at theta.
fn kl_grad(policy: &GaussianPolicy<B>, old: &GaussianPolicy<I>, obs: &[f32]) -> Vec<f64> {
    let device = Default::default();
    let x = tensor2::<B>(obs, 3, &device);
    let old_d = old.distribution(tensor2::<I>(obs, 3, &device));
    let old_d = sam_core::DiagGaussian::new(
        Tensor::from_inner(old_d.mean),
        Tensor::from_inner(old_d.log_std),
    );
    let kl = old_d.kl(&policy.distribution(x)).mean();
    let grads = GradientsParams::from_grads(kl.backward(), policy);
    FlatGrads::from_grads::<B, _>(policy, &grads)
        .values
        .into_iter()
        .map(f64::from)
        .collect()
}

#[test]
fn fisher_vector_products_match_the_kl_hessian_by_finite_differences() {
    let mut rng = StdRng::seed_from_u64(11);
    let policy = tiny_policy(&mut rng);
    let n = 16;
    let obs = random_obs(&mut rng, n);
    let old = policy.valid();
    let theta = flat_params(&policy);
    let p = theta.len();
    let v: Vec<f32> = (0..p).map(|_| rng.random_range(-1.0..1.0)).collect();
    let h = 1e-2f32;
    let shifted = |s: f32| {
        let t: Vec<f32> = theta.iter().zip(&v).map(|(t, v)| t + s * v).collect();
        set_flat_params(policy.clone(), &t)
    };
    let gp = kl_grad(&shifted(h), &old, &obs);
    let gm = kl_grad(&shifted(-h), &old, &obs);
    let fd: Vec<f64> = gp
        .iter()
        .zip(&gm)
        .map(|(a, b)| (a - b) / (2.0 * f64::from(h)))
        .collect();
    let fv = fisher_vector_product(&policy, tensor2::<I>(&obs, 3, &Default::default()), &v, 0.0);
    let scale = fd.iter().map(|x| x.abs()).fold(0.0, f64::max);
    for (a, (got, want)) in fv.iter().zip(&fd).enumerate() {
        assert!(
            (f64::from(*got) - want).abs() <= 2e-3 * scale,
            "row {a}: {got} vs finite difference {want}"
        );
    }
}

#[test]
fn forward_mode_pass_matches_finite_differences_with_layer_norm() {
    let mut rng = StdRng::seed_from_u64(5);
    let device = Default::default();
    let net = MlpConfig::new(3, vec![5, 4], 2)
        .with_activation(Activation::LeakyRelu(0.2))
        .with_layer_norm(true)
        .with_output_activation(Activation::Tanh)
        .init_with_rng::<I, _>(&device, &mut rng);
    // Perturb the layer-norm gains/biases away from 1/0 so that their tangents matter.
    let layout = ParamLayout::of(&net);
    let theta: Vec<f32> = flat_params(&net)
        .iter()
        .map(|t| t + rng.random_range(-0.3..0.3))
        .collect();
    let net = set_flat_params(net, &theta);
    let v: Vec<f32> = (0..layout.len())
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let obs = random_obs(&mut rng, 6);
    let x = tensor2::<I>(&obs, 3, &device);
    let (y, dy) = net.jvp(x.clone(), &layout, &v);
    assert_eq!(values(y), values(net.forward(x.clone())));
    let h = 1e-3f32;
    let at = |s: f32| {
        let t: Vec<f32> = theta.iter().zip(&v).map(|(t, v)| t + s * v).collect();
        values(set_flat_params(net.clone(), &t).forward(x.clone()))
    };
    let (yp, ym) = (at(h), at(-h));
    for (k, d) in values(dy).iter().enumerate() {
        let fd = (yp[k] - ym[k]) / (2.0 * h);
        assert!(
            (d - fd).abs() <= 2e-2 * (1.0 + fd.abs()),
            "{k}: {d} vs {fd}"
        );
    }
}

#[test]
fn conjugate_gradient_solves_a_hand_solved_system() {
    // A = [[4,1,0],[1,3,1],[0,1,2]], b = [1,2,3]: x = [2/9, 1/9, 13/9].
    let a = |v: &[f32]| {
        vec![
            4.0 * v[0] + v[1],
            v[0] + 3.0 * v[1] + v[2],
            v[1] + 2.0 * v[2],
        ]
    };
    let x = conjugate_gradient(a, &[1.0, 2.0, 3.0], 10, 1e-12);
    for (got, want) in x.iter().zip([2.0 / 9.0, 1.0 / 9.0, 13.0 / 9.0]) {
        assert!((got - want).abs() < 1e-6, "{got} vs {want}");
    }
    // Exact in n = 3 iterations; one iteration is the steepest-descent step
    // x = (r.r / r.A r) b with r = b: r.r = 14, A b = [6, 10, 8], r.A r = 50.
    let one = conjugate_gradient(a, &[1.0, 2.0, 3.0], 1, 0.0);
    for (got, b) in one.iter().zip([1.0f32, 2.0, 3.0]) {
        assert!((got - 14.0 / 50.0 * b).abs() < 1e-6);
    }
}

#[test]
fn line_search_backtracks_to_the_first_acceptable_candidate() {
    // KL(f) = 0.04 f^2 with max_kl 0.01 and tolerance 1.5: f = 1 (KL 0.04) is rejected,
    // f = 0.5 (KL 0.01) is accepted since its improvement f - f^2 = 0.25 > 0.
    let s = backtracking_line_search(|f| (f - f * f, 0.04 * f * f), 0.01, 1.5, 10, 0.5);
    assert_eq!(s.accepted, Some(0.5));
    assert_eq!(s.tries, 2);
    assert!((s.kl - 0.01).abs() < 1e-12);
    // An improvement that is never positive: every candidate rejected, parameters stay.
    let s = backtracking_line_search(|f| (-f, 0.0), 0.01, 1.5, 7, 0.5);
    assert_eq!(s.accepted, None);
    assert_eq!(s.tries, 7);
    // Non-finite candidates are rejected.
    let s = backtracking_line_search(
        |f| {
            if f == 1.0 {
                (f64::NAN, 0.0)
            } else {
                (1.0, 0.0)
            }
        },
        0.01,
        1.5,
        3,
        0.5,
    );
    assert_eq!(s.accepted, Some(0.5));
}

#[test]
fn trust_region_step_has_the_kl_radius_under_the_quadratic_model() {
    // F = diag(2, 8), g = (1, 1): s = F^-1 g = (0.5, 0.125), Fs = g, sFs = 0.625.
    let (step, expected) = trust_region_step(&[0.5, 0.125], &[1.0, 1.0], &[1.0, 1.0], 0.01);
    let quad = 0.5 * (2.0 * step[0] * step[0] + 8.0 * step[1] * step[1]);
    assert!((quad - 0.01).abs() < 1e-7, "{quad}");
    let scale = (2.0f32 * 0.01 / 0.625).sqrt();
    assert!((step[0] - 0.5 * scale).abs() < 1e-7);
    assert!((expected - f64::from(0.625 * scale)).abs() < 1e-6);
}

fn random_rollout(rng: &mut StdRng, obs_dim: usize, n: usize) -> RolloutBuffer {
    let mut buf = RolloutBuffer::new(obs_dim, 1).unwrap();
    for t in 0..n {
        let obs: Vec<f32> = (0..obs_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
        let a = [rng.random_range(-1.0..1.0f32)];
        buf.push(RolloutStep {
            obs: &obs,
            action: &a,
            // A reward that prefers actions of the sign of the first feature.
            reward: a[0] * obs[0],
            value: 0.0,
            log_prob: 0.0,
            terminated: t % 50 == 49,
            truncated: false,
            final_value: None,
        })
        .unwrap();
    }
    buf.compute_gae(0.0, 0.99, 0.97).unwrap();
    buf
}

#[test]
fn trpo_step_respects_the_kl_limit_and_improves_the_surrogate() {
    let space = BoxSpace::new(vec![-1.0], vec![1.0]).unwrap();
    for max_kl in [0.01, 0.05] {
        let cfg = GailConfig {
            workers: 1,
            rollout_steps: 256,
            interactions: 1024,
            reward_source: RewardSource::Environment,
            optimizer: PolicyOptimizer::Trpo,
            max_kl,
            ..GailConfig::default()
        };
        let mut worker =
            GailWorker::<B, _>::new(cfg, 4, &space, None, Single, &Default::default()).unwrap();
        let mut rng = StdRng::seed_from_u64(9);
        let buf = random_rollout(&mut rng, 4, 256);
        worker.policy_step(&buf).unwrap();
        let s = worker.stats();
        assert!(
            s.step_info > 0.0,
            "the first candidate fraction was accepted or halved"
        );
        assert!(
            s.kl > 0.0 && s.kl <= 1.5 * max_kl,
            "KL {} vs max {max_kl}",
            s.kl
        );
        assert!(s.surrogate > 0.0, "improvement {}", s.surrogate);
    }
}

#[test]
fn ppo_step_improves_the_clipped_surrogate() {
    let space = BoxSpace::new(vec![-1.0], vec![1.0]).unwrap();
    let cfg = GailConfig {
        workers: 1,
        rollout_steps: 256,
        interactions: 1024,
        reward_source: RewardSource::Environment,
        optimizer: PolicyOptimizer::Ppo,
        ppo_target_kl: Some(0.01),
        ..GailConfig::default()
    };
    let mut worker =
        GailWorker::<B, _>::new(cfg, 4, &space, None, Single, &Default::default()).unwrap();
    let mut rng = StdRng::seed_from_u64(9);
    let buf = random_rollout(&mut rng, 4, 256);
    worker.policy_step(&buf).unwrap();
    let s = worker.stats();
    assert!(s.surrogate > 0.0, "clipped surrogate {}", s.surrogate);
    assert!(s.kl > 0.0);
    // The KL early stop ends the epochs before all 10 once KL > 1.5 * 0.01.
    assert!(s.step_info >= 1.0 && s.step_info <= 10.0);
}
