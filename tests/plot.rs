//! Figures from run directories: both formats, the paper's elements, clear errors.

use sam::algos::run::{ExpertInfo, RunInfo};
use sam::plot::{PlotError, PlotOptions, RunData, plot_grid, plot_task};
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("sam-plot-test-{name}-{}", std::process::id()))
}

fn fake_run(root: &Path, algo: &str, env: &str, seed: u64, curve: &[(usize, f64)]) -> PathBuf {
    let dir = root.join(algo).join(format!("{env}-s{seed}"));
    std::fs::create_dir_all(&dir).unwrap();
    let mut info = RunInfo::new(algo, env, seed, 4, 10_000, None).unwrap();
    info.expert = Some(ExpertInfo {
        trajectories: 4,
        return_mean: 1000.0,
        return_std: 20.0,
        return_min: 970.0,
        return_max: 1010.0,
    });
    info.save(&dir).unwrap();
    let mut csv = String::from("seed,interactions,episode,return,length\n");
    for &(x, r) in curve {
        for k in 0..3 {
            csv.push_str(&format!("{seed},{x},{k},{},{}\n", r + k as f64, 100));
        }
    }
    std::fs::write(dir.join("eval.csv"), csv).unwrap();
    dir
}

#[test]
fn task_and_grid_figures_in_svg_and_png() {
    let root = tmp("ok");
    let mut runs = Vec::new();
    for seed in 0..2 {
        let s = seed as f64 * 10.0;
        let d = fake_run(
            &root,
            "sam",
            "InvertedPendulum-v5",
            seed,
            &[(400, 100.0 + s), (4000, 950.0 - s)],
        );
        runs.push(RunData::load(&d).unwrap());
        let d = fake_run(
            &root,
            "gail-trpo",
            "InvertedPendulum-v5",
            seed,
            &[(12288, 80.0), (122880, 900.0 + s)],
        );
        runs.push(RunData::load(&d).unwrap());
        let d = fake_run(
            &root,
            "bc",
            "InvertedPendulum-v5",
            seed,
            &[(0, 700.0), (0, 990.0)],
        );
        runs.push(RunData::load(&d).unwrap());
    }
    assert_eq!(runs[0].curve(), vec![(400, 101.0), (4000, 951.0)]);
    let svg = root.join("ip.svg");
    plot_task(&runs, &svg, &PlotOptions::default()).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    for needle in [
        "InvertedPendulum-v5",
        "interactions with the environment (log scale)",
        "episodic return",
        "SAM x 2 seeds",
        "GAIL (TRPO) x 2 seeds",
        "BC (no interactions) x 2 seeds: 991",
        "expert (4 demos)",
    ] {
        assert!(text.contains(needle), "figure lacks `{needle}`");
    }
    // SAM blue and the expert red are used.
    assert!(text.contains("#1F77B4"), "SAM is blue");
    assert!(text.contains("#D62728"), "the expert is red");
    let png = root.join("ip.png");
    plot_task(&runs, &png, &PlotOptions::default()).unwrap();
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    let width = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    assert_eq!(width, 900);
    // A second task: the grid has two panels side by side.
    let d = fake_run(
        &root,
        "sam",
        "Hopper-v5",
        0,
        &[(1000, 500.0), (10_000, 2000.0)],
    );
    runs.push(RunData::load(&d).unwrap());
    assert!(matches!(
        plot_task(&runs, &root.join("x.svg"), &PlotOptions::default()),
        Err(PlotError::MixedTasks(_))
    ));
    let grid = root.join("grid.png");
    plot_grid(&runs, &grid, &PlotOptions::default()).unwrap();
    let bytes = std::fs::read(&grid).unwrap();
    assert_eq!(u32::from_be_bytes(bytes[16..20].try_into().unwrap()), 1800);
    // No temporary files are left behind.
    let leftovers: Vec<_> = std::fs::read_dir(&root)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
    std::fs::remove_dir_all(root).ok();
}

#[test]
fn bad_inputs_give_clear_errors() {
    let root = tmp("bad");
    let d = fake_run(&root, "sam", "Hopper-v5", 0, &[(10, 1.0)]);
    let run = RunData::load(&d).unwrap();
    match plot_task(&[run], &root.join("fig.jpg"), &PlotOptions::default()) {
        Err(e @ PlotError::OutputFormat(_)) => assert!(e.to_string().contains(".svg or .png")),
        other => panic!("{other:?}"),
    }
    std::fs::write(
        d.join("eval.csv"),
        "seed,interactions,episode,return,length\n0,10,0,1.0,5\n0,20,0,abc,5\n",
    )
    .unwrap();
    match RunData::load(&d) {
        Err(PlotError::Format { line, message, .. }) => {
            assert_eq!(line, 3);
            assert!(message.contains("abc"), "{message}");
        }
        other => panic!("{other:?}"),
    }
    std::fs::remove_file(d.join("run.json")).unwrap();
    assert!(matches!(RunData::load(&d), Err(PlotError::Run { .. })));
    std::fs::remove_dir_all(root).ok();
}

/// A SAM run with a policy average: `load_evals` reads its online actor's `eval_online.csv`,
/// and a `sam-avg` series is drawn dark blue with its own label beside SAM's.
#[test]
fn the_online_evaluations_of_an_averaged_run_load_and_plot_beside_the_average() {
    let root = tmp("avg");
    let d = fake_run(
        &root,
        "sam",
        "Hopper-v5",
        0,
        &[(1000, 500.0), (2000, 3000.0)],
    );
    std::fs::write(
        d.join("eval_online.csv"),
        "seed,interactions,episode,return,length\n0,1000,0,400,50\n0,2000,0,1200,90\n",
    )
    .unwrap();
    let online = RunData::load_evals(&d, "eval_online.csv").unwrap();
    assert_eq!(online.curve(), vec![(1000, 400.0), (2000, 1200.0)]);
    assert_eq!(online.info.algorithm, "sam");
    let mut avg = RunData::load(&d).unwrap();
    assert_eq!(avg.curve(), vec![(1000, 501.0), (2000, 3001.0)]);
    avg.info.algorithm = "sam-avg".into();
    let svg = root.join("avg.svg");
    plot_task(&[online, avg], &svg, &PlotOptions::default()).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("SAM, policy average x 1 seed"), "labelled");
    assert!(text.contains("#142878"), "dark blue");
    assert!(text.contains("#1F77B4"), "SAM blue beside it");
    assert!(matches!(
        RunData::load_evals(&d, "missing.csv"),
        Err(PlotError::Io { .. })
    ));
    std::fs::remove_dir_all(root).ok();
}
