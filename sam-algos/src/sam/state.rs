//! A SAM run's trainable state as the run loop sees it: the learner and the collectors it
//! owns, with their checkpoint files.
//!
//! Checkpoint layout (format 5): the learner's files once, written by learner thread 0
//! (`learner-*.mpk` for the online and target networks and the three Adam states, and
//! `learner-actor_average.mpk` for the evaluated average with `policy_average > 0`,
//! `learner-state.msgpack` for normalisers, Pop-Art statistics, parameter noise and counters;
//! `learner-disc.mpk`, `learner-disc_opt.mpk` and `learner-disc_norms.msgpack` only with the
//! adversarial reward, written by the discriminator itself; format 4 kept the
//! discriminator's statistics in the state file and is still read),
//! and per collector `k` (global rank) `c{k}-state.msgpack` (replay memory with priorities, OU
//! state, the exact positions of its two generators, the env snapshot and the observation to act on) and
//! `c{k}-perturbed.mpk`.

use super::SamStats;
use super::collector::Collector;
use super::learner::SamLearner;
use super::learner::{SamActor, SamCritic};
use crate::AlgoError;
use crate::adversarial::{DiscNorms, RewardLearner, StandardReward};
use crate::nn::{DeterministicActor, QNetwork, SavePolicy};
use crate::noise::{AdaptiveParamNoise, OuNoise};
use crate::normalize::{ObsNormalizer, PopArt};
use crate::parallel::AllReduce;
use crate::records::{StateReader, StateWriter};
use crate::run::checkpoint::{
    FileEntry, RngState, from_msgpack, module_bytes, module_from_bytes, optim_bytes,
    optim_from_bytes, read_file, to_msgpack, write_file,
};
use burn::tensor::backend::AutodiffBackend;
use sam_core::EnvSnapshot;
use sam_data::PrioritizedReplay;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The learner (of the paper's pieces, or any others) and this thread's collectors.
pub(crate) struct SamAgent<
    B: AutodiffBackend,
    G: AllReduce,
    A: SamActor<B> = DeterministicActor<B>,
    C: SamCritic<B> = QNetwork<B>,
    R: RewardLearner<B> = StandardReward<B>,
> {
    pub learner: SamLearner<B, G, A, C, R>,
    pub collectors: Vec<Collector<B::InnerBackend, A::InnerModule>>,
    pub device: B::Device,
}

#[derive(Serialize, Deserialize)]
pub(crate) struct LearnerState {
    workers: usize,
    obs_dim: usize,
    obs_norm: ObsNormalizer,
    /// The discriminator's observation statistics in format 4; `None` from format 5 on, where
    /// the discriminator writes its own `learner-disc_norms.msgpack`.
    disc_obs_norm: Option<ObsNormalizer>,
    popart: PopArt,
    param_noise: AdaptiveParamNoise,
    train_steps: usize,
    last: SamStats,
    /// The discriminator's action statistics in format 4 (`disc_normalize_actions`; absent
    /// in checkpoints written before the option); `None` from format 5 on.
    #[serde(default)]
    disc_act_norm: Option<ObsNormalizer>,
}

#[derive(Serialize, Deserialize)]
pub(crate) struct CollectorState {
    rank: usize,
    pub(crate) replay: Option<PrioritizedReplay>,
    ou: OuNoise,
    rng: RngState,
    disc_rng: RngState,
    env: EnvSnapshot,
    obs: Vec<f32>,
    /// The rewards stored with the replay's transitions (`rescore_rewards = false`, with the
    /// replay memory; `NaN` where none is stored).
    #[serde(default)]
    pub(crate) stored_rewards: Option<Vec<f32>>,
    /// Return and length of the exploration episode under way.
    #[serde(default)]
    episode: (f64, usize),
}

impl<B, G, A, C, R> crate::run::RunWorker for SamAgent<B, G, A, C, R>
where
    B: AutodiffBackend,
    G: AllReduce,
    A: SamActor<B>,
    A::InnerModule: SavePolicy,
    C: SamCritic<B>,
    R: RewardLearner<B>,
{
    type Group = G;

    fn group(&self) -> &G {
        &self.learner.group
    }

    fn act_eval(&self, obs: &[f32]) -> Vec<f32> {
        self.learner.act_eval(obs)
    }

    fn evaluates_online(&self) -> bool {
        self.learner.ac.average.is_some()
    }

    fn act_online(&self, obs: &[f32]) -> Vec<f32> {
        self.learner.act_online(obs)
    }

    fn save_policy(&self, run_dir: &Path, suffix: &str) -> Result<(), AlgoError> {
        let l = &self.learner;
        let stem = run_dir.join(format!("actor{suffix}"));
        l.evaluated_policy()
            .save_policy(&stem, l.cfg.absorbing_states)?;
        crate::run::save_obs_norm(run_dir, suffix, l.cfg.normalize_obs.then_some(&l.obs_norm))
    }

    /// Writes the learner's files (thread 0 only: every thread holds the same values) and
    /// this thread's collectors' files into a staging directory.
    fn save_state(&self, dir: &Path) -> Result<(), AlgoError> {
        let l = &self.learner;
        if l.group.rank() == 0 {
            let state = LearnerState {
                workers: l.cfg.workers,
                obs_dim: l.obs_norm.stats.dim(),
                obs_norm: l.obs_norm.clone(),
                disc_obs_norm: None,
                popart: l.ac.popart.clone(),
                param_noise: l.param_noise.clone(),
                train_steps: l.train_steps,
                last: l.last,
                disc_act_norm: None,
            };
            write_file(dir, "learner-state.msgpack", &to_msgpack(&state)?)?;
            write_file(dir, "learner-actor.mpk", &module_bytes(&l.ac.actor)?)?;
            write_file(dir, "learner-critic.mpk", &module_bytes(&l.ac.critic)?)?;
            write_file(
                dir,
                "learner-actor_target.mpk",
                &module_bytes(&l.ac.actor_target)?,
            )?;
            write_file(
                dir,
                "learner-critic_target.mpk",
                &module_bytes(&l.ac.critic_target)?,
            )?;
            if let Some(avg) = &l.ac.average {
                write_file(dir, "learner-actor_average.mpk", &module_bytes(avg)?)?;
            }
            write_file(
                dir,
                "learner-actor_opt.mpk",
                &optim_bytes::<B, A, _>(&l.ac.actor_opt)?,
            )?;
            write_file(
                dir,
                "learner-critic_opt.mpk",
                &optim_bytes::<B, C, _>(&l.ac.critic_opt)?,
            )?;
            // The reward's own files (the discriminator's: network, Adam state, statistics).
            l.reward.save_state(&StateWriter::new(dir, "learner-"))?;
        }
        for c in &self.collectors {
            let k = c.rank();
            let state = CollectorState {
                rank: k,
                replay: l.cfg.checkpoint_replay.then(|| c.replay.clone()),
                ou: c.ou.clone(),
                rng: RngState::of(&c.rng),
                disc_rng: RngState::of(&c.disc_rng),
                env: c.env().snapshot()?,
                obs: c.obs().to_vec(),
                stored_rewards: (l.cfg.checkpoint_replay && !l.cfg.rescore_rewards)
                    .then(|| c.stored_rewards()),
                episode: c.episode,
            };
            write_file(dir, &format!("c{k}-state.msgpack"), &to_msgpack(&state)?)?;
            write_file(
                dir,
                &format!("c{k}-perturbed.mpk"),
                &module_bytes(&c.perturbed)?,
            )?;
        }
        Ok(())
    }

    /// Restores the learner and this thread's collectors, every file checked against its
    /// checksum.
    fn load_state(&mut self, dir: &Path, files: &[FileEntry]) -> Result<(), AlgoError> {
        let d = self.device.clone();
        let file = |name: String| -> Result<(Vec<u8>, PathBuf), AlgoError> {
            Ok((read_file(dir, &name, files)?, dir.join(name)))
        };
        let l = &mut self.learner;
        let (bytes, p) = file("learner-state.msgpack".into())?;
        let state: LearnerState = from_msgpack(&bytes, &p)?;
        let mismatch = |p: &Path, detail: String| AlgoError::Checkpoint {
            path: p.display().to_string(),
            detail,
        };
        if state.workers != l.cfg.workers || state.obs_dim != l.obs_norm.stats.dim() {
            return Err(mismatch(
                &p,
                format!(
                    "{} workers with {} observation dimensions, expected {} with {}",
                    state.workers,
                    state.obs_dim,
                    l.cfg.workers,
                    l.obs_norm.stats.dim()
                ),
            ));
        }
        let (b, p) = file("learner-actor.mpk".into())?;
        l.ac.actor = module_from_bytes(l.ac.actor.clone(), b, &p, &d)?;
        let (b, p) = file("learner-critic.mpk".into())?;
        l.ac.critic = module_from_bytes(l.ac.critic.clone(), b, &p, &d)?;
        let (b, p) = file("learner-actor_target.mpk".into())?;
        l.ac.actor_target = module_from_bytes(l.ac.actor_target.clone(), b, &p, &d)?;
        let (b, p) = file("learner-critic_target.mpk".into())?;
        l.ac.critic_target = module_from_bytes(l.ac.critic_target.clone(), b, &p, &d)?;
        if let Some(avg) = &l.ac.average {
            let (b, p) = file("learner-actor_average.mpk".into())?;
            l.ac.average = Some(module_from_bytes(avg.clone(), b, &p, &d)?);
        }
        let (b, p) = file("learner-actor_opt.mpk".into())?;
        l.ac.actor_opt = optim_from_bytes::<B, A, _>(l.ac.actor_opt.clone(), b, &p, &d)?;
        let (b, p) = file("learner-critic_opt.mpk".into())?;
        l.ac.critic_opt = optim_from_bytes::<B, C, _>(l.ac.critic_opt.clone(), b, &p, &d)?;
        let legacy = state.disc_obs_norm.map(|obs| DiscNorms {
            obs,
            act: state.disc_act_norm,
        });
        let input = DiscNorms::migrate(legacy, StateReader::new(dir, "learner-", files))?;
        l.reward.load_state(&input, &d)?;
        l.ac.acting = burn::module::AutodiffModule::valid(&l.ac.actor);
        l.obs_norm = state.obs_norm;
        l.ac.popart = state.popart;
        l.param_noise = state.param_noise;
        l.train_steps = state.train_steps;
        l.last = state.last;
        let capacity = l.cfg.buffer_size;
        for c in &mut self.collectors {
            let k = c.rank();
            let (bytes, p) = file(format!("c{k}-state.msgpack"))?;
            let s: CollectorState = from_msgpack(&bytes, &p)?;
            if s.rank != k {
                return Err(mismatch(
                    &p,
                    format!("collector {} where {k} was expected", s.rank),
                ));
            }
            if let Some(replay) = s.replay {
                replay.validate()?;
                if replay.buffer().capacity() != capacity {
                    return Err(mismatch(
                        &p,
                        format!(
                            "replay capacity {} but the config says {capacity}",
                            replay.buffer().capacity()
                        ),
                    ));
                }
                c.replay = replay;
                c.clear_reward_cache();
                if let Some(r) = &s.stored_rewards {
                    c.restore_stored_rewards(r);
                }
            }
            c.ou = s.ou;
            c.episode = s.episode;
            c.rng = s.rng.restore();
            c.disc_rng = s.disc_rng.restore();
            c.restore_env(&s.env, s.obs)?;
            let (b, p) = file(format!("c{k}-perturbed.mpk"))?;
            c.perturbed = module_from_bytes(c.perturbed.clone(), b, &p, &d)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{CpuAutodiff, SamConfig, resume_sam, train_sam};
    use sam_data::Demonstrations;

    /// A checkpoint of format 4, where the learner's state file held the discriminator's
    /// statistics (observations and, with `disc_normalize_actions`, actions) and no
    /// `learner-disc_norms.msgpack` existed, resumes into the same run as an uninterrupted one:
    /// the statistics are taken from the state file.
    #[test]
    fn a_format_4_checkpoint_resumes_to_the_uninterrupted_run() {
        let demos = Demonstrations::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../data/demos/InvertedPendulum-v5.npz"
        ))
        .unwrap();
        let cfg = SamConfig {
            workers: 2,
            seed: 7,
            interactions: 2 * 4 * 8, // 8 iterations
            train_steps: 2,
            buffer_size: 500,
            nstep: 5,
            eval_every: 3,
            eval_episodes: 2,
            param_noise_adapt_every: 3,
            checkpoint_every: 4,
            keep_checkpoints: 2,
            disc_normalize_actions: true,
            ..SamConfig::default()
        };
        let env = |_| -> Result<Box<dyn sam_core::Env>, AlgoError> {
            Ok(Box::new(sam_envs::make("InvertedPendulum-v5").unwrap()))
        };
        let dev = Default::default();
        let tmp =
            |x: &str| std::env::temp_dir().join(format!("sam-format4-{x}-{}", std::process::id()));
        let (a, b) = (tmp("a"), tmp("b"));
        for d in [&a, &b] {
            train_sam::<CpuAutodiff, _>(env, Some(&demos), cfg.clone(), d, &dev, &|_| {}).unwrap();
        }
        let ck = b.join("checkpoints");
        std::fs::remove_dir_all(ck.join("iter-000000008")).unwrap();
        std::fs::remove_file(b.join("actor.mpk")).unwrap();
        let old = ck.join("iter-000000004");
        crate::adversarial::downgrade_disc_norms(
            &old,
            &[("learner-state.msgpack", "learner-")],
            4,
            |s: &mut LearnerState, n: DiscNorms| {
                assert!(n.act.is_some() && n.obs.stats.count() > 0.0);
                s.disc_obs_norm = Some(n.obs);
                s.disc_act_norm = n.act;
            },
        );
        assert!(!old.join("learner-disc_norms.msgpack").exists());
        resume_sam::<CpuAutodiff, _>(env, Some(&demos), &b, None, &dev, &|_| {}).unwrap();
        let read = |d: &Path, f: &str| std::fs::read(d.join(f)).unwrap();
        assert_eq!(read(&a, "eval.csv"), read(&b, "eval.csv"));
        let actor = |d: &Path| {
            let (actor, _) = crate::nn::load_actor::<crate::Cpu>(&d.join("actor"), &dev).unwrap();
            crate::optim::flat_params(&actor)
        };
        assert!(actor(&a) == actor(&b), "final actor identical");
        let meta = std::fs::read_to_string(ck.join("iter-000000008").join("meta.json")).unwrap();
        let meta: serde_json::Value = serde_json::from_str(&meta).unwrap();
        assert_eq!(meta["format"], 5, "a resumed run writes the current format");
        for d in [a, b] {
            std::fs::remove_dir_all(d).ok();
        }
    }
}
