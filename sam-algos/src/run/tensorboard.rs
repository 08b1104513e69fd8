//! TensorBoard event files of a run, in `<run_dir>/tb/` (`tensorboard --logdir runs/`).
//!
//! Every `metrics.csv` row becomes one scalar per numeric column, and every evaluation round of
//! `eval.csv` its return mean, standard deviation, minimum and maximum and its mean episode
//! length, and its normalised score `eval/normalized_score` (`(R - R_random) / (R_expert -
//! R_random)`, when `run.json` holds the demonstrations' return and the task's random-policy
//! return), all at step = interactions (BC: epochs). The CSV files stay the record: on resume
//! the event files are written again from the CSVs as cut back to the checkpoint, so TensorBoard
//! never shows the rows a killed process wrote after its last checkpoint.
//!
//! Tags: `eval/...`, `discriminator/...` (`disc_*`, `d_*`, `acc_*`, `grad_penalty`),
//! `perf/...` (`*_per_second`), `train/...` (everything else).

use crate::AlgoError;
use crate::files::io_err;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use tfrecord::EventWriter;

/// The folder of a run's event files.
pub const TB_DIR: &str = "tb";

/// The TensorBoard tag of a `metrics.csv` column.
pub fn tag_of(column: &str) -> String {
    let group = if column.starts_with("disc_")
        || column.starts_with("d_")
        || column.starts_with("acc_")
        || column == "grad_penalty"
    {
        "discriminator"
    } else if column.ends_with("_per_second") {
        "perf"
    } else {
        "train"
    };
    let name = column.strip_prefix("disc_").unwrap_or(column);
    format!("{group}/{name}")
}

/// An open event file.
pub(crate) struct TbLog {
    writer: EventWriter<BufWriter<File>>,
    path: PathBuf,
    /// The `metrics.csv` columns, and the one that holds the step.
    columns: Vec<String>,
    step_column: usize,
    /// The run's description, for the normalised score (`None` without `run.json`).
    info: Option<crate::run::RunInfo>,
}

impl std::fmt::Debug for TbLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TbLog").field("path", &self.path).finish()
    }
}

impl TbLog {
    /// Starts a fresh event log for `run_dir` (any earlier event files are removed) for metrics
    /// rows with the columns of `header`, the step in column `step`.
    pub(crate) fn create(run_dir: &Path, header: &str, step: &str) -> Result<Self, AlgoError> {
        let dir = run_dir.join(TB_DIR);
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(|e| io_err(&dir, e))?;
        }
        std::fs::create_dir_all(&dir).map_err(|e| io_err(&dir, e))?;
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let path = dir.join(format!(
            "events.out.tfevents.{secs}.{}.{}",
            crate::run::lock::this_host(),
            std::process::id()
        ));
        let file = File::create(&path).map_err(|e| io_err(&path, e))?;
        let writer = EventWriter::from_writer(BufWriter::new(file), Default::default())
            .map_err(|e| io_err(&path, e))?;
        let columns: Vec<String> = header.split(',').map(str::to_owned).collect();
        let step_column = columns.iter().position(|c| c == step).unwrap_or(0);
        let info = run_dir
            .join("run.json")
            .is_file()
            .then(|| crate::run::RunInfo::load(run_dir))
            .transpose()?;
        Ok(Self {
            writer,
            path,
            columns,
            step_column,
            info,
        })
    }

    /// [`TbLog::create`] when `enabled`, else `None`.
    pub(crate) fn create_if(
        enabled: bool,
        run_dir: &Path,
        header: &str,
        step: &str,
    ) -> Result<Option<Self>, AlgoError> {
        enabled
            .then(|| Self::create(run_dir, header, step))
            .transpose()
    }

    /// Starts the event log again from the run's CSV logs (on resume, after they were cut back
    /// to the checkpoint).
    pub(crate) fn rebuild(run_dir: &Path, header: &str, step: &str) -> Result<Self, AlgoError> {
        let mut tb = Self::create(run_dir, header, step)?;
        let read = |name: &str| -> Result<String, AlgoError> {
            let p = run_dir.join(name);
            match std::fs::read_to_string(&p) {
                Ok(t) => Ok(t),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(String::new()),
                Err(e) => Err(io_err(&p, e)),
            }
        };
        for line in read("metrics.csv")?.lines().skip(1) {
            tb.metrics_row(line)?;
        }
        let mut round: Vec<(f64, f64)> = Vec::new();
        let mut at = None;
        for line in read("eval.csv")?.lines().skip(1) {
            let f: Vec<&str> = line.split(',').collect();
            let (Some(n), Some(ret), Some(len)) = (
                f.get(1).and_then(|v| v.parse::<usize>().ok()),
                f.get(3).and_then(|v| v.parse::<f64>().ok()),
                f.get(4).and_then(|v| v.parse::<f64>().ok()),
            ) else {
                continue;
            };
            // Every round starts with its episode 0.
            if f.get(2) == Some(&"0") && !round.is_empty() {
                tb.evaluation(at.unwrap_or(0), &round)?;
                round.clear();
            }
            at = Some(n);
            round.push((ret, len));
        }
        if let Some(n) = at {
            tb.evaluation(n, &round)?;
        }
        tb.flush()?;
        Ok(tb)
    }

    /// One scalar.
    pub(crate) fn scalar(&mut self, tag: &str, step: usize, value: f64) -> Result<(), AlgoError> {
        if !value.is_finite() {
            return Ok(());
        }
        let step = i64::try_from(step).unwrap_or(i64::MAX);
        crate::files::fault("sam::log")
            .map_err(|e| io_err(&self.path, e))
            .and_then(|()| {
                self.writer
                    .write_scalar(tag, step, value as f32)
                    .map_err(|e| io_err(&self.path, e))
            })
    }

    /// The scalars of one `metrics.csv` row (empty and non-numeric fields are skipped).
    pub(crate) fn metrics_row(&mut self, row: &str) -> Result<(), AlgoError> {
        let fields: Vec<&str> = row.split(',').collect();
        let Some(step) = fields
            .get(self.step_column)
            .and_then(|v| v.parse::<usize>().ok())
        else {
            return Ok(());
        };
        for (k, v) in fields.iter().enumerate() {
            let Some(name) = self.columns.get(k) else {
                break;
            };
            // Evaluation columns are written by `evaluation`, under `eval/`.
            if k == self.step_column
                || name == "wall_seconds"
                || name == "iteration"
                || name.starts_with("eval_")
            {
                continue;
            }
            if let Ok(x) = v.parse::<f64>() {
                let tag = tag_of(name);
                self.scalar(&tag, step, x)?;
            }
        }
        Ok(())
    }

    /// The scalars of one evaluation round: `(return, length)` of each episode.
    pub(crate) fn evaluation(
        &mut self,
        step: usize,
        episodes: &[(f64, f64)],
    ) -> Result<(), AlgoError> {
        if episodes.is_empty() {
            return Ok(());
        }
        let n = episodes.len() as f64;
        let mean = episodes.iter().map(|e| e.0).sum::<f64>() / n;
        let sd = (episodes.iter().map(|e| (e.0 - mean).powi(2)).sum::<f64>() / n).sqrt();
        let min = episodes.iter().map(|e| e.0).fold(f64::INFINITY, f64::min);
        let max = episodes
            .iter()
            .map(|e| e.0)
            .fold(f64::NEG_INFINITY, f64::max);
        let len = episodes.iter().map(|e| e.1).sum::<f64>() / n;
        for (tag, v) in [
            ("eval/return_mean", mean),
            ("eval/return_std", sd),
            ("eval/return_min", min),
            ("eval/return_max", max),
            ("eval/length_mean", len),
        ] {
            self.scalar(tag, step, v)?;
        }
        if let Some(score) = self.info.as_ref().and_then(|i| i.normalized_score(mean)) {
            self.scalar("eval/normalized_score", step, score)?;
        }
        Ok(())
    }

    /// Writes buffered events to the file.
    pub(crate) fn flush(&mut self) -> Result<(), AlgoError> {
        self.writer.flush().map_err(|e| io_err(&self.path, e))
    }
}
