//! TD3 learns InvertedPendulum-v5 from the true reward within a small budget (fixed seed).
//! The same settings produced the shipped InvertedPendulum expert
//! (`data/experts/configs/td3_64_fast.json`, 30 000 steps, seed 0).

use sam_algos::parallel::single_threaded;
use sam_algos::{CpuAutodiff, Td3Config, train_td3};

#[test]
fn td3_learns_inverted_pendulum() {
    let cfg = Td3Config {
        hidden: vec![64, 64],
        batch_size: 64,
        actor_lr: 1e-3,
        critic_lr: 1e-3,
        start_steps: 1000,
        total_steps: 30_000,
        eval_every: 3000,
        seed: 0,
        ..Td3Config::default()
    };
    let dir = std::env::temp_dir().join(format!("td3-ip-{}", std::process::id()));
    let mut env = sam_envs::make("InvertedPendulum-v5").unwrap();
    let mut eval_env = sam_envs::make("InvertedPendulum-v5").unwrap();
    let report = single_threaded(|| {
        train_td3::<CpuAutodiff, _, _>(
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
    std::fs::remove_dir_all(&dir).ok();
    assert!(
        report.best_return >= 900.0,
        "best evaluation return {}",
        report.best_return
    );
}
