//! `run.json`: what a run directory holds, for plots and summaries.

use crate::AlgoError;
use crate::files::{io_err, write_atomic};
use sam_data::Demonstrations;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Returns of the demonstrations a run imitated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExpertInfo {
    /// Trajectories used.
    pub trajectories: usize,
    /// Mean return.
    pub return_mean: f64,
    /// Standard deviation of the returns.
    pub return_std: f64,
    /// Smallest return.
    pub return_min: f64,
    /// Largest return.
    pub return_max: f64,
}

/// The description every trainer writes to `<run_dir>/run.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// `sam`, `gail-trpo`, `gail-ppo`, `bc`, `td3`, or `ddpg` / `trpo` / `ppo` for the learners
    /// run on the env reward.
    pub algorithm: String,
    /// Task id (`Env::spec().id`).
    pub env: String,
    /// Seed.
    pub seed: u64,
    /// Worker threads.
    pub workers: usize,
    /// The interaction budget.
    pub interactions: usize,
    /// The demonstrations imitated, if any.
    pub expert: Option<ExpertInfo>,
    /// The task's random-policy return ([`sam_core::EnvSpec::random_return`]), the zero of the
    /// normalised score; `None` for tasks without one (and in runs written before it existed).
    #[serde(default)]
    pub random_return: Option<f64>,
    /// The `sam` version that wrote the run.
    pub version: String,
    /// The SIMD level the tensor kernels ran at when the run started ([`simd_level`]), e.g.
    /// `x86-64-v3`: a run reproduces bit for bit from its seed on a machine whose kernels run at
    /// the same level (and the same build). `None` in runs written before it was recorded. A
    /// resume at another level is noted in the run's `resume.log`. Runs written before
    /// 2026-12-25 recorded the CPU's level here, which was then also the kernels'.
    #[serde(default)]
    pub simd: Option<String>,
    /// The CPU's own level ([`cpu_level`]), e.g. `x86-64-v4` on an AVX-512 machine whose
    /// kernels ran at `x86-64-v3`. `None` in runs written before it was recorded.
    #[serde(default)]
    pub cpu: Option<String>,
    /// Learner threads of each process (SAM's `threads`; GAIL: its workers per process), and
    /// processes (MPI ranks; 1 without MPI). `None` in runs written before they were recorded.
    /// `update_threads` is not recorded: it changes no number of a run.
    #[serde(default)]
    pub threads: Option<usize>,
    /// See [`RunInfo::threads`].
    #[serde(default)]
    pub processes: Option<usize>,
}

/// The SIMD level burn's CPU kernels dispatch to on this machine, as a name of the x86-64
/// micro-architecture levels (`x86-64`, `x86-64-v2`, `x86-64-v3`: AVX2 and FMA, `x86-64-v4`:
/// AVX-512) or `aarch64-neon`, `scalar` elsewhere: what `macerator`'s run-time dispatch (burn's
/// element-wise kernels) picks, asked of `macerator` itself.
///
/// Vectors of another width sum in another order, so a seed's run is bit-identical on every
/// machine whose kernels run at the same level. This workspace builds `macerator` without its
/// AVX-512 kernels (`third_party/README.md`), so they run at `x86-64-v3` on every CPU with AVX2
/// and FMA, AVX-512 ones included, and a run replays on any of them; a crate that depends on sam
/// without the same `[patch]` gets `x86-64-v4` kernels on AVX-512 CPUs. [`cpu_level`] is the
/// CPU's own level.
///
/// ```
/// let level = sam_algos::run::simd_level();
/// assert!(["x86-64", "x86-64-v2", "x86-64-v3", "x86-64-v4", "aarch64-neon", "scalar"]
///     .contains(&level));
/// ```
pub fn simd_level() -> &'static str {
    kernel_level_name(&format!("{:?}", macerator::Arch::new()))
}

/// The level name of a `macerator::Arch` (by its `Debug` name: the enum differs per target).
fn kernel_level_name(arch: &str) -> &'static str {
    match arch {
        "V2" => "x86-64-v2",
        "V3" => "x86-64-v3",
        "V4" | "V4FP16" => "x86-64-v4",
        "Neon" => "aarch64-neon",
        "Scalar" if cfg!(target_arch = "x86_64") => "x86-64",
        _ => "scalar",
    }
}

/// The SIMD level of this machine's CPU (same names as [`simd_level`]), by the feature tests of
/// the x86-64 micro-architecture levels: `x86-64-v4` on an AVX-512 CPU even where the kernels
/// run at `x86-64-v3`. Recorded in `run.json` (`cpu`) to say what a run ran on.
///
/// ```
/// let (cpu, kernels) = (sam_algos::run::cpu_level(), sam_algos::run::simd_level());
/// assert!(kernels <= cpu || kernels == "scalar");
/// ```
pub fn cpu_level() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        x86_level(|f| x86_has(f).unwrap_or(false))
    }
    #[cfg(target_arch = "aarch64")]
    {
        "aarch64-neon"
    }
    #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
    {
        "scalar"
    }
}

/// The CPU features of x86-64-v2, and those v3 and v4 add, as `macerator` 0.3 tests them.
const X86_V2: [&str; 8] = [
    "sse", "sse2", "fxsr", "sse3", "ssse3", "sse4.1", "sse4.2", "popcnt",
];
const X86_V3: [&str; 7] = ["avx", "avx2", "bmi1", "bmi2", "fma", "lzcnt", "f16c"];
const X86_V4: [&str; 5] = ["avx512f", "avx512bw", "avx512cd", "avx512dq", "avx512vl"];

/// The x86-64 level of a CPU with the features `has` says it has.
fn x86_level(has: impl Fn(&str) -> bool) -> &'static str {
    let all = |features: &[&str]| features.iter().all(|f| has(f));
    if !all(&X86_V2) {
        "x86-64"
    } else if !all(&X86_V3) {
        "x86-64-v2"
    } else if !all(&X86_V4) {
        "x86-64-v3"
    } else {
        "x86-64-v4"
    }
}

/// Run-time detection of one of the features [`x86_level`] asks about (`None` for a name this
/// table does not know: a test checks that every name of the level lists is known here).
#[cfg(target_arch = "x86_64")]
fn x86_has(feature: &str) -> Option<bool> {
    Some(match feature {
        "sse" => std::is_x86_feature_detected!("sse"),
        "sse2" => std::is_x86_feature_detected!("sse2"),
        "fxsr" => std::is_x86_feature_detected!("fxsr"),
        "sse3" => std::is_x86_feature_detected!("sse3"),
        "ssse3" => std::is_x86_feature_detected!("ssse3"),
        "sse4.1" => std::is_x86_feature_detected!("sse4.1"),
        "sse4.2" => std::is_x86_feature_detected!("sse4.2"),
        "popcnt" => std::is_x86_feature_detected!("popcnt"),
        "avx" => std::is_x86_feature_detected!("avx"),
        "avx2" => std::is_x86_feature_detected!("avx2"),
        "bmi1" => std::is_x86_feature_detected!("bmi1"),
        "bmi2" => std::is_x86_feature_detected!("bmi2"),
        "fma" => std::is_x86_feature_detected!("fma"),
        "lzcnt" => std::is_x86_feature_detected!("lzcnt"),
        "f16c" => std::is_x86_feature_detected!("f16c"),
        "avx512f" => std::is_x86_feature_detected!("avx512f"),
        "avx512bw" => std::is_x86_feature_detected!("avx512bw"),
        "avx512cd" => std::is_x86_feature_detected!("avx512cd"),
        "avx512dq" => std::is_x86_feature_detected!("avx512dq"),
        "avx512vl" => std::is_x86_feature_detected!("avx512vl"),
        _ => return None,
    })
}

impl RunInfo {
    /// A description; `expert` holds the demonstrations actually used (already cut to N).
    ///
    /// # Errors
    /// [`AlgoError::Demo`] if the demonstrations' statistics cannot be computed.
    pub fn new(
        algorithm: &str,
        env: &str,
        seed: u64,
        workers: usize,
        interactions: usize,
        expert: Option<&Demonstrations>,
    ) -> Result<Self, AlgoError> {
        let expert = match expert {
            Some(d) => {
                let s = d.stats()?;
                Some(ExpertInfo {
                    trajectories: s.trajectories,
                    return_mean: s.return_mean,
                    return_std: s.return_std,
                    return_min: s.return_min,
                    return_max: s.return_max,
                })
            }
            None => None,
        };
        Ok(Self {
            algorithm: algorithm.to_string(),
            env: env.to_string(),
            seed,
            workers,
            interactions,
            expert,
            random_return: None,
            version: env!("CARGO_PKG_VERSION").to_string(),
            simd: Some(simd_level().to_string()),
            cpu: Some(cpu_level().to_string()),
            threads: None,
            processes: None,
        })
    }

    /// The same description with the learner threads per process and the process count.
    #[must_use]
    pub fn with_parallelism(mut self, threads: usize, processes: usize) -> Self {
        self.threads = Some(threads);
        self.processes = Some(processes);
        self
    }

    /// The same description with the task's random-policy return (pass
    /// `env.spec().random_return`).
    #[must_use]
    pub fn with_random_return(mut self, random_return: Option<f64>) -> Self {
        self.random_return = random_return;
        self
    }

    /// The normalised score `(ret - R_random) / (R_expert - R_random)` of a return: 0 for the
    /// random policy, 1 for the demonstrations' mean return. `None` without demonstrations, a
    /// random-policy return, or an expert above it.
    pub fn normalized_score(&self, ret: f64) -> Option<f64> {
        sam_core::normalized_score(ret, self.random_return?, self.expert.as_ref()?.return_mean)
    }

    /// Writes `run_dir/run.json` atomically.
    ///
    /// # Errors
    /// [`AlgoError::Io`].
    pub fn save(&self, run_dir: &Path) -> Result<(), AlgoError> {
        let p = run_dir.join("run.json");
        let text = serde_json::to_string_pretty(self).map_err(|e| io_err(&p, e))?;
        write_atomic(&p, text.as_bytes())
    }

    /// Reads `run_dir/run.json`.
    ///
    /// # Errors
    /// [`AlgoError::Io`] if missing, [`AlgoError::ConfigFile`] if malformed.
    pub fn load(run_dir: &Path) -> Result<Self, AlgoError> {
        let path = run_dir.join("run.json");
        if !path.is_file() {
            return Err(AlgoError::Io {
                path: path.display().to_string(),
                message: "not found: is this a run directory written by train_sam, train_gail \
                          or train_bc?"
                    .into(),
            });
        }
        crate::files::load_config(&path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_x86_level_is_the_highest_whose_every_feature_is_present() {
        let cpu = |features: &[&[&str]]| {
            let set: Vec<&str> = features.iter().flat_map(|f| f.iter().copied()).collect();
            x86_level(move |f| set.contains(&f))
        };
        assert_eq!(cpu(&[]), "x86-64");
        assert_eq!(cpu(&[&X86_V2[..7]]), "x86-64", "popcnt missing");
        assert_eq!(cpu(&[&X86_V2]), "x86-64-v2");
        assert_eq!(cpu(&[&X86_V2, &X86_V3[..6]]), "x86-64-v2", "f16c missing");
        assert_eq!(cpu(&[&X86_V2, &X86_V3]), "x86-64-v3");
        // AVX-512 foundation alone is not v4: the dispatch needs BW, CD, DQ and VL too.
        assert_eq!(cpu(&[&X86_V2, &X86_V3, &["avx512f"]]), "x86-64-v3");
        assert_eq!(cpu(&[&X86_V2, &X86_V3, &X86_V4]), "x86-64-v4");
        assert_eq!(cpu(&[&X86_V3, &X86_V4]), "x86-64", "no v2 base");
    }

    /// The level lists and the detection table name the same features, so no feature of a
    /// level is silently taken as missing.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn every_feature_of_the_level_lists_is_detected_at_run_time() {
        for f in X86_V2.iter().chain(&X86_V3).chain(&X86_V4) {
            assert!(x86_has(f).is_some(), "{f} has no run-time test");
        }
        assert_eq!(x86_has("avx512fp16"), None);
    }

    #[test]
    fn a_new_run_info_records_this_machines_simd_level_and_old_files_still_load() {
        let info = RunInfo::new("bc", "InvertedPendulum-v5", 0, 1, 0, None).unwrap();
        assert_eq!(info.simd.as_deref(), Some(simd_level()));
        let old = r#"{"algorithm":"sam","env":"Hopper-v5","seed":1,"workers":4,
            "interactions":200000,"expert":null,"version":"0.1.0"}"#;
        let old: RunInfo = serde_json::from_str(old).unwrap();
        assert_eq!((old.simd, old.random_return, old.cpu), (None, None, None));
        assert_eq!(info.cpu.as_deref(), Some(cpu_level()));
    }

    #[test]
    fn kernel_levels_are_named_like_the_cpu_levels() {
        assert_eq!(kernel_level_name("V3"), "x86-64-v3");
        assert_eq!(kernel_level_name("V4"), "x86-64-v4");
        assert_eq!(kernel_level_name("V4FP16"), "x86-64-v4");
        assert_eq!(kernel_level_name("V2"), "x86-64-v2");
        assert_eq!(kernel_level_name("Neon"), "aarch64-neon");
        assert_eq!(kernel_level_name("SomethingNew"), "scalar");
    }

    /// The workspace's `[patch]` of `macerator` (third_party/README.md) is what makes AVX2 and
    /// AVX-512 machines give the same runs: without it an AVX-512 CPU's kernels run at v4 and this
    /// fails there. On a CPU with AVX2 and FMA the kernels are at v3 exactly.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_kernels_run_at_x86_64_v3_on_every_cpu_that_has_it() {
        let (cpu, kernels) = (cpu_level(), simd_level());
        assert_ne!(
            kernels, "x86-64-v4",
            "macerator is built with its AVX-512 kernels"
        );
        if cpu == "x86-64-v3" || cpu == "x86-64-v4" {
            assert_eq!(kernels, "x86-64-v3", "CPU {cpu}");
        }
    }

    #[test]
    fn a_folder_without_run_json_is_named_as_not_a_run_directory() {
        let dir = std::env::temp_dir().join(format!("sam-runinfo-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let err = RunInfo::load(&dir).unwrap_err().to_string();
        assert!(
            err.contains("run.json") && err.contains("run directory"),
            "{err}"
        );
        std::fs::write(dir.join("run.json"), "{").unwrap();
        let err = RunInfo::load(&dir).unwrap_err();
        assert!(matches!(err, AlgoError::ConfigFile { .. }), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
