//! TD3 learns the point-mass task (dense reward, fast) with a fixed seed.

use burn::backend::{Autodiff, NdArray};
use sam_algos::parallel::single_threaded;
use sam_algos::run::evaluate;
use sam_algos::{Td3Config, train_td3};
use sam_core::{TimeLimit, testing::PointEnv};

#[test]
fn td3_learns_point_mass() {
    let cfg = Td3Config {
        hidden: vec![64, 64],
        batch_size: 64,
        start_steps: 500,
        total_steps: 6000,
        eval_every: 1000,
        seed: 1,
        ..Td3Config::default()
    };
    let dir = std::env::temp_dir().join(format!("td3-point-{}", std::process::id()));
    let mut env = TimeLimit::new(PointEnv::new(), 50);
    let mut eval_env = TimeLimit::new(PointEnv::new(), 50);
    let report = single_threaded(|| {
        train_td3::<Autodiff<NdArray<f32>>, _, _>(
            &mut env,
            &mut eval_env,
            cfg,
            &dir,
            &Default::default(),
            &mut |l| println!("{l}"),
        )
    })
    .unwrap()
    .unwrap();
    let mut zero = |_: &[f32]| vec![0.0f32];
    let baseline = evaluate(&mut eval_env, &mut zero, 10, 1000).unwrap();
    let base = baseline.iter().map(|r| r.0).sum::<f64>() / 10.0;
    println!("do-nothing return {base}, TD3 best {}", report.best_return);
    assert!(
        report.best_return > base * 0.3,
        "TD3 {} vs doing nothing {base}",
        report.best_return
    );
    std::fs::remove_dir_all(&dir).ok();
}
