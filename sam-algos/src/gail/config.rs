//! GAIL's hyper-parameters: [`GailConfig`] and the policy optimiser it selects.

use crate::AlgoError;
use crate::adversarial::{DiscTraining, GpNorm, RewardKind, RewardSource};
use crate::nn::Activation;
pub use crate::optim::LrSchedule;
use serde::{Deserialize, Serialize};

/// Which policy optimiser GAIL's generator uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PolicyOptimizer {
    /// Trust-region policy optimisation (the original GAIL): natural gradient by conjugate
    /// gradient on exact Fisher-vector products, max-KL step, backtracking line search.
    Trpo,
    /// Proximal policy optimisation: clipped surrogate, minibatch Adam epochs, optional KL
    /// early stop.
    Ppo,
}

impl std::str::FromStr for PolicyOptimizer {
    type Err = AlgoError;
    fn from_str(s: &str) -> Result<Self, AlgoError> {
        match s.to_ascii_lowercase().as_str() {
            "trpo" => Ok(Self::Trpo),
            "ppo" => Ok(Self::Ppo),
            _ => Err(AlgoError::Config {
                field: "optimizer",
                value: s.to_string(),
                expected: "trpo or ppo",
            }),
        }
    }
}

/// GAIL hyperparameters. `Default` is the seed's figure 2 with OpenAI baselines' GAIL values
/// where the paper is silent (noted per field).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GailConfig {
    /// Parallel workers with averaged gradients (4).
    pub workers: usize,
    /// Seed; worker `k` uses `seed + 1_000_000 * k`.
    pub seed: u64,
    /// Total environment interactions over all workers.
    pub interactions: usize,
    /// Expert trajectories used (the first N of the demonstration file) (4).
    pub demos: usize,
    /// Env steps per worker per rollout (1024).
    pub rollout_steps: usize,
    /// Generator (policy) steps per iteration, each on a fresh rollout (3).
    pub g_steps: usize,
    /// Discriminator passes over the last rollout per iteration (1).
    pub d_steps: usize,
    /// Policy hidden widths (100, 100).
    pub policy_hidden: Vec<usize>,
    /// Value-function hidden widths (100, 100, as the policy).
    pub value_hidden: Vec<usize>,
    /// Hidden activation of policy and value function (tanh).
    pub activation: Activation,
    /// Initial log-std of the policy (0).
    pub init_log_std: f32,
    /// Discriminator hidden widths (100, 100).
    pub disc_hidden: Vec<usize>,
    /// Discriminator leaky ReLU slope (0.2, as SAM's).
    pub disc_leaky_slope: f64,
    /// Layer norm in the discriminator (true: the same network as SAM's).
    pub disc_layer_norm: bool,
    /// Discount (0.995).
    pub gamma: f32,
    /// GAE lambda (0.97, baselines' GAIL).
    pub gae_lambda: f32,
    /// Minibatch size of PPO, value fitting and discriminator updates (128).
    pub minibatch: usize,
    /// Entropy bonus coefficient (0).
    pub entropy_coef: f64,
    /// Standardise advantages over the whole batch of all workers (true).
    pub normalize_advantages: bool,
    /// Observation normalisation with running statistics shared by the workers (true).
    pub normalize_obs: bool,
    /// The policy optimiser (TRPO).
    pub optimizer: PolicyOptimizer,
    /// TRPO: KL radius of the trust region (0.01).
    pub max_kl: f64,
    /// TRPO: conjugate-gradient iterations (10).
    pub cg_iters: usize,
    /// TRPO: damping added to the Fisher matrix (0.1).
    pub cg_damping: f64,
    /// TRPO: line-search candidates, each `backtrack_ratio` times the previous (10).
    pub line_search_steps: usize,
    /// TRPO: step shrink factor of the line search (0.5).
    pub backtrack_ratio: f64,
    /// TRPO: accepted candidates have `KL <= kl_tolerance * max_kl` (1.5, baselines).
    pub kl_tolerance: f64,
    /// PPO: learning rate (3e-4).
    pub ppo_lr: f64,
    /// PPO: how `ppo_lr` moves over the run (`linear`: annealed to 0 at the end of the budget,
    /// as OpenAI baselines' `ppo2` does on MuJoCo; `constant`: the earlier behaviour, under
    /// which GAIL-PPO can lose a solved task late in a run, docs/DECISIONS.md).
    pub ppo_lr_schedule: LrSchedule,
    /// PPO: epochs over each rollout (10).
    pub ppo_epochs: usize,
    /// PPO: ratio clip range (0.2).
    pub ppo_clip: f64,
    /// PPO: global gradient-norm clip (0.5).
    pub ppo_max_grad_norm: f64,
    /// PPO: stop the epochs once the approximate KL exceeds `1.5 * target_kl` (none).
    pub ppo_target_kl: Option<f64>,
    /// Value function: Adam learning rate (1e-3, baselines' GAIL).
    pub vf_lr: f64,
    /// Value function: epochs over each rollout (5, baselines' GAIL).
    pub vf_epochs: usize,
    /// Discriminator learning rate (3e-4).
    pub disc_lr: f64,
    /// Gradient penalty coefficient (10).
    pub gp_coef: f64,
    /// Weight `c` of the discriminator's entropy bonus (0, the paper's): the discriminator's
    /// loss is its logistic loss minus `c` times the mean Bernoulli entropy of `D` over the
    /// update's expert and policy rows ([`crate::adversarial::discriminator_loss`]), which keeps
    /// it from becoming certain about either set. On a row it tells apart, the loss is smallest
    /// at a logit of about `1 / c`: 1e-3 (`entcoeff` of OpenAI baselines' GAIL adversary) hardly
    /// bounds it, 0.1-1 keeps `D` well inside (0, 1). The SAM authors' code has it as
    /// `ent_reg_scale`, 0 in their launchers.
    pub disc_entropy_coef: f64,
    /// Standard deviation of the discriminator's instance noise (0, the paper's): Gaussian
    /// noise added to every input of the rows each discriminator update trains on (the
    /// observations after the discriminator's normalisation, so in units of their standard
    /// deviation, and the actions), never to the rows it scores rewards for. It blurs the two
    /// sets, so the discriminator cannot tell them apart by differences smaller than the noise
    /// (Sønderby et al. 2017, "Amortised MAP inference for image super-resolution"; Arjovsky &
    /// Bottou 2017): 0.5 hides differences well below half a standard deviation. The logged
    /// discriminator statistics (`d_expert`, `d_policy`, accuracies) are those of the noisy
    /// rows the update trains on.
    pub disc_input_noise: f64,
    /// Normalise the discriminator's action inputs like its observations (false, the paper's):
    /// running mean and standard deviation of the policy and expert actions of every update,
    /// `clip((a - mean) / std, -5, 5)`
    /// ([`with_action_normalization`](crate::adversarial::Discriminator::with_action_normalization)).
    /// Raw actions let the gradient-penalised logit barely tell an expert's gentle actions
    /// from saturated ones, so an imitator may reach the expert's states with far costlier
    /// actions (Reacher, docs/RESULTS.md).
    pub disc_normalize_actions: bool,
    /// Gradient norm of the penalty (per sample).
    pub gp_norm: GpNorm,
    /// One-sided label smoothing (true).
    pub label_smoothing: bool,
    /// Reward variant: `Saturating` (the paper), `NonSaturating` or `Logit`.
    pub reward: RewardKind,
    /// Reward source: the discriminator (imitation) or the environment (plain TRPO/PPO).
    pub reward_source: RewardSource,
    /// DAC's absorbing states for the discriminator's reward ([`crate::absorbing`]; false, as
    /// the paper's GAIL): a terminating step bootstraps from the absorbing state's value
    /// `r(s_a, 0) / (1 - gamma)` instead of 0, and the discriminator sees one `(s_a, 0)` row per
    /// episode that terminated in its rollout (its input gets the indicator column; the policy
    /// and value networks are unchanged, since neither acts nor is evaluated at `s_a`). Meant
    /// with `reward = "Logit"`.
    pub absorbing_states: bool,
    /// Discriminator gradient-norm clip after averaging (5, as SAM).
    pub disc_clip_norm: f64,
    /// Behavioural-cloning epochs over the demonstrations before training (0: none).
    pub bc_epochs: usize,
    /// Behavioural-cloning learning rate (1e-3).
    pub bc_lr: f64,
    /// Evaluate every this many iterations (1).
    pub eval_every: usize,
    /// Evaluation episodes of the mean action (10).
    pub eval_episodes: usize,
    /// Write a checkpoint every this many iterations, and at the end (5 = 61 440 interactions
    /// with the defaults; 0: only at the end).
    pub checkpoint_every: usize,
    /// Also write a checkpoint when this many minutes of wall time have passed since the last
    /// one (10; 0: by iterations only), so that a long run killed early loses at most this much
    /// work. Under MPI the lead process's clock decides for every process. Checkpoints change
    /// nothing in the run: its results do not depend on when they were written.
    pub checkpoint_minutes: f64,
    /// Write TensorBoard event files into `<run_dir>/tb/` (true): every `metrics.csv` column and
    /// each evaluation's return statistics, at step = interactions ([`crate::run::tensorboard`]).
    pub tensorboard: bool,
    /// Complete checkpoints kept (2).
    pub keep_checkpoints: usize,
}

impl Default for GailConfig {
    fn default() -> Self {
        Self {
            workers: 4,
            seed: 0,
            interactions: 1_000_000,
            demos: 4,
            rollout_steps: 1024,
            g_steps: 3,
            d_steps: 1,
            policy_hidden: vec![100, 100],
            value_hidden: vec![100, 100],
            activation: Activation::Tanh,
            init_log_std: 0.0,
            disc_hidden: vec![100, 100],
            disc_leaky_slope: 0.2,
            disc_layer_norm: true,
            gamma: 0.995,
            gae_lambda: 0.97,
            minibatch: 128,
            entropy_coef: 0.0,
            normalize_advantages: true,
            normalize_obs: true,
            optimizer: PolicyOptimizer::Trpo,
            max_kl: 0.01,
            cg_iters: 10,
            cg_damping: 0.1,
            line_search_steps: 10,
            backtrack_ratio: 0.5,
            kl_tolerance: 1.5,
            ppo_lr: 3e-4,
            ppo_lr_schedule: LrSchedule::Linear,
            ppo_epochs: 10,
            ppo_clip: 0.2,
            ppo_max_grad_norm: 0.5,
            ppo_target_kl: None,
            vf_lr: 1e-3,
            vf_epochs: 5,
            disc_lr: 3e-4,
            gp_coef: 10.0,
            disc_entropy_coef: 0.0,
            disc_input_noise: 0.0,
            disc_normalize_actions: false,
            gp_norm: GpNorm::PerSample,
            label_smoothing: true,
            reward: RewardKind::Saturating,
            reward_source: RewardSource::Discriminator,
            absorbing_states: false,
            disc_clip_norm: 5.0,
            bc_epochs: 0,
            bc_lr: 1e-3,
            eval_every: 1,
            eval_episodes: 10,
            checkpoint_every: 5,
            checkpoint_minutes: 10.0,
            tensorboard: true,
            keep_checkpoints: 2,
        }
    }
}

impl GailConfig {
    /// Interactions of one iteration over all workers.
    pub fn interactions_per_iteration(&self) -> usize {
        self.workers * self.rollout_steps * self.g_steps
    }

    /// Whether anything in a run depends on its total budget: PPO's learning rate under the
    /// (default) linear `ppo_lr_schedule` runs on the fraction of `interactions` spent; TRPO
    /// has no schedule. Without one, a finished run extended to a longer budget
    /// ([`crate::resume_gail`] with `interactions`) is the run of the longer budget from the
    /// start, bit for bit; with one, the extension's rate continues on the new budget's clock.
    ///
    /// ```
    /// use sam_algos::{gail::PolicyOptimizer, GailConfig};
    /// let trpo = GailConfig { optimizer: PolicyOptimizer::Trpo, ..GailConfig::default() };
    /// assert!(!trpo.depends_on_budget());
    /// let ppo = GailConfig { optimizer: PolicyOptimizer::Ppo, ..GailConfig::default() };
    /// assert!(ppo.depends_on_budget());
    /// ```
    pub fn depends_on_budget(&self) -> bool {
        self.optimizer == PolicyOptimizer::Ppo && self.ppo_lr_schedule != LrSchedule::Constant
    }

    /// The discriminator's training settings from this config.
    pub fn disc_training(&self) -> DiscTraining {
        DiscTraining {
            lr: self.disc_lr,
            label_smoothing: self.label_smoothing,
            gp_coef: self.gp_coef,
            entropy_coef: self.disc_entropy_coef,
            input_noise: self.disc_input_noise,
            gp_norm: self.gp_norm,
            clip_norm: self.disc_clip_norm,
        }
    }

    /// Checks every field; the error names the first bad one.
    ///
    /// # Errors
    /// [`AlgoError::Config`] naming the field.
    pub fn validate(&self) -> Result<(), AlgoError> {
        let bad = |field, value: String, expected| {
            Err(AlgoError::Config {
                field,
                value,
                expected,
            })
        };
        if self.absorbing_states && self.gamma >= 1.0 {
            return bad(
                "gamma",
                format!("{} with absorbing_states", self.gamma),
                "below 1: the absorbing state's value is its reward / (1 - gamma)",
            );
        }
        let counts = [
            ("workers", self.workers),
            ("demos", self.demos),
            ("rollout_steps", self.rollout_steps),
            ("g_steps", self.g_steps),
            ("minibatch", self.minibatch),
            ("eval_every", self.eval_every),
            ("eval_episodes", self.eval_episodes),
            ("keep_checkpoints", self.keep_checkpoints),
            ("cg_iters", self.cg_iters),
            ("line_search_steps", self.line_search_steps),
            ("ppo_epochs", self.ppo_epochs),
        ];
        for (field, v) in counts {
            if v == 0 {
                return bad(field, v.to_string(), "at least 1");
            }
        }
        if !(self.checkpoint_minutes.is_finite() && self.checkpoint_minutes >= 0.0) {
            return bad(
                "checkpoint_minutes",
                self.checkpoint_minutes.to_string(),
                "a finite number of minutes >= 0 (0: by iterations only)",
            );
        }
        if self.workers > 64 {
            return bad("workers", self.workers.to_string(), "at most 64");
        }
        if self.interactions < self.interactions_per_iteration() {
            return bad(
                "interactions",
                self.interactions.to_string(),
                "at least one iteration: workers * rollout_steps * g_steps",
            );
        }
        for (field, h) in [
            ("policy_hidden", &self.policy_hidden),
            ("value_hidden", &self.value_hidden),
            ("disc_hidden", &self.disc_hidden),
        ] {
            if h.contains(&0) {
                return bad(field, format!("{h:?}"), "widths of at least 1");
            }
        }
        let unit = [
            ("gamma", f64::from(self.gamma)),
            ("gae_lambda", f64::from(self.gae_lambda)),
            ("backtrack_ratio", self.backtrack_ratio),
            ("disc_leaky_slope", self.disc_leaky_slope),
        ];
        for (field, v) in unit {
            if !(0.0..=1.0).contains(&v) {
                return bad(field, v.to_string(), "a value in [0, 1]");
            }
        }
        if !(self.backtrack_ratio > 0.0 && self.backtrack_ratio < 1.0) {
            return bad(
                "backtrack_ratio",
                self.backtrack_ratio.to_string(),
                "a value in (0, 1)",
            );
        }
        let positive = [
            ("max_kl", self.max_kl),
            ("kl_tolerance", self.kl_tolerance),
            ("ppo_lr", self.ppo_lr),
            ("ppo_clip", self.ppo_clip),
            ("ppo_max_grad_norm", self.ppo_max_grad_norm),
            ("vf_lr", self.vf_lr),
            ("disc_lr", self.disc_lr),
            ("disc_clip_norm", self.disc_clip_norm),
            ("bc_lr", self.bc_lr),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, v.to_string(), "a finite value > 0");
            }
        }
        let non_negative = [
            ("cg_damping", self.cg_damping),
            ("entropy_coef", self.entropy_coef),
            ("gp_coef", self.gp_coef),
            ("disc_entropy_coef", self.disc_entropy_coef),
            ("disc_input_noise", self.disc_input_noise),
        ];
        for (field, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, v.to_string(), "a finite value >= 0");
            }
        }
        if let Some(kl) = self.ppo_target_kl
            && !(kl.is_finite() && kl > 0.0)
        {
            return bad(
                "ppo_target_kl",
                kl.to_string(),
                "a finite value > 0, or null",
            );
        }
        if !self.init_log_std.is_finite() {
            return bad(
                "init_log_std",
                self.init_log_std.to_string(),
                "a finite value",
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The discriminator's two regularisers (entropy bonus, instance noise) are checked and
    /// reach [`DiscTraining`](crate::adversarial::DiscTraining); both are off by default.
    #[test]
    fn the_discriminator_regularisers_are_checked_and_reach_the_discriminator() {
        crate::adversarial::assert_disc_regularisers_are_checked(
            GailConfig::default().disc_training(),
            |disc_entropy_coef, disc_input_noise| {
                let cfg = GailConfig {
                    disc_entropy_coef,
                    disc_input_noise,
                    ..GailConfig::default()
                };
                (cfg.validate(), cfg.disc_training())
            },
        );
    }
}
