//! SAM's hyper-parameters, validated once.

use crate::AlgoError;
use crate::adversarial::GpNorm;
use crate::adversarial::{DiscTraining, RewardKind, RewardSource};
use crate::optim::LrSchedule;
use serde::{Deserialize, Serialize};

/// Named starting points for a [`SamConfig`]: the paper's settings and the variants the
/// project measured against them (`docs/RESULTS.md`). Every field can still be changed after.
///
/// ```
/// use sam_algos::sam::{SamConfig, SamPreset};
/// let p: SamPreset = "rescore".parse().unwrap();
/// assert!(SamConfig::preset(p).rescore_rewards);
/// assert_eq!(SamConfig::preset(SamPreset::Paper), SamConfig::default());
/// // The error names every preset (its list is written out beside `ALL`).
/// let err = "fast".parse::<SamPreset>().unwrap_err().to_string();
/// for p in SamPreset::ALL {
///     assert!(err.contains(p.name()) && p.name().parse::<SamPreset>().ok() == Some(p));
/// }
/// // A preset sets only its own fields, and resets those another preset set.
/// let dac = SamPreset::Dac.config_with(SamConfig { seed: 7, ..SamConfig::preset(SamPreset::Td3) });
/// assert!(dac.absorbing_states && !dac.twin_critic && dac.seed == 7);
/// assert_eq!(dac.reward, sam_algos::adversarial::RewardKind::Logit);
/// assert_eq!(SamPreset::Paper.config_with(dac), SamConfig { seed: 7, ..SamConfig::default() });
/// let ent = SamPreset::Entropy.config_with(SamConfig::preset(SamPreset::Dac));
/// assert!(ent.disc_entropy_coef == 1.0 && !ent.absorbing_states);
/// assert_eq!(SamPreset::Paper.config_with(ent), SamConfig::default());
/// let loco = SamConfig::preset("locomotion".parse().unwrap());
/// assert_eq!(loco, SamConfig { policy_average: 1e-4, ..SamConfig::preset(SamPreset::Td3) });
/// assert_eq!(SamPreset::Td3.config_with(loco), SamConfig::preset(SamPreset::Td3));
/// let reach = SamConfig::preset("reaching".parse().unwrap());
/// let dac = SamConfig::preset(SamPreset::Dac);
/// let dac_plus = SamConfig { policy_average: 1e-4, disc_normalize_actions: true, ..dac.clone() };
/// assert_eq!(reach, dac_plus);
/// assert_eq!(SamPreset::Dac.config_with(reach), dac);
/// let td3bc = SamConfig::preset("td3bc".parse().unwrap());
/// let loco = SamConfig::preset(SamPreset::Locomotion);
/// assert_eq!(td3bc, SamConfig { actor_bc_alpha: 2.5, ..loco.clone() });
/// assert_eq!(SamPreset::Locomotion.config_with(td3bc), loco);
/// let reachbc = SamConfig::preset("reachingbc".parse().unwrap());
/// let reach = SamConfig::preset(SamPreset::Reaching);
/// assert_eq!(reachbc, SamConfig { actor_bc_alpha: 1.0, ..reach.clone() });
/// assert_eq!(SamPreset::Reaching.config_with(reachbc), reach);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SamPreset {
    /// The paper's settings where it states them, the authors' code's where it does not
    /// (`SamConfig::default()`): among them rewards scored once at collection.
    #[default]
    Paper,
    /// The paper's settings with every window's rewards re-scored by the current
    /// discriminator at every update (`rescore_rewards = true`; this project's default before
    /// 2026-12-18).
    Rescore,
    /// The paper's settings with TD3's three changes to the actor-critic (Fujimoto et al.
    /// 2018): a twin critic, target policy smoothing (0.2, clipped at 0.5) and the actor and
    /// targets updated every second critic update.
    Td3,
    /// The paper's settings with DAC's treatment of termination (Kostrikov et al. 2019):
    /// absorbing states ([`crate::absorbing`], `absorbing_states = true`) and the
    /// discriminator's logit as the reward (`reward = "Logit"`, a reward of either sign).
    Dac,
    /// The paper's settings with the discriminator's entropy bonus (`disc_entropy_coef = 1`,
    /// `docs/DECISIONS.md`): its loss minus the mean Bernoulli entropy of `D`, which keeps it
    /// from certainty on the rows it tells apart, so the reward stays larger and flatter on the
    /// policy's rows.
    Entropy,
    /// The best configuration without a behavioural-cloning term measured for Hopper and
    /// Walker2d (`docs/RESULTS.md`, "Ablations"; with the term
    /// it is [`SamPreset::Td3Bc`]): the [`SamPreset::Td3`] changes plus a slow
    /// average of the actor as the run's policy (`policy_average = 1e-4`). Over seeds 0-4 it
    /// lifts the mean of the last ten evaluations over `paper` on both tasks (the average's:
    /// Hopper 0.83 -> 0.89, Walker2d 0.49 -> 0.64), but it reaches the expert later on Hopper,
    /// is slower on InvertedPendulum and worse on InvertedDoublePendulum within 50 000
    /// interactions, so it is not the default.
    Locomotion,
    /// The best configuration without a behavioural-cloning term measured for Reacher
    /// (`docs/RESULTS.md`, "Ablations"; with the term it is
    /// [`SamPreset::ReachingBc`]): the [`SamPreset::Dac`] reward (the logit; Reacher never
    /// terminates, so its absorbing states never occur there) with the discriminator's actions
    /// normalised like its observations (`disc_normalize_actions = true`) and the slow average of
    /// the actor (`policy_average = 1e-4`). On Reacher's seeds 0-4 it reaches 0.9 of the expert on
    /// every seed (online median 22 400 interactions) and lifts the mean of the last ten
    /// evaluations from `paper`'s 0.62 to 0.889 (averaged 0.895; 2 of 5 seeds at 0.9); its
    /// policies' summed squared actions per episode are 1.4-2.8, the other presets' 2-21 (the
    /// expert's 0.8). Not the default: the action normalisation slows `paper` down on the
    /// pendulums, and `dac` was better on two Hopper seeds of three, worse on one.
    Reaching,
    /// [`SamPreset::Locomotion`] with TD3+BC's behavioural-cloning term in the actor's loss
    /// (Fujimoto & Gu 2021, `actor_bc_alpha = 2.5`: [`SamConfig::actor_bc_alpha`]), which holds
    /// the actor to the expert's actions on the expert's states while it learns from the
    /// critic. **Not the paper's algorithm**: SAM's actor-critic and discriminator with a BC
    /// regulariser, in the family of DAPG and Nair et al. (2018). The best configuration
    /// measured for Hopper and Walker2d, the first that reaches their experts and stays there
    /// (`docs/RESULTS.md`, "The presets with a behavioural-cloning term", seeds 0-4, 200 000
    /// interactions): on Walker2d the average first scores 0.9 at a median of 43 200 interactions, 29x fewer than GAIL,
    /// and its last ten are 0.95, 4 of 5 seeds at 0.9 (`locomotion`: 0.64); on Hopper 35 200,
    /// 14x fewer, and 0.93, 5 of 5 (`locomotion`: 0.89). On the pendulums it is worse than
    /// `paper` (the slow average trails an actor that learns within a few thousand
    /// interactions), on Reacher below [`SamPreset::ReachingBc`]. Needs demonstrations of the
    /// expert's actions.
    Td3Bc,
    /// [`SamPreset::Reaching`] with TD3+BC's behavioural-cloning term in the actor's loss at a
    /// stronger pull than [`SamPreset::Td3Bc`]'s (`actor_bc_alpha = 1`; no TD3 changes). **Not
    /// the paper's algorithm**, like `td3bc`. The best configuration measured for Reacher
    /// (`docs/RESULTS.md`, "The presets with a behavioural-cloning term", Reacher): over seeds
    /// 0-4 the average first scores 0.9 at a median of 22 400 interactions (23.6x fewer than GAIL-PPO), and its last
    /// ten of 100 000 interactions are 0.92-0.96 on every seed, 0.90-0.94 on seeds 5-8 (of
    /// 50 000: 3 of 5 seeds at 0.9; `reaching` alone: 2 of 5). Not measured beyond Reacher: on
    /// the locomotion tasks `td3bc` is the preset with the term.
    ReachingBc,
}

impl SamPreset {
    /// Every preset, in the order `--help` lists them.
    pub const ALL: [SamPreset; 9] = [
        SamPreset::Paper,
        SamPreset::Rescore,
        SamPreset::Td3,
        SamPreset::Dac,
        SamPreset::Entropy,
        SamPreset::Locomotion,
        SamPreset::Reaching,
        SamPreset::Td3Bc,
        SamPreset::ReachingBc,
    ];

    /// `base` with the fields that distinguish the presets (`rescore_rewards`, `twin_critic`,
    /// `target_noise`, `target_noise_clip`, `actor_delay`, `absorbing_states`, `reward`,
    /// `disc_entropy_coef`, `policy_average`, `disc_normalize_actions`, `actor_bc_alpha`) set to
    /// this preset's values; every other field is kept.
    pub fn config_with(self, base: SamConfig) -> SamConfig {
        let paper = SamConfig::default();
        let base = SamConfig {
            rescore_rewards: paper.rescore_rewards,
            twin_critic: paper.twin_critic,
            target_noise: paper.target_noise,
            target_noise_clip: paper.target_noise_clip,
            actor_delay: paper.actor_delay,
            absorbing_states: paper.absorbing_states,
            reward: paper.reward,
            disc_entropy_coef: paper.disc_entropy_coef,
            policy_average: paper.policy_average,
            disc_normalize_actions: paper.disc_normalize_actions,
            actor_bc_alpha: paper.actor_bc_alpha,
            ..base
        };
        match self {
            Self::Paper => base,
            Self::Rescore => SamConfig {
                rescore_rewards: true,
                ..base
            },
            Self::Td3 => SamConfig {
                twin_critic: true,
                target_noise: 0.2,
                target_noise_clip: 0.5,
                actor_delay: 2,
                ..base
            },
            Self::Locomotion => SamConfig {
                policy_average: 1e-4,
                ..Self::Td3.config_with(base)
            },
            Self::Dac => SamConfig {
                absorbing_states: true,
                reward: RewardKind::Logit,
                ..base
            },
            Self::Entropy => SamConfig {
                disc_entropy_coef: 1.0,
                ..base
            },
            Self::Reaching => SamConfig {
                policy_average: 1e-4,
                disc_normalize_actions: true,
                ..Self::Dac.config_with(base)
            },
            Self::Td3Bc => SamConfig {
                actor_bc_alpha: 2.5,
                ..Self::Locomotion.config_with(base)
            },
            Self::ReachingBc => SamConfig {
                actor_bc_alpha: 1.0,
                ..Self::Reaching.config_with(base)
            },
        }
    }

    /// The name `--preset` takes.
    pub fn name(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Rescore => "rescore",
            Self::Td3 => "td3",
            Self::Dac => "dac",
            Self::Entropy => "entropy",
            Self::Locomotion => "locomotion",
            Self::Reaching => "reaching",
            Self::Td3Bc => "td3bc",
            Self::ReachingBc => "reachingbc",
        }
    }
}

impl std::fmt::Display for SamPreset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for SamPreset {
    type Err = AlgoError;
    fn from_str(s: &str) -> Result<Self, AlgoError> {
        Self::ALL
            .into_iter()
            .find(|p| p.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| AlgoError::Config {
                field: "preset",
                value: s.to_string(),
                expected: "one of: paper, rescore, td3, dac, entropy, locomotion, reaching, td3bc, reachingbc",
            })
    }
}

/// How a discriminator window ([`SamConfig::disc_policy_window`]) enters the reward updates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DiscWindowRows {
    /// Every reward update draws its policy rows from the window instead of the whole replay:
    /// `d_steps` updates per training step, all against the recent policy.
    #[default]
    Replace,
    /// As the authors' `--window` (`sam.py`): each of the `d_steps` updates on rows of the whole
    /// replay is preceded by one on rows of the window, so a training step makes `2 * d_steps`
    /// reward updates, half of them against the recent policy.
    Extra,
}

/// SAM hyperparameters. `Default` is the paper's setting (the [`SamPreset::Paper`] preset).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SamConfig {
    /// Parallel workers (collectors), each with its own env, seed, replay buffer, priorities
    /// and noise (4). Their networks are one learner that updates on their stacked sub-batches.
    pub workers: usize,
    /// Learner threads the workers are split over (1). Each thread updates on its workers'
    /// sub-batches and averages gradients and statistics with the others, as MPI processes
    /// would; `threads = workers` is the engine of one thread per worker. One thread is fastest
    /// on a small machine (docs/BENCHMARKS.md); `workers` must be a multiple of it.
    /// **Not a speed setting only**: one thread takes the loss over all workers' rows in one
    /// batched product, `T` threads sum `T` partial gradients, and the two round differently,
    /// so runs with different `threads` are different realisations of the same algorithm (each
    /// reproducible). `mpirun -np P` with `threads = 1` gives the run of `threads = P` bit for
    /// bit (docs/MPI.md); `update_threads` never changes a number.
    pub threads: usize,
    /// Threads of each learner thread's compute pool (2): within an update the actor's and the
    /// critic's gradients, and the window rewards and the bootstrap values, are computed
    /// concurrently. A speed setting only: runs are identical for every value.
    pub update_threads: usize,
    /// Seed; worker `k` uses `seed + 1_000_000 * k`.
    pub seed: u64,
    /// Total environment interactions over all workers.
    pub interactions: usize,
    /// Expert trajectories used (the first N of the demonstration file).
    pub demos: usize,
    /// Env steps per worker per iteration (4).
    pub rollout_steps: usize,
    /// Training steps per iteration (20).
    pub train_steps: usize,
    /// Discriminator updates per training step (1).
    pub d_steps: usize,
    /// Actor-critic updates per training step (3).
    pub g_steps: usize,
    /// Actor hidden widths (64, 64).
    pub actor_hidden: Vec<usize>,
    /// Critic hidden widths (64, 64).
    pub critic_hidden: Vec<usize>,
    /// Discriminator hidden widths (64, 64).
    pub disc_hidden: Vec<usize>,
    /// Leaky ReLU slope of all three networks (0.2).
    pub leaky_slope: f64,
    /// Layer norm after hidden activations in all three networks (true).
    pub layer_norm: bool,
    /// Actor learning rate (1e-4).
    pub actor_lr: f64,
    /// Critic learning rate (1e-3).
    pub critic_lr: f64,
    /// Schedule of the actor's and the critic's learning rates over the interaction budget
    /// (`Constant`, the paper's; `Linear`: annealed to 0 at the end of the budget, as PPO's
    /// rate in OpenAI baselines, so that the policy settles instead of drifting late in a
    /// run). The discriminator's rate stays constant.
    pub lr_schedule: LrSchedule,
    /// Discriminator learning rate (3e-4).
    pub disc_lr: f64,
    /// Schedule of both exploration noises over the interaction budget, with the factors of
    /// [`LrSchedule`] (`Constant`, the paper's; `Linear`: the OU noise added to the actions and
    /// the parameter perturbation's std are scaled by the fraction of the budget left, so
    /// that late in a run the replay fills with the policy's own, nearly noise-free actions and
    /// the discriminator can no longer tell the policy by its noise from the deterministic
    /// expert). Adaptation of the parameter noise is unchanged: it keeps measuring the
    /// unscaled perturbation. Evaluation is always noise-free.
    pub noise_schedule: LrSchedule,
    /// Polyak rate of the target networks (0.01).
    pub tau: f64,
    /// Polyak rate of a slow average of the actor, `avg <- (1 - rate) avg + rate actor` after
    /// every actor update, that is the run's policy: evaluations, `actor.mpk` and
    /// `actor_best.mpk` use it (0: no average; the online actor is evaluated and saved, as in
    /// the paper). Training is unchanged: the collectors explore with the online actor and the
    /// targets bootstrap with the target actor, so a run with an average learns exactly as the
    /// same seed without one. With the paper's 60 actor updates per 16 interactions, a rate of
    /// `1e-4` averages over about 2 700 interactions: enough to smooth the single-evaluation
    /// collapses of a policy that has reached the expert, at the cost of lagging a policy that
    /// is still improving by about as much.
    pub policy_average: f64,
    /// Discount (0.99).
    pub gamma: f32,
    /// Minibatch size (32).
    pub batch_size: usize,
    /// Replay capacity per worker (100 000).
    pub buffer_size: usize,
    /// n-step lookahead (96).
    pub nstep: usize,
    /// Weight of the 1-step TD loss (1).
    pub td1_weight: f64,
    /// Weight of the n-step TD loss (1).
    pub tdn_weight: f64,
    /// L2 weight decay on the critic's hidden weights (1e-3).
    pub critic_weight_decay: f64,
    /// TD3's clipped double Q (Fujimoto et al. 2018): two critic heads trained towards the same
    /// targets, bootstrap values from the smaller target head, the actor ascending the first
    /// head (false: the paper's single critic).
    pub twin_critic: bool,
    /// TD3's target policy smoothing: the std of the Gaussian noise added to the target
    /// actor's actions in the bootstrap values, as a fraction of each action dimension's
    /// half-range (0: none, the paper; TD3: 0.2).
    pub target_noise: f64,
    /// The clip of that noise, in the same units (TD3: 0.5).
    pub target_noise_clip: f64,
    /// The actor and the target networks update at every `actor_delay`-th actor-critic update,
    /// the critic at every one (1: the paper; TD3: 2).
    pub actor_delay: usize,
    /// Actor-critic updates before the actor's first (0, the paper's): until then only the
    /// critic learns (its targets still move at every `actor_delay`-th update), so that it
    /// knows the initial or cloned actor's values before its gradient moves the actor. DAC's
    /// `policy_updates_delay` (1 000 critic updates).
    pub actor_warmup: usize,
    /// A behavioural-cloning term in the actor's loss, in TD3+BC's form (Fujimoto & Gu 2021) on
    /// the demonstrations' rows (0, the paper's: no such term; TD3+BC and the `td3bc` preset:
    /// 2.5; the `reachingbc` preset: 1). The actor then minimises
    /// `-lambda * mean Q(s, mu(s)) + mean (mu(s_E) - a_E)^2` with
    /// `lambda = actor_bc_alpha / mean |Q(s, mu(s))|` (over the update's replay rows, in return
    /// units, held constant), the squared error taken over `batch_size` expert rows per
    /// collector drawn with its replay generator (absorbing rows left out): larger values
    /// weigh the critic more. The Q term's scale does not depend on the reward's, so one value
    /// carries across tasks. Needs demonstrations. Not in the paper: the way DAPG and Nair et
    /// al. (2018) keep an actor near the demonstrations while it learns from a critic.
    pub actor_bc_alpha: f64,
    /// Global gradient-norm clip after averaging over workers (5).
    pub clip_norm: f64,
    /// Normalise returns: critic targets are standardised with running statistics (true).
    pub normalize_returns: bool,
    /// Pop-Art: rescale the critic's output layer when the statistics move (true).
    pub popart: bool,
    /// Normalise observations with running statistics shared across workers, clipped to +-5.
    pub normalize_obs: bool,
    /// The observation statistics of the actor and the critic are the demonstrations' alone,
    /// fixed for the run (false: running statistics of every observation acted on, the
    /// authors'; ValueDICE normalises with the expert's statistics in the same way). States
    /// far from the expert's then normalise to large values (clipped at +-5) instead of
    /// widening the statistics every later input is scaled by. Needs `normalize_obs` and
    /// demonstrations. The discriminator keeps its own running statistics.
    pub obs_stats_from_demos: bool,
    /// Reward scaling factor (1).
    pub reward_scale: f32,
    /// Prioritised replay (true, as the original launcher).
    pub prioritized_replay: bool,
    /// Priority exponent (0.3).
    pub per_alpha: f64,
    /// Importance-sampling exponent (1.0).
    pub per_beta: f64,
    /// Added to `|td_1 + td_n|` to form priorities (1e-6).
    pub per_eps: f64,
    /// Target action-space std of adaptive parameter noise (0.2; 0 disables).
    pub param_noise_std: f64,
    /// Training steps between parameter-noise adaptations (40).
    pub param_noise_adapt_every: usize,
    /// Ornstein-Uhlenbeck sigma (0.2; 0 disables).
    pub ou_sigma: f64,
    /// Ornstein-Uhlenbeck theta (0.15).
    pub ou_theta: f64,
    /// Ornstein-Uhlenbeck dt (0.01).
    pub ou_dt: f64,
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
    /// A window of the `disc_policy_window` newest transitions of each worker's replay that
    /// discriminator updates draw their policy rows from, uniformly, as `disc_window_rows`
    /// says (0, the paper's: no window, every update draws from the whole replay). The expert
    /// rows and the actor-critic's batches are unchanged. With rewards stored at collection,
    /// a discriminator that contrasts the expert with the whole history of the run is mostly
    /// taught what the early policies did wrong, and scores a policy that is close to the
    /// expert about as highly as the expert; against the latest policy's rows it learns what
    /// still tells the current policy apart. The authors' code has it as `--window` (off in
    /// their launchers). Measured on Hopper (2 500, both forms, two seeds): no gain, each form
    /// lowers at least one seed (docs/RESULTS.md). At most `buffer_size`; with `workers`
    /// collectors the window spans `workers * disc_policy_window` interactions.
    pub disc_policy_window: usize,
    /// How the window's rows enter the reward updates when `disc_policy_window > 0`
    /// (`Replace`: they replace the whole replay's; `Extra`: the authors' `--window`).
    pub disc_window_rows: DiscWindowRows,
    /// Gradient norm of the penalty (per sample; `Batch` reproduces the original).
    pub gp_norm: GpNorm,
    /// One-sided label smoothing: expert labels drawn from `U(0.7, 1.2)` (true).
    pub label_smoothing: bool,
    /// Reward variant: `Saturating` (the paper), `NonSaturating` or `Logit`.
    pub reward: RewardKind,
    /// Reward source: the discriminator (imitation, default) or the env (plain RL).
    pub reward_source: RewardSource,
    /// Treat time-limit truncations as terminal, like the original code (false: bootstrap).
    pub truncation_as_terminal: bool,
    /// DAC's absorbing states ([`crate::absorbing`]): termination enters an absorbing state
    /// whose reward the discriminator learns, instead of ending the targets with a value of 0
    /// (false, as the paper). The networks then take `obs_dim + 1` inputs. Needs
    /// `truncation_as_terminal = false`; meant with a reward of either sign
    /// (`reward = "Logit"`, DAC's), since with `Saturating` the absorbing reward can only fall
    /// to 0, the value termination has without it.
    pub absorbing_states: bool,
    /// When the discriminator scores the transitions of the critic's targets. `false`
    /// (default, the `paper` preset): each transition is scored once, right after it is
    /// collected, and that reward is stored with it, as the authors' code does (`sam.py`:
    /// `stored_rew = d.get_reward(ob, ac)` goes into the replay memory); old transitions keep
    /// their old discriminators' rewards. `true` (the `rescore` preset): every update
    /// re-scores every member of its sampled n-step windows with the current discriminator, so
    /// all targets use the latest reward (as DAC relabels its batches); on long episodes that
    /// is most of an update's arithmetic (about twice the wall time on Hopper). Only matters
    /// with the adversarial reward.
    pub rescore_rewards: bool,
    /// Behavioural-cloning epochs of the actor over the demonstrations before training (0; the
    /// seed found no consistent benefit for SAM). On Walker2d the clone is lost within a few
    /// hundred interactions (docs/RESULTS.md, "Ablations"): the first
    /// observations move the running statistics it was fitted under (`obs_stats_from_demos`
    /// fixes them), then the first updates from a critic that has not learned its values drag
    /// it off (`actor_warmup` delays them, which was not enough).
    pub bc_epochs: usize,
    /// Behavioural-cloning learning rate (1e-3).
    pub bc_lr: f64,
    /// Evaluate every this many iterations (100).
    pub eval_every: usize,
    /// Evaluation episodes of the noise-free actor (10).
    pub eval_episodes: usize,
    /// Write a checkpoint every this many iterations, and at the end (500 iterations = 8 000
    /// interactions with 4 workers, a few minutes of training; 0: only at the end).
    pub checkpoint_every: usize,
    /// Also write a checkpoint when this many minutes of wall time have passed since the last
    /// one (10; 0: by iterations only), so that a long run killed early loses at most this much
    /// work. Under MPI the lead process's clock decides for every process. Checkpoints change
    /// nothing in the run: its results do not depend on when they were written.
    pub checkpoint_minutes: f64,
    /// Write TensorBoard event files into `<run_dir>/tb/` (true): every `metrics.csv` column and
    /// each evaluation's return statistics, at step = interactions ([`crate::run::tensorboard`]).
    pub tensorboard: bool,
    /// Complete checkpoints kept; older ones are deleted (2).
    pub keep_checkpoints: usize,
    /// Include the replay memories in checkpoints (true; without them a resumed run refills
    /// its buffers and is no longer bit-identical to an uninterrupted one).
    pub checkpoint_replay: bool,
}

impl Default for SamConfig {
    fn default() -> Self {
        Self {
            workers: 4,
            threads: 1,
            update_threads: 2,
            seed: 0,
            interactions: 1_000_000,
            demos: 4,
            rollout_steps: 4,
            train_steps: 20,
            d_steps: 1,
            g_steps: 3,
            actor_hidden: vec![64, 64],
            critic_hidden: vec![64, 64],
            disc_hidden: vec![64, 64],
            leaky_slope: 0.2,
            layer_norm: true,
            actor_lr: 1e-4,
            critic_lr: 1e-3,
            lr_schedule: LrSchedule::Constant,
            noise_schedule: LrSchedule::Constant,
            disc_lr: 3e-4,
            tau: 0.01,
            policy_average: 0.0,
            gamma: 0.99,
            batch_size: 32,
            buffer_size: 100_000,
            nstep: 96,
            td1_weight: 1.0,
            tdn_weight: 1.0,
            critic_weight_decay: 1e-3,
            twin_critic: false,
            target_noise: 0.0,
            target_noise_clip: 0.5,
            actor_delay: 1,
            actor_warmup: 0,
            actor_bc_alpha: 0.0,
            clip_norm: 5.0,
            normalize_returns: true,
            popart: true,
            normalize_obs: true,
            obs_stats_from_demos: false,
            reward_scale: 1.0,
            prioritized_replay: true,
            per_alpha: 0.3,
            per_beta: 1.0,
            per_eps: 1e-6,
            param_noise_std: 0.2,
            param_noise_adapt_every: 40,
            ou_sigma: 0.2,
            ou_theta: 0.15,
            ou_dt: 0.01,
            gp_coef: 10.0,
            disc_entropy_coef: 0.0,
            disc_input_noise: 0.0,
            disc_normalize_actions: false,
            disc_policy_window: 0,
            disc_window_rows: DiscWindowRows::Replace,
            gp_norm: GpNorm::PerSample,
            label_smoothing: true,
            reward: RewardKind::Saturating,
            reward_source: RewardSource::Discriminator,
            truncation_as_terminal: false,
            absorbing_states: false,
            rescore_rewards: false,
            bc_epochs: 0,
            bc_lr: 1e-3,
            eval_every: 100,
            eval_episodes: 10,
            checkpoint_every: 500,
            checkpoint_minutes: 10.0,
            tensorboard: true,
            keep_checkpoints: 2,
            checkpoint_replay: true,
        }
    }
}

impl SamConfig {
    /// The config of a named preset.
    pub fn preset(preset: SamPreset) -> Self {
        preset.config_with(Self::default())
    }

    /// The width of the networks' observation input for a task of `obs_dim` observation
    /// dimensions: `obs_dim`, plus the absorbing-state indicator with `absorbing_states`.
    pub fn net_obs_dim(&self, obs_dim: usize) -> usize {
        obs_dim + usize::from(self.absorbing_states)
    }

    /// Whether observations merge into the actor-critic's statistics as they come (the
    /// collected ones, and the demonstrations before cloning): `normalize_obs` without
    /// `obs_stats_from_demos`, whose statistics are fixed at construction.
    pub(crate) fn running_obs_stats(&self) -> bool {
        self.normalize_obs && !self.obs_stats_from_demos
    }

    /// Whether anything in a run depends on its total budget: a linear `lr_schedule` or
    /// `noise_schedule` runs on the fraction of `interactions` spent. Without one, a finished
    /// run extended to a longer budget ([`crate::resume_sam`] with `interactions`) is the run of
    /// the longer budget from the start, bit for bit; with one, the extension's schedules
    /// continue on the new budget's clock (the rate and noise jump back up), a different run.
    ///
    /// ```
    /// use sam_algos::{optim::LrSchedule, SamConfig};
    /// assert!(!SamConfig::default().depends_on_budget());
    /// let annealed = SamConfig { noise_schedule: LrSchedule::Linear, ..SamConfig::default() };
    /// assert!(annealed.depends_on_budget());
    /// ```
    pub fn depends_on_budget(&self) -> bool {
        self.lr_schedule != LrSchedule::Constant || self.noise_schedule != LrSchedule::Constant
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
            clip_norm: self.clip_norm,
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
        if self.absorbing_states && self.truncation_as_terminal {
            return bad(
                "truncation_as_terminal",
                "true with absorbing_states".into(),
                "false: absorbing states bootstrap through time limits (DAC)",
            );
        }
        if self.obs_stats_from_demos && !self.normalize_obs {
            return bad(
                "obs_stats_from_demos",
                "true".into(),
                "false without normalize_obs (there are no statistics to fix)",
            );
        }
        if !(self.actor_bc_alpha.is_finite() && self.actor_bc_alpha >= 0.0) {
            return bad(
                "actor_bc_alpha",
                self.actor_bc_alpha.to_string(),
                "a finite value >= 0 (0: no behavioural-cloning term)",
            );
        }
        if !(self.bc_lr.is_finite() && self.bc_lr > 0.0) {
            return bad("bc_lr", self.bc_lr.to_string(), "a finite value > 0");
        }
        if !(self.checkpoint_minutes.is_finite() && self.checkpoint_minutes >= 0.0) {
            return bad(
                "checkpoint_minutes",
                self.checkpoint_minutes.to_string(),
                "a finite number of minutes >= 0 (0: by iterations only)",
            );
        }
        for (field, v) in [
            ("workers", self.workers),
            ("update_threads", self.update_threads),
            ("interactions", self.interactions),
            ("demos", self.demos),
            ("rollout_steps", self.rollout_steps),
            ("train_steps", self.train_steps),
            ("g_steps", self.g_steps),
            ("batch_size", self.batch_size),
            ("buffer_size", self.buffer_size),
            ("nstep", self.nstep),
            ("param_noise_adapt_every", self.param_noise_adapt_every),
            ("actor_delay", self.actor_delay),
            ("eval_every", self.eval_every),
            ("keep_checkpoints", self.keep_checkpoints),
            ("eval_episodes", self.eval_episodes),
        ] {
            if v == 0 {
                return bad(field, "0".into(), "at least 1");
            }
        }
        for (field, h) in [
            ("actor_hidden", &self.actor_hidden),
            ("critic_hidden", &self.critic_hidden),
            ("disc_hidden", &self.disc_hidden),
        ] {
            if h.is_empty() || h.contains(&0) {
                return bad(field, format!("{h:?}"), "non-empty, positive widths");
            }
        }
        for (field, v) in [
            ("actor_lr", self.actor_lr),
            ("critic_lr", self.critic_lr),
            ("disc_lr", self.disc_lr),
            ("clip_norm", self.clip_norm),
            ("target_noise_clip", self.target_noise_clip),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return bad(field, v.to_string(), "a positive, finite value");
            }
        }
        for (field, v) in [
            ("td1_weight", self.td1_weight),
            ("tdn_weight", self.tdn_weight),
            ("critic_weight_decay", self.critic_weight_decay),
            ("param_noise_std", self.param_noise_std),
            ("ou_sigma", self.ou_sigma),
            ("ou_theta", self.ou_theta),
            ("gp_coef", self.gp_coef),
            ("disc_entropy_coef", self.disc_entropy_coef),
            ("disc_input_noise", self.disc_input_noise),
            ("per_eps", self.per_eps),
            ("target_noise", self.target_noise),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(field, v.to_string(), "a non-negative, finite value");
            }
        }
        if self.threads == 0 || !self.workers.is_multiple_of(self.threads) {
            return bad(
                "threads",
                self.threads.to_string(),
                "a divisor of workers (at least 1)",
            );
        }
        if !(self.leaky_slope >= 0.0 && self.leaky_slope < 1.0) {
            return bad(
                "leaky_slope",
                self.leaky_slope.to_string(),
                "a slope in [0, 1)",
            );
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return bad("tau", self.tau.to_string(), "a Polyak rate in (0, 1]");
        }
        if !(self.policy_average >= 0.0 && self.policy_average <= 1.0) {
            return bad(
                "policy_average",
                self.policy_average.to_string(),
                "a Polyak rate in [0, 1] (0: no average)",
            );
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad("gamma", self.gamma.to_string(), "a discount in [0, 1]");
        }
        if !(0.0..=1.0).contains(&self.per_alpha) || !(0.0..=1.0).contains(&self.per_beta) {
            return bad(
                "per_alpha/per_beta",
                format!("{}/{}", self.per_alpha, self.per_beta),
                "exponents in [0, 1]",
            );
        }
        if !(self.ou_dt > 0.0 && self.ou_dt.is_finite()) {
            return bad("ou_dt", self.ou_dt.to_string(), "a positive time step");
        }
        if !(self.reward_scale.is_finite() && self.reward_scale > 0.0) {
            return bad(
                "reward_scale",
                self.reward_scale.to_string(),
                "a positive scale",
            );
        }
        if self.disc_policy_window > self.buffer_size {
            return bad(
                "disc_policy_window",
                format!(
                    "{} with buffer_size {}",
                    self.disc_policy_window, self.buffer_size
                ),
                "0 (the whole replay) or at most buffer_size transitions",
            );
        }
        if self.td1_weight == 0.0 && self.tdn_weight == 0.0 {
            return bad(
                "td1_weight",
                "0".into(),
                "at least one of td1_weight and tdn_weight > 0",
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The discriminator's policy window is at most the replay: a larger one is refused with
    /// the field named, the largest and 0 (the whole replay) pass.
    #[test]
    fn the_discriminator_window_is_at_most_the_replay() {
        let with = |w| SamConfig {
            disc_policy_window: w,
            buffer_size: 1000,
            ..SamConfig::default()
        };
        assert!(with(0).validate().is_ok() && with(1000).validate().is_ok());
        match with(1001).validate() {
            Err(AlgoError::Config { field, value, .. }) => {
                assert_eq!(
                    (field, value.as_str()),
                    ("disc_policy_window", "1001 with buffer_size 1000")
                );
            }
            other => panic!("{other:?}"),
        }
    }

    /// The discriminator's two regularisers (entropy bonus, instance noise) are checked and
    /// reach [`DiscTraining`](crate::adversarial::DiscTraining); both are off by default.
    #[test]
    fn the_discriminator_regularisers_are_checked_and_reach_the_discriminator() {
        crate::adversarial::assert_disc_regularisers_are_checked(
            SamConfig::default().disc_training(),
            |disc_entropy_coef, disc_input_noise| {
                let cfg = SamConfig {
                    disc_entropy_coef,
                    disc_input_noise,
                    ..SamConfig::default()
                };
                (cfg.validate(), cfg.disc_training())
            },
        );
    }
}
