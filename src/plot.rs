//! Paper-style learning curves from run directories (the seed's section 5, "Enhanced plots").
//!
//! Per task: episodic return against the number of interactions on a logarithmic x axis; every
//! evaluation episode of every seed as a scatter point; per algorithm the mean over seeds as a
//! solid line with a filled band of `band_fraction` standard deviations (SAM blue, GAIL green);
//! the expert in red: a solid line at the demonstrations' mean return with a one-standard-deviation
//! band, a dotted line at their minimum and a dashed line at their maximum. Behavioural cloning
//! never interacts, so it is drawn as a horizontal line at its final mean return.
//!
//! Output format by extension: `.svg` or `.png`. Text is rendered with the bundled DejaVu Sans
//! font, so PNGs need no system fonts. Files are written to a temporary name and renamed.
//!
//! ```no_run
//! use sam::plot::{PlotOptions, RunData, plot_task};
//! let runs = vec![RunData::load("runs/sam/Hopper-v5-s0".as_ref())?];
//! plot_task(&runs, "hopper.svg".as_ref(), &PlotOptions::default())?;
//! # Ok::<(), sam::plot::PlotError>(())
//! ```

use plotters::coord::Shift;
use plotters::prelude::*;
use sam_algos::run::{ExpertInfo, RunInfo};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What can go wrong when reading runs or drawing.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    Io {
        /// File path.
        path: String,
        /// What failed.
        message: String,
    },
    /// A run directory's `eval.csv` or `run.json` is malformed.
    #[error("{path}:{line}: {message} (expected `seed,interactions,episode,return,length`)")]
    Format {
        /// File path.
        path: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A run directory lacks `run.json` (written by every trainer of this crate).
    #[error("{path}: {message}")]
    Run {
        /// Directory.
        path: String,
        /// The underlying error.
        message: String,
    },
    /// Nothing to plot.
    #[error("no evaluations to plot: {0}")]
    Empty(String),
    /// `plot_task` was given runs of several tasks.
    #[error("runs of several tasks ({0}); use plot_grid, or pass one task's runs")]
    MixedTasks(String),
    /// The output extension is neither `.svg` nor `.png`.
    #[error("{0}: unknown output format; use a .svg or .png file name")]
    OutputFormat(String),
    /// The drawing backend failed.
    #[error("drawing failed: {0}")]
    Draw(String),
}

fn draw_err(e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw(e.to_string())
}

/// One evaluation episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalRow {
    /// Interactions of all workers when the evaluation ran.
    pub interactions: usize,
    /// Episode index within the evaluation.
    pub episode: usize,
    /// Episodic return.
    pub ret: f64,
    /// Episode length.
    pub length: usize,
}

/// A run directory's description and evaluations.
#[derive(Debug, Clone, PartialEq)]
pub struct RunData {
    /// The directory.
    pub dir: PathBuf,
    /// `run.json`.
    pub info: RunInfo,
    /// `eval.csv`, in file order.
    pub evals: Vec<EvalRow>,
}

impl RunData {
    /// Reads `run.json` and `eval.csv` of a run directory.
    ///
    /// # Errors
    /// [`PlotError::Run`] without a readable `run.json`, [`PlotError::Io`] /
    /// [`PlotError::Format`] for `eval.csv`.
    pub fn load(dir: &Path) -> Result<Self, PlotError> {
        Self::load_evals(dir, "eval.csv")
    }

    /// Reads `run.json` and the evaluation log `file` (with `eval.csv`'s columns) of a run
    /// directory: e.g. `eval_online.csv`, the online actor's evaluations of a SAM run whose
    /// evaluated policy is a slow average (`policy_average`).
    ///
    /// # Errors
    /// As [`RunData::load`], for `file`.
    pub fn load_evals(dir: &Path, file: &str) -> Result<Self, PlotError> {
        let info = RunInfo::load(dir).map_err(|e| PlotError::Run {
            path: dir.display().to_string(),
            message: e.to_string(),
        })?;
        let path = dir.join(file);
        let text = std::fs::read_to_string(&path).map_err(|e| PlotError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
        let col = |name: &str| -> Result<usize, PlotError> {
            header
                .iter()
                .position(|h| h.trim() == name)
                .ok_or_else(|| PlotError::Format {
                    path: path.display().to_string(),
                    line: 1,
                    message: format!("no `{name}` column"),
                })
        };
        let (ci, ce, cr, cl) = (
            col("interactions")?,
            col("episode")?,
            col("return")?,
            col("length")?,
        );
        let mut evals = Vec::new();
        for (k, line) in lines.enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let f: Vec<&str> = line.split(',').collect();
            let bad = |message: String| PlotError::Format {
                path: path.display().to_string(),
                line: k + 2,
                message,
            };
            let get = |c: usize| {
                f.get(c)
                    .map(|s| s.trim())
                    .ok_or_else(|| bad(format!("missing column {}", c + 1)))
            };
            let num = |c: usize| -> Result<f64, PlotError> {
                let s = get(c)?;
                s.parse::<f64>()
                    .map_err(|e| bad(format!("`{s}` is not a number: {e}")))
            };
            evals.push(EvalRow {
                interactions: num(ci)? as usize,
                episode: num(ce)? as usize,
                ret: num(cr)?,
                length: num(cl)? as usize,
            });
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            info,
            evals,
        })
    }

    /// Mean return of each evaluation round, `(interactions, mean)`, in file order: a round
    /// starts at its episode 0, so behavioural cloning's per-epoch evaluations (all at 0
    /// interactions) stay apart, unlike in [`RunData::curve`].
    pub fn rounds(&self) -> Vec<(usize, f64)> {
        let mut out: Vec<(usize, f64, usize)> = Vec::new();
        for e in &self.evals {
            match out.last_mut() {
                Some(r) if e.episode != 0 => {
                    r.1 += e.ret;
                    r.2 += 1;
                }
                _ => out.push((e.interactions, e.ret, 1)),
            }
        }
        out.into_iter().map(|(x, s, n)| (x, s / n as f64)).collect()
    }

    /// The run's evaluation rounds on the normalised score `(R - R_random) / (R_expert -
    /// R_random)` ([`RunInfo::normalized_score`]), with `random` standing in for runs whose
    /// `run.json` predates `random_return` (pass the task's `EnvSpec::random_return`). `None`
    /// without an expert return or a random-policy return.
    pub fn scores(&self, random: Option<f64>) -> Option<Vec<(usize, f64)>> {
        let mut info = self.info.clone();
        if info.random_return.is_none() {
            info.random_return = random;
        }
        self.rounds()
            .into_iter()
            .map(|(x, r)| info.normalized_score(r).map(|s| (x, s)))
            .collect()
    }

    /// Mean return per evaluation, `(interactions, mean)`, in order.
    pub fn curve(&self) -> Vec<(usize, f64)> {
        let mut by: BTreeMap<usize, (f64, usize)> = BTreeMap::new();
        for e in &self.evals {
            let s = by.entry(e.interactions).or_insert((0.0, 0));
            s.0 += e.ret;
            s.1 += 1;
        }
        by.into_iter()
            .map(|(x, (s, n))| (x, s / n as f64))
            .collect()
    }
}

/// A run's evaluations summarised on the normalised score (0: random policy, 1: the expert).
#[derive(Debug, Clone, PartialEq)]
pub struct ScoreSummary {
    /// Interactions of the first evaluation at or above `0.9`.
    pub first_at_0_9: Option<usize>,
    /// The best evaluation's score.
    pub best: f64,
    /// The mean score of the last ten evaluations (fewer if the run has fewer).
    pub last10: f64,
    /// The final evaluation's score.
    pub last: f64,
}

impl ScoreSummary {
    /// The summary of `(interactions, score)` rounds in order; `None` if there are none.
    ///
    /// ```
    /// use sam::plot::ScoreSummary;
    /// let s = ScoreSummary::of(&[(100, 0.2), (200, 0.95), (300, 0.85)]).unwrap();
    /// assert_eq!(s.first_at_0_9, Some(200));
    /// assert_eq!((s.best, s.last), (0.95, 0.85));
    /// assert!((s.last10 - 2.0 / 3.0).abs() < 1e-12);
    /// ```
    pub fn of(scores: &[(usize, f64)]) -> Option<Self> {
        let last = scores.last()?.1;
        let tail = &scores[scores.len().saturating_sub(10)..];
        Some(Self {
            first_at_0_9: scores.iter().find(|s| s.1 >= 0.9).map(|s| s.0),
            best: scores.iter().map(|s| s.1).fold(f64::NEG_INFINITY, f64::max),
            last10: tail.iter().map(|s| s.1).sum::<f64>() / tail.len() as f64,
            last,
        })
    }
}

/// Drawing settings.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotOptions {
    /// Half-width of the band around each algorithm's mean, in standard deviations (0.5).
    pub band_fraction: f64,
    /// Width of one panel in pixels (900).
    pub width: u32,
    /// Height of one panel in pixels (600).
    pub height: u32,
    /// Columns of the grid figure (2).
    pub grid_columns: usize,
}

impl Default for PlotOptions {
    fn default() -> Self {
        Self {
            band_fraction: 0.5,
            width: 900,
            height: 600,
            grid_columns: 2,
        }
    }
}

/// The colour of an algorithm: SAM blue (its policy average, `sam-avg`, dark blue), GAIL green
/// (TRPO darker, PPO lighter), BC orange.
pub fn algorithm_color(algorithm: &str) -> RGBColor {
    match algorithm {
        "sam" => RGBColor(31, 119, 180),
        "sam-avg" => RGBColor(20, 40, 120),
        "gail-trpo" => RGBColor(0, 128, 0),
        "gail-ppo" => RGBColor(120, 200, 60),
        "bc" => RGBColor(255, 127, 14),
        "ddpg" => RGBColor(23, 190, 207),
        "trpo" => RGBColor(148, 103, 189),
        "ppo" => RGBColor(140, 86, 75),
        _ => RGBColor(100, 100, 100),
    }
}

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
        // The bundled font is valid; if registration ever failed, text would be missing, not
        // the plot.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

struct Series {
    algorithm: String,
    points: Vec<(f64, f64)>,
    /// `(x, mean over seeds, std over all episodes)`.
    mean: Vec<(f64, f64, f64)>,
    seeds: usize,
    /// BC: a constant (mean, std) over the x range.
    flat: Option<(f64, f64)>,
}

fn series(runs: &[&RunData]) -> Vec<Series> {
    let mut by_algo: BTreeMap<String, Vec<&RunData>> = BTreeMap::new();
    for r in runs {
        by_algo.entry(r.info.algorithm.clone()).or_default().push(r);
    }
    let mut out = Vec::new();
    for (algorithm, rs) in by_algo {
        let points = rs
            .iter()
            .flat_map(|r| {
                r.evals
                    .iter()
                    .map(|e| (e.interactions.max(1) as f64, e.ret))
            })
            .collect();
        let mut per_x: BTreeMap<usize, (Vec<f64>, Vec<f64>)> = BTreeMap::new();
        for r in &rs {
            for (x, m) in r.curve() {
                per_x.entry(x).or_default().0.push(m);
            }
            for e in &r.evals {
                per_x.entry(e.interactions).or_default().1.push(e.ret);
            }
        }
        let mean: Vec<(f64, f64, f64)> = per_x
            .iter()
            .map(|(&x, (means, all))| (x.max(1) as f64, avg(means), std(all)))
            .collect();
        let never_interacts = rs
            .iter()
            .all(|r| r.evals.iter().all(|e| e.interactions == 0));
        let flat = never_interacts.then(|| {
            // The final evaluation of each seed.
            let finals: Vec<f64> = rs
                .iter()
                .filter_map(|r| {
                    let n = r.evals.iter().filter(|e| e.episode == 0).count();
                    let per_eval = r.evals.len() / n.max(1);
                    let last = &r.evals[r.evals.len().saturating_sub(per_eval)..];
                    (!last.is_empty()).then(|| avg(&last.iter().map(|e| e.ret).collect::<Vec<_>>()))
                })
                .collect();
            (avg(&finals), std(&finals))
        });
        out.push(Series {
            algorithm,
            points,
            mean,
            seeds: rs.len(),
            flat,
        });
    }
    out
}

fn avg(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn std(v: &[f64]) -> f64 {
    let m = avg(v);
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

fn label(algorithm: &str) -> String {
    match algorithm {
        "sam" => "SAM".into(),
        "sam-avg" => "SAM, policy average".into(),
        "gail-trpo" => "GAIL (TRPO)".into(),
        "gail-ppo" => "GAIL (PPO)".into(),
        "bc" => "BC (no interactions)".into(),
        other => other.to_uppercase(),
    }
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    env: &str,
    runs: &[&RunData],
    opts: &PlotOptions,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let all = series(runs);
    let expert: Option<ExpertInfo> = runs.iter().find_map(|r| r.info.expert.clone());
    let xs: Vec<f64> = all
        .iter()
        .filter(|s| s.flat.is_none())
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .collect();
    let (x_min, x_max) = if xs.is_empty() {
        (1.0, 1e6)
    } else {
        let lo = xs.iter().copied().fold(f64::MAX, f64::min);
        let hi = xs.iter().copied().fold(f64::MIN, f64::max);
        ((lo / 1.5).max(1.0), (hi * 1.3).max(lo * 10.0))
    };
    let mut ys: Vec<f64> = all
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .collect();
    if let Some(e) = &expert {
        ys.extend([e.return_min, e.return_max, e.return_mean + e.return_std]);
    }
    if ys.is_empty() {
        return Err(PlotError::Empty(env.to_string()));
    }
    let y_lo = ys.iter().copied().fold(f64::MAX, f64::min);
    let y_hi = ys.iter().copied().fold(f64::MIN, f64::max);
    let pad = ((y_hi - y_lo) * 0.06).max(1.0);
    let seeds = all.iter().map(|s| s.seeds).max().unwrap_or(0);
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("{env}: evaluation return, up to {seeds} seed(s) per algorithm"),
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(70)
        .build_cartesian_2d((x_min..x_max).log_scale(), (y_lo - pad)..(y_hi + pad))
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc("interactions with the environment (log scale)")
        .y_desc("episodic return")
        .x_label_formatter(&|x| format_count(*x))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(draw_err)?;
    if let Some(e) = &expert {
        let red = RGBColor(214, 39, 40);
        let band = [
            (x_min, e.return_mean + e.return_std),
            (x_max, e.return_mean + e.return_std),
            (x_max, e.return_mean - e.return_std),
            (x_min, e.return_mean - e.return_std),
        ];
        chart
            .draw_series(std::iter::once(Polygon::new(band, red.mix(0.15).filled())))
            .map_err(draw_err)?;
        chart
            .draw_series(LineSeries::new(
                [(x_min, e.return_mean), (x_max, e.return_mean)],
                red.stroke_width(2),
            ))
            .map_err(draw_err)?
            .label(format!(
                "expert ({} demos): mean {:.0}, band 1 sd, dotted min, dashed max",
                e.trajectories, e.return_mean
            ))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], red.stroke_width(2)));
        chart
            .draw_series(DottedLineSeries::new(
                [(x_min, e.return_min), (x_max, e.return_min)],
                0,
                6,
                move |c| Circle::new(c, 1, red.filled()),
            ))
            .map_err(draw_err)?;
        chart
            .draw_series(DashedLineSeries::new(
                [(x_min, e.return_max), (x_max, e.return_max)],
                10,
                6,
                red.stroke_width(1),
            ))
            .map_err(draw_err)?;
    }
    for s in &all {
        let color = algorithm_color(&s.algorithm);
        let k = opts.band_fraction;
        if let Some((m, sd)) = s.flat {
            let band = [
                (x_min, m + k * sd),
                (x_max, m + k * sd),
                (x_max, m - k * sd),
                (x_min, m - k * sd),
            ];
            chart
                .draw_series(std::iter::once(Polygon::new(band, color.mix(0.2).filled())))
                .map_err(draw_err)?;
            chart
                .draw_series(DashedLineSeries::new(
                    [(x_min, m), (x_max, m)],
                    14,
                    6,
                    color.stroke_width(2),
                ))
                .map_err(draw_err)?
                .label(format!(
                    "{} x {} seeds: {m:.0}",
                    label(&s.algorithm),
                    s.seeds
                ))
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2))
                });
            continue;
        }
        chart
            .draw_series(
                s.points
                    .iter()
                    .map(|&p| Circle::new(p, 2, color.mix(0.35).filled())),
            )
            .map_err(draw_err)?;
        if s.mean.len() > 1 {
            let mut band: Vec<(f64, f64)> =
                s.mean.iter().map(|&(x, m, sd)| (x, m + k * sd)).collect();
            band.extend(s.mean.iter().rev().map(|&(x, m, sd)| (x, m - k * sd)));
            chart
                .draw_series(std::iter::once(Polygon::new(band, color.mix(0.2).filled())))
                .map_err(draw_err)?;
        }
        chart
            .draw_series(LineSeries::new(
                s.mean.iter().map(|&(x, m, _)| (x, m)),
                color.stroke_width(2),
            ))
            .map_err(draw_err)?
            .label(format!(
                "{} x {} seeds (band {k} sd)",
                label(&s.algorithm),
                s.seeds
            ))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(draw_err)?;
    Ok(())
}

fn format_count(x: f64) -> String {
    if x >= 1e6 {
        format!("{}M", trim(x / 1e6))
    } else if x >= 1e3 {
        format!("{}k", trim(x / 1e3))
    } else {
        trim(x)
    }
}

fn trim(v: f64) -> String {
    let s = format!("{v:.1}");
    s.strip_suffix(".0").map(str::to_string).unwrap_or(s)
}

enum Kind {
    Svg,
    Png,
}

fn kind(out: &Path) -> Result<Kind, PlotError> {
    match out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("svg") => Ok(Kind::Svg),
        Some("png") => Ok(Kind::Png),
        _ => Err(PlotError::OutputFormat(out.display().to_string())),
    }
}

/// Draws into `out` (SVG or PNG by extension) through a temporary file and a rename.
macro_rules! render_to {
    ($out:expr, $size:expr, |$area:ident| $body:expr) => {{
        register_font();
        let out: &Path = $out;
        let kind = kind(out)?;
        if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| PlotError::Io {
                path: dir.display().to_string(),
                message: e.to_string(),
            })?;
        }
        let name = out
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let ext = match kind {
            Kind::Svg => "svg",
            Kind::Png => "png",
        };
        // The temporary name keeps the extension: the PNG encoder picks the format from it.
        let tmp = out.with_file_name(format!(".{name}.tmp{}.{ext}", std::process::id()));
        let result: Result<(), PlotError> = match kind {
            Kind::Svg => {
                let $area = SVGBackend::new(&tmp, $size).into_drawing_area();
                $area.fill(&WHITE).map_err(draw_err)?;
                $body?;
                $area.present().map_err(draw_err)
            }
            Kind::Png => {
                let $area = BitMapBackend::new(&tmp, $size).into_drawing_area();
                $area.fill(&WHITE).map_err(draw_err)?;
                $body?;
                $area.present().map_err(draw_err)
            }
        };
        result?;
        std::fs::rename(&tmp, out).map_err(|e| PlotError::Io {
            path: out.display().to_string(),
            message: e.to_string(),
        })
    }};
}

/// Plots one task's runs (any algorithms and seeds) into `out` (`.svg` or `.png`).
///
/// # Errors
/// [`PlotError::MixedTasks`] if the runs are of several tasks, [`PlotError::Empty`] without
/// evaluations, [`PlotError::OutputFormat`] for another extension, I/O and drawing errors.
pub fn plot_task(runs: &[RunData], out: &Path, opts: &PlotOptions) -> Result<(), PlotError> {
    let tasks = tasks(runs);
    if tasks.len() > 1 {
        return Err(PlotError::MixedTasks(tasks.join(", ")));
    }
    let env = tasks
        .first()
        .cloned()
        .ok_or_else(|| PlotError::Empty("no runs".into()))?;
    let refs: Vec<&RunData> = runs.iter().collect();
    render_to!(out, (opts.width, opts.height), |area| draw_panel(
        &area, &env, &refs, opts
    ))
}

/// Plots every task of `runs` in a grid of `opts.grid_columns` columns into `out`.
///
/// # Errors
/// As [`plot_task`], except that several tasks are expected.
pub fn plot_grid(runs: &[RunData], out: &Path, opts: &PlotOptions) -> Result<(), PlotError> {
    let tasks = tasks(runs);
    if tasks.is_empty() {
        return Err(PlotError::Empty("no runs".into()));
    }
    let cols = opts.grid_columns.clamp(1, tasks.len());
    let rows = tasks.len().div_ceil(cols);
    let size = (opts.width * cols as u32, opts.height * rows as u32);
    render_to!(out, size, |area| {
        let panels = area.split_evenly((rows, cols));
        let mut r = Ok(());
        for (task, panel) in tasks.iter().zip(panels.iter()) {
            let refs: Vec<&RunData> = runs.iter().filter(|x| &x.info.env == task).collect();
            if let Err(e) = draw_panel(panel, task, &refs, opts) {
                r = Err(e);
                break;
            }
        }
        r
    })
}

/// The distinct tasks of `runs`, in first-seen order.
pub fn tasks(runs: &[RunData]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for r in runs {
        if !out.contains(&r.info.env) {
            out.push(r.info.env.clone());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(evals: &[(usize, usize, f64)], random: Option<f64>) -> RunData {
        let mut info = RunInfo::new("bc", "Task-v0", 0, 1, 0, None).unwrap();
        info.expert = Some(ExpertInfo {
            trajectories: 4,
            return_mean: 100.0,
            return_std: 0.0,
            return_min: 100.0,
            return_max: 100.0,
        });
        info.random_return = random;
        RunData {
            dir: PathBuf::new(),
            info,
            evals: evals
                .iter()
                .map(|&(interactions, episode, ret)| EvalRow {
                    interactions,
                    episode,
                    ret,
                    length: 1,
                })
                .collect(),
        }
    }

    #[test]
    fn rounds_keep_evaluations_at_the_same_interactions_apart_and_scores_normalise_them() {
        // Two BC rounds at 0 interactions, then one at 50.
        let r = run(
            &[
                (0, 0, 10.0),
                (0, 1, 30.0),
                (0, 0, 50.0),
                (0, 1, 70.0),
                (50, 0, 100.0),
            ],
            Some(10.0),
        );
        assert_eq!(r.rounds(), vec![(0, 20.0), (0, 60.0), (50, 100.0)]);
        assert_eq!(r.curve(), vec![(0, 40.0), (50, 100.0)]);
        // (R - 10) / (100 - 10).
        let s = r.scores(None).unwrap();
        assert_eq!(s, vec![(0, 10.0 / 90.0), (0, 50.0 / 90.0), (50, 1.0)]);
        // An old run.json without random_return takes the task's; without either, no score.
        let old = run(&[(0, 0, 55.0)], None);
        assert_eq!(old.scores(Some(10.0)).unwrap(), vec![(0, 0.5)]);
        assert!(old.scores(None).is_none());
        let summary = ScoreSummary::of(&s).unwrap();
        assert_eq!(summary.first_at_0_9, Some(50));
        assert_eq!(summary.last, 1.0);
    }
}
