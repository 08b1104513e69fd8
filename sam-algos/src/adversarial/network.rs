//! The discriminator network: its inputs (normalised observations and actions, instance noise,
//! statistics merged over the group), one training step, and the reward snapshot it scores with.

use super::*;

/// The adversarial reward model: an [`Mlp`] discriminator over normalised `(s, a)`, trained with
/// the logistic loss (expert = 1), one-sided label smoothing and a gradient penalty. Shared by
/// SAM and GAIL.
#[derive(Clone)]
pub struct Discriminator<B: AutodiffBackend> {
    /// The network (one logit per row).
    pub net: Mlp<B>,
    /// Its own observation statistics.
    pub obs_norm: ObsNormalizer,
    /// Its action statistics when it normalises actions too
    /// ([`Discriminator::with_action_normalization`]); `None` feeds raw actions (the paper's).
    pub act_norm: Option<ObsNormalizer>,
    pub(super) opt: OptimizerAdaptor<Adam, Mlp<B>, B>,
    pub(super) obs_dim: usize,
    pub(super) act_dim: usize,
    pub(super) kind: RewardKind,
    pub(super) normalize_obs: bool,
}

impl<B: AutodiffBackend> Discriminator<B> {
    /// A discriminator for these dimensions.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        hidden: &[usize],
        slope: f64,
        layer_norm: bool,
        kind: RewardKind,
        normalize_obs: bool,
        device: &B::Device,
    ) -> Self {
        let net = MlpConfig::new(obs_dim + act_dim, hidden.to_vec(), 1)
            .with_activation(Activation::LeakyRelu(slope))
            .with_layer_norm(layer_norm)
            .with_init(Init::HeNormal)
            .init(device);
        Self::from_net(net, obs_dim, act_dim, kind, normalize_obs)
    }

    /// A discriminator around an existing network over `obs_dim + act_dim` inputs.
    pub fn from_net(
        net: Mlp<B>,
        obs_dim: usize,
        act_dim: usize,
        kind: RewardKind,
        normalize_obs: bool,
    ) -> Self {
        Self {
            net,
            obs_norm: ObsNormalizer::new(obs_dim),
            act_norm: None,
            opt: adam(),
            obs_dim,
            act_dim,
            kind,
            normalize_obs,
        }
    }

    /// With `on`, the observation input's last column is DAC's absorbing-state indicator
    /// ([`crate::absorbing`]): the normaliser passes it and maps absorbing rows to zeros, and
    /// the gradient penalty leaves out the interpolates with the absorbing state.
    pub fn with_absorbing_states(mut self, on: bool) -> Self {
        if on {
            self.obs_norm = ObsNormalizer::with_absorbing(self.obs_dim.saturating_sub(1), true);
        }
        self
    }

    /// With `on`, actions are normalised like observations before they enter the network:
    /// `clip((a - mean) / std, -5, 5)` with running statistics of the policy and expert actions
    /// of every update (variance floor 1e-2), updated in [`Discriminator::step`] beside the
    /// observations'. Without it (the paper's and the authors' code) raw actions in `[-1, 1]`
    /// meet observations in units of their standard deviation, and the gradient penalty, which
    /// bounds the logit's slope in input units, lets the logit change far less across the range
    /// the expert's actions span than across an observation's: where the expert acts gently
    /// (Reacher's, `|a|` about 0.05), an imitator's saturated actions cost it little reward.
    pub fn with_action_normalization(mut self, on: bool) -> Self {
        self.act_norm = on.then(|| ObsNormalizer::new(self.act_dim));
        self
    }

    pub(super) fn inputs(&self, obs: &[f32], act: &[f32]) -> Vec<f32> {
        let norm = self.normalize_obs.then_some(&self.obs_norm);
        disc_inputs(
            norm,
            self.act_norm.as_ref(),
            obs,
            act,
            self.obs_dim,
            self.act_dim,
        )
    }

    /// Rewards for flat `(obs, act)` rows, computed without autodiff.
    pub fn rewards(&self, obs: &[f32], act: &[f32], device: &B::Device) -> Vec<f32> {
        self.scorer().rewards(obs, act, device)
    }

    /// A non-autodiff snapshot of the current reward function (network and statistics), which
    /// can score rows on another thread while the discriminator trains.
    pub fn scorer(&self) -> RewardScorer<B::InnerBackend> {
        RewardScorer {
            net: self.net.valid(),
            obs_norm: self.normalize_obs.then(|| self.obs_norm.clone()),
            act_norm: self.act_norm.clone(),
            obs_dim: self.obs_dim,
            act_dim: self.act_dim,
            kind: self.kind,
        }
    }

    /// The discriminator step SAM and GAIL share: merge each part's policy and expert
    /// observations (and, with [`Discriminator::with_action_normalization`], actions) into the
    /// discriminator's statistics (in part order, over `group` in rank order), then one update
    /// on all parts stacked (see [`Discriminator::update`]), then the non-finite check.
    /// `update_index` only labels the error.
    ///
    /// # Errors
    /// [`AlgoError::NonFinite`] when the loss or the penalty is not finite.
    pub fn step<G: AllReduce + ?Sized, R: Rng + ?Sized>(
        &mut self,
        parts: &mut [DiscPart<'_, R>],
        cfg: &DiscTraining,
        group: &G,
        update_index: usize,
        device: &B::Device,
    ) -> Result<DiscStats, AlgoError> {
        if self.normalize_obs {
            merge_part_rows(&mut self.obs_norm, parts, group, |p| {
                [p.policy_obs, p.expert_obs].concat()
            });
        }
        if let Some(act_norm) = &mut self.act_norm {
            merge_part_rows(act_norm, parts, group, |p| {
                [p.policy_act, p.expert_act].concat()
            });
        }
        let stats = self.update(parts, cfg, group, device);
        if !(stats.loss.is_finite() && stats.penalty.is_finite()) {
            return Err(AlgoError::NonFinite {
                what: "discriminator loss",
                value: stats.loss,
                update: update_index,
            });
        }
        Ok(stats)
    }

    /// One update on the stacked parts (each with as many expert as policy rows), gradients
    /// averaged over `group` before clipping and Adam. The loss is the mean over all rows, which
    /// equals the mean of the per-part losses for equal-sized parts; the gradient penalty's
    /// interpolates pair each part's rows, and a `GpNorm::Batch` norm is taken per part and
    /// averaged. Each part draws its expert labels (with label smoothing), then its instance
    /// noise (`cfg.input_noise > 0`: one `N(0, input_noise^2)` draw per input entry, expert
    /// rows first; with absorbing states the indicator column and the absorbing rows stay
    /// clean), then its interpolation coefficients, from its own generator.
    pub fn update<G: AllReduce + ?Sized, R: Rng + ?Sized>(
        &mut self,
        parts: &mut [DiscPart<'_, R>],
        cfg: &DiscTraining,
        group: &G,
        device: &B::Device,
    ) -> DiscStats {
        let w = self.obs_dim + self.act_dim;
        let (mut xe, mut xp, mut labels, mut interp) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        // With absorbing states, the penalty leaves out interpolates with the absorbing state
        // (`gradient_penalty_weighted`).
        let absorbing = self.obs_norm.absorbing;
        let mut gp_weights = Vec::new();
        for p in parts.iter_mut() {
            let mut e = self.inputs(p.expert_obs, p.expert_act);
            let mut q = self.inputs(p.policy_obs, p.policy_act);
            let (n_e, n_p) = (e.len() / w, q.len() / w);
            labels.extend((0..n_e).map(|_| {
                if cfg.label_smoothing {
                    p.rng.random_range(0.7..1.2)
                } else {
                    1.0f32
                }
            }));
            if cfg.input_noise > 0.0 {
                add_instance_noise(&mut e, w, self.obs_dim, absorbing, cfg.input_noise, p.rng);
                add_instance_noise(&mut q, w, self.obs_dim, absorbing, cfg.input_noise, p.rng);
            }
            let n = n_e.min(n_p);
            for r in 0..n {
                let eps: f32 = p.rng.random();
                for c in r * w..(r + 1) * w {
                    interp.push(eps * e[c] + (1.0 - eps) * q[c]);
                }
                if absorbing {
                    let obs = r * w..r * w + self.obs_dim;
                    let either = is_absorbing(&e[obs.clone()]) || is_absorbing(&q[obs]);
                    gp_weights.push(if either { 0.0 } else { 1.0 });
                }
            }
            xe.extend_from_slice(&e);
            xp.extend_from_slice(&q);
        }
        let le = self.net.forward(tensor2::<B>(&xe, w, device));
        let lp = self.net.forward(tensor2::<B>(&xp, w, device));
        let y = tensor2::<B>(&labels, 1, device);
        let (loss, bonus) = discriminator_loss(le.clone(), lp.clone(), y, cfg.entropy_coef);
        let penalty = gradient_penalty_weighted(
            &self.net,
            tensor2::<B>(&interp, w, device),
            cfg.gp_norm,
            cfg.gp_coef,
            parts.len().max(1),
            absorbing.then_some(gp_weights.as_slice()),
        );
        let stats = DiscStats {
            loss: f64::from(values(loss.clone().inner())[0]),
            penalty: f64::from(values(penalty.clone().inner().unsqueeze_dim::<2>(0))[0]),
            acc_expert: fraction(&values(le.clone().inner()), |l| l > 0.0),
            acc_policy: fraction(&values(lp.clone().inner()), |l| l < 0.0),
            d_expert: mean(&values(activation::sigmoid(le).inner())),
            d_policy: mean(&values(activation::sigmoid(lp).inner())),
        };
        let total = loss + penalty.unsqueeze_dim::<2>(0).mean();
        let total = match bonus {
            Some(bonus) => total - bonus,
            None => total,
        };
        let grads = GradientsParams::from_grads(total.backward(), &self.net);
        self.net = apply_averaged(
            &mut self.opt,
            cfg.lr,
            self.net.clone(),
            &grads,
            cfg.clip_norm,
            group,
            device,
        );
        stats
    }
}

/// A snapshot of a [`Discriminator`]'s reward function on the inner (non-autodiff) backend
/// ([`Discriminator::scorer`]).
#[derive(Debug, Clone)]
pub struct RewardScorer<B: burn::tensor::backend::Backend> {
    net: Mlp<B>,
    obs_norm: Option<ObsNormalizer>,
    act_norm: Option<ObsNormalizer>,
    obs_dim: usize,
    act_dim: usize,
    kind: RewardKind,
}

impl<B: burn::tensor::backend::Backend> RewardScorer<B> {
    /// Rewards for flat `(obs, act)` rows.
    pub fn rewards(&self, obs: &[f32], act: &[f32], device: &B::Device) -> Vec<f32> {
        let x = disc_inputs(
            self.obs_norm.as_ref(),
            self.act_norm.as_ref(),
            obs,
            act,
            self.obs_dim,
            self.act_dim,
        );
        let logits = self
            .net
            .forward(tensor2(&x, self.obs_dim + self.act_dim, device));
        values(reward_from_logits(logits, self.kind))
    }
}

impl<B: burn::tensor::backend::Backend> RewardModel<B> for RewardScorer<B> {
    /// The discriminator's reward of `(s, a)`; `s'` and the environment's reward are not used.
    fn reward(&self, t: &Transitions<B>) -> Tensor<B, 2> {
        let device = t.obs.device();
        let r = self.rewards(&values(t.obs.clone()), &values(t.action.clone()), &device);
        tensor2(&r, 1, &device)
    }
}

/// Adds `N(0, sd^2)` instance noise to every entry of the discriminator's input rows `x`
/// (`w` columns, the first `obs_dim` the observation). With `absorbing`, the observation's
/// last column is the absorbing-state indicator: it stays clean, and so do absorbing rows
/// (their all-zero observation is what marks them).
pub(super) fn add_instance_noise<R: Rng + ?Sized>(
    x: &mut [f32],
    w: usize,
    obs_dim: usize,
    absorbing: bool,
    sd: f64,
    rng: &mut R,
) {
    for row in x.chunks_exact_mut(w) {
        let skip = absorbing && is_absorbing(&row[..obs_dim]);
        for (c, v) in row.iter_mut().enumerate() {
            let z: f64 = rng.sample(rand_distr::StandardNormal);
            let clean = skip || (absorbing && c == obs_dim - 1);
            if !clean {
                *v += (z * sd) as f32;
            }
        }
    }
}

/// Merges into `norm` the rows `rows(part)` of every part, in part order, over `group` in rank
/// order (so every worker and rank ends with the same statistics).
pub(super) fn merge_part_rows<G: AllReduce + ?Sized, R: Rng + ?Sized>(
    norm: &mut ObsNormalizer,
    parts: &[DiscPart<'_, R>],
    group: &G,
    rows: impl Fn(&DiscPart<'_, R>) -> Vec<f32>,
) {
    let chunks: Vec<Vec<f32>> = parts.iter().map(rows).collect();
    for merged in crate::parallel::gather_parts(group, &chunks) {
        norm.update(&merged);
    }
}

/// The discriminator's input rows `[normalised obs, action]` from flat observations and actions
/// (the actions normalised too with `act_norm`).
pub(super) fn disc_inputs(
    norm: Option<&ObsNormalizer>,
    act_norm: Option<&ObsNormalizer>,
    obs: &[f32],
    act: &[f32],
    obs_dim: usize,
    act_dim: usize,
) -> Vec<f32> {
    let obs = match norm {
        Some(n) => n.normalized(obs),
        None => obs.to_vec(),
    };
    let normalized_act;
    let act = match act_norm {
        Some(n) => {
            normalized_act = n.normalized(act);
            normalized_act.as_slice()
        }
        None => act,
    };
    let mut x = Vec::with_capacity(obs.len() + act.len());
    for (o, a) in obs.chunks_exact(obs_dim).zip(act.chunks_exact(act_dim)) {
        x.extend_from_slice(o);
        x.extend_from_slice(a);
    }
    x
}
