//! Running statistics, observation normalisation and Pop-Art.

use crate::nn::Mlp;
use burn::tensor::backend::Backend;
use serde::{Deserialize, Serialize};

/// Running mean and variance per dimension (Chan et al.'s parallel algorithm), mergeable so that
/// workers can combine their statistics in a fixed order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    mean: Vec<f64>,
    var: Vec<f64>,
    count: f64,
}

impl RunningMeanStd {
    /// Empty statistics of `dim` dimensions (mean 0, variance 1, count 0).
    pub fn new(dim: usize) -> Self {
        Self {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 0.0,
        }
    }

    /// Dimensions.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Means.
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// Population variances.
    pub fn var(&self) -> &[f64] {
        &self.var
    }

    /// Number of samples seen.
    pub fn count(&self) -> f64 {
        self.count
    }

    /// Adds a batch of rows (`[rows * dim]`, row-major). Non-multiple lengths ignore the tail.
    pub fn update(&mut self, batch: &[f32]) {
        let d = self.dim();
        let n = batch.len() / d;
        if n == 0 {
            return;
        }
        let mut mean = vec![0.0; d];
        for row in batch.chunks_exact(d) {
            for (m, &x) in mean.iter_mut().zip(row) {
                *m += f64::from(x);
            }
        }
        mean.iter_mut().for_each(|m| *m /= n as f64);
        let mut var = vec![0.0; d];
        for row in batch.chunks_exact(d) {
            for ((v, &x), m) in var.iter_mut().zip(row).zip(&mean) {
                *v += (f64::from(x) - m).powi(2);
            }
        }
        var.iter_mut().for_each(|v| *v /= n as f64);
        self.merge(&Self {
            mean,
            var,
            count: n as f64,
        });
    }

    /// Merges another set of statistics into this one (exact, order-dependent only in rounding).
    pub fn merge(&mut self, other: &Self) {
        if other.count == 0.0 {
            return;
        }
        if self.count == 0.0 {
            *self = other.clone();
            return;
        }
        let total = self.count + other.count;
        for i in 0..self.dim() {
            let delta = other.mean[i] - self.mean[i];
            let m2 = self.var[i] * self.count
                + other.var[i] * other.count
                + delta * delta * self.count * other.count / total;
            self.mean[i] += delta * other.count / total;
            self.var[i] = m2 / total;
        }
        self.count = total;
    }
}

/// Observation normaliser: `clip((x - mean) / std, -clip, clip)` with
/// `std = sqrt(max(var, var_floor))` (the original uses `var_floor = 1e-2`, clip 5).
///
/// With `absorbing` (DAC's absorbing states, [`crate::absorbing`]) the rows it normalises carry
/// one more column after the observation, the absorbing-state indicator: it passes unchanged,
/// and a row whose indicator is set is the absorbing state, which normalises to zeros (DAC
/// defines it in normalised coordinates). The statistics stay over the observation columns.
///
/// ```
/// use sam_algos::normalize::ObsNormalizer;
/// let mut n = ObsNormalizer::with_absorbing(1, true);
/// n.update(&[0.0, 0.0, 2.0, 0.0, 50.0, 1.0]); // the absorbing row (indicator 1) is not counted
/// assert_eq!(n.stats.mean(), &[1.0]);
/// assert_eq!(n.normalized(&[3.0, 0.0, 7.0, 1.0]), vec![2.0, 0.0, 0.0, 1.0]);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObsNormalizer {
    /// The statistics (of the observation columns).
    pub stats: RunningMeanStd,
    /// Clipping range of normalised values.
    pub clip: f32,
    /// Smallest variance used.
    pub var_floor: f64,
    /// Rows end with the absorbing-state indicator (see above; absent in files written before
    /// it existed: `false`).
    #[serde(default)]
    pub absorbing: bool,
}

impl ObsNormalizer {
    /// A normaliser of `dim` dimensions with clip 5 and variance floor 1e-2.
    pub fn new(dim: usize) -> Self {
        Self::with_absorbing(dim, false)
    }

    /// A normaliser of `dim` observation dimensions whose rows carry the absorbing-state
    /// indicator after them when `absorbing`.
    pub fn with_absorbing(dim: usize, absorbing: bool) -> Self {
        Self {
            stats: RunningMeanStd::new(dim),
            clip: 5.0,
            var_floor: 1e-2,
            absorbing,
        }
    }

    /// The width of the rows it normalises: the observation's, plus the indicator's column.
    pub fn width(&self) -> usize {
        self.stats.dim() + usize::from(self.absorbing)
    }

    /// Merges rows of [`ObsNormalizer::width`] columns into the statistics; absorbing rows and
    /// the indicator column are left out.
    pub fn update(&mut self, rows: &[f32]) {
        if !self.absorbing {
            self.stats.update(rows);
            return;
        }
        let d = self.stats.dim();
        let real: Vec<f32> = rows
            .chunks_exact(d + 1)
            .filter(|r| !crate::absorbing::is_absorbing(r))
            .flat_map(|r| r[..d].iter().copied())
            .collect();
        self.stats.update(&real);
    }

    /// Normalises rows of [`ObsNormalizer::width`] columns in place.
    pub fn normalize(&self, rows: &mut [f32]) {
        let d = self.stats.dim();
        let scale: Vec<f64> = self
            .stats
            .var()
            .iter()
            .map(|v| 1.0 / v.max(self.var_floor).sqrt())
            .collect();
        for row in rows.chunks_exact_mut(self.width()) {
            if self.absorbing && crate::absorbing::is_absorbing(row) {
                row[..d].fill(0.0);
                continue;
            }
            for i in 0..d {
                let z = ((f64::from(row[i]) - self.stats.mean()[i]) * scale[i]) as f32;
                row[i] = z.clamp(-self.clip, self.clip);
            }
        }
    }

    /// A normalised copy.
    pub fn normalized(&self, rows: &[f32]) -> Vec<f32> {
        let mut v = rows.to_vec();
        self.normalize(&mut v);
        v
    }
}

/// Pop-Art (van Hasselt et al. 2016): adaptive rescaling of value targets that preserves the
/// network's unnormalised outputs.
///
/// The critic's last layer predicts normalised values `n(s, a)`; the value is
/// `sigma * n + mu`. After the target statistics change from `(mu, sigma)` to `(mu', sigma')`,
/// [`PopArt::rescale`] sets `W <- W sigma / sigma'` and `b <- (sigma b + mu - mu') / sigma'` so
/// that `sigma' n' + mu' == sigma n + mu` for every input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PopArt {
    /// Running statistics of the targets.
    pub stats: RunningMeanStd,
    /// Smallest standard deviation used.
    pub std_floor: f64,
}

impl Default for PopArt {
    fn default() -> Self {
        Self {
            stats: RunningMeanStd::new(1),
            std_floor: 1e-4,
        }
    }
}

impl PopArt {
    /// `(mu, sigma)` now.
    pub fn mean_std(&self) -> (f64, f64) {
        (
            self.stats.mean()[0],
            self.stats.var()[0].sqrt().max(self.std_floor),
        )
    }

    /// Normalises targets.
    pub fn normalize(&self, y: &[f32]) -> Vec<f32> {
        let (mu, sigma) = self.mean_std();
        y.iter()
            .map(|&v| ((f64::from(v) - mu) / sigma) as f32)
            .collect()
    }

    /// De-normalises predictions.
    pub fn denormalize(&self, n: &[f32]) -> Vec<f32> {
        let (mu, sigma) = self.mean_std();
        n.iter()
            .map(|&v| (f64::from(v) * sigma + mu) as f32)
            .collect()
    }

    /// Rescales the output layer of `net` from statistics `old` to `new` (`(mu, sigma)` pairs):
    /// [`Mlp::rescale_output`].
    pub fn rescale<B: Backend>(net: Mlp<B>, old: (f64, f64), new: (f64, f64)) -> Mlp<B> {
        net.rescale_output(old, new)
    }

    /// Adds targets to the statistics and returns `(old, new)` `(mu, sigma)` for
    /// [`PopArt::rescale`].
    pub fn update(&mut self, targets: &[f32]) -> ((f64, f64), (f64, f64)) {
        let old = self.mean_std();
        self.stats.update(targets);
        (old, self.mean_std())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_stats_match_batch_stats_and_merge() {
        let data: Vec<f32> = (0..30)
            .map(|i| (i as f32 * 0.37).sin() * 3.0 + i as f32 * 0.1)
            .collect();
        let mut a = RunningMeanStd::new(3);
        for chunk in data.chunks(9) {
            a.update(chunk); // 3 rows, 3 rows, 3 rows, 1 row
        }
        let mut b = RunningMeanStd::new(3);
        b.update(&data[..15]);
        let mut c = RunningMeanStd::new(3);
        c.update(&data[15..]);
        b.merge(&c);
        for i in 0..3 {
            let col: Vec<f64> = data
                .iter()
                .skip(i)
                .step_by(3)
                .map(|&x| f64::from(x))
                .collect();
            let m = col.iter().sum::<f64>() / col.len() as f64;
            let v = col.iter().map(|x| (x - m).powi(2)).sum::<f64>() / col.len() as f64;
            for s in [&a, &b] {
                assert!((s.mean()[i] - m).abs() < 1e-9 && (s.var()[i] - v).abs() < 1e-9);
            }
        }
        assert_eq!(a.count(), 10.0);
    }

    #[test]
    fn normalizer_clips() {
        let mut n = ObsNormalizer::new(1);
        n.stats.update(&[0.0, 2.0]); // mean 1, var 1
        assert_eq!(n.normalized(&[3.0, 1.0, 100.0]), vec![2.0, 0.0, 5.0]);
    }
}
