//! What a discriminator writes into a checkpoint and reads back: its network, optimiser state and
//! input statistics (`disc_norms.msgpack`), and the migration from the formats that kept the
//! statistics in the learner's state file.

use super::*;

/// Name of the discriminator's statistics file in a checkpoint (after the owner's prefix).
pub(crate) const NORMS_FILE: &str = "disc_norms.msgpack";

/// A [`Discriminator`]'s input statistics as its checkpoint file holds them.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct DiscNorms {
    /// [`Discriminator::obs_norm`].
    pub obs: ObsNormalizer,
    /// [`Discriminator::act_norm`].
    pub act: Option<ObsNormalizer>,
}

impl DiscNorms {
    /// `input` with `legacy` statistics as its `disc_norms.msgpack` when the checkpoint has no
    /// such file: a checkpoint of the formats before it (SAM's 4, GAIL's 1) kept them in the
    /// learner's state file.
    ///
    /// # Errors
    /// [`AlgoError::Checkpoint`] when the statistics cannot be encoded.
    pub(crate) fn migrate<'a>(
        legacy: Option<Self>,
        input: StateReader<'a>,
    ) -> Result<StateReader<'a>, AlgoError> {
        match legacy {
            Some(norms) if !input.contains(NORMS_FILE) => {
                let bytes = crate::records::to_msgpack(&norms)?;
                Ok(input.with_migrated(NORMS_FILE, bytes))
            }
            _ => Ok(input),
        }
    }
}

impl<B: AutodiffBackend> Discriminator<B> {
    /// Writes the discriminator's whole trainable state into a checkpoint being staged: the
    /// network as `disc.mpk`, its Adam state as `disc_opt.mpk` and its input statistics
    /// (observations, and actions with
    /// [`Discriminator::with_action_normalization`]) as `disc_norms.msgpack`, each under the
    /// writer's prefix.
    ///
    /// # Errors
    /// [`AlgoError::Io`] or [`AlgoError::Checkpoint`] when a file cannot be written.
    pub fn save_state(&self, out: &StateWriter<'_>) -> Result<(), AlgoError> {
        out.write_module("disc.mpk", &self.net)?;
        out.write_optimizer::<B, Mlp<B>, _>("disc_opt.mpk", &self.opt)?;
        let norms = DiscNorms {
            obs: self.obs_norm.clone(),
            act: self.act_norm.clone(),
        };
        out.write_value(NORMS_FILE, &norms)
    }

    /// Restores what [`Discriminator::save_state`] wrote, each file checked against its
    /// checksum. (A checkpoint written before the statistics had their own file, SAM's format 4
    /// and GAIL's format 1, kept them in the learner's state file: the learner hands them to the
    /// reader under the current name.)
    ///
    /// # Errors
    ///
    /// [`AlgoError::Checkpoint`] when a file is missing, damaged or unreadable, or when the
    /// statistics have other dimensions than this discriminator.
    pub fn load_state(
        &mut self,
        input: &StateReader<'_>,
        device: &B::Device,
    ) -> Result<(), AlgoError> {
        self.net = input.read_module("disc.mpk", self.net.clone(), device)?;
        self.opt =
            input.read_optimizer::<B, Mlp<B>, _>("disc_opt.mpk", self.opt.clone(), device)?;
        let path = input.path(NORMS_FILE);
        if !input.contains(NORMS_FILE) {
            return Err(AlgoError::Checkpoint {
                path: path.display().to_string(),
                detail: "the discriminator's input statistics are neither in this file nor \
                         in the learner's state file; the checkpoint is incomplete, resume \
                         from an earlier one or start the run again"
                    .into(),
            });
        }
        let norms: DiscNorms = input.read_value(NORMS_FILE)?;
        let dims = |n: &ObsNormalizer| n.stats.dim();
        let act_mismatch =
            matches!((&self.act_norm, &norms.act), (Some(a), Some(b)) if dims(a) != dims(b));
        if dims(&norms.obs) != dims(&self.obs_norm) || act_mismatch {
            return Err(AlgoError::Checkpoint {
                path: path.display().to_string(),
                detail: format!(
                    "discriminator statistics of {} observation dimensions{}, expected {}{}",
                    dims(&norms.obs),
                    norms.act.as_ref().map_or(String::new(), |a| format!(
                        " and {} action dimensions",
                        dims(a)
                    )),
                    dims(&self.obs_norm),
                    self.act_norm
                        .as_ref()
                        .map_or(String::new(), |a| format!(" and {}", dims(a))),
                ),
            });
        }
        self.obs_norm = norms.obs;
        // Action statistics only where this discriminator normalises actions (a checkpoint
        // written before `disc_normalize_actions` existed has none: they start afresh).
        if let (Some(norm), Some(saved)) = (self.act_norm.as_mut(), norms.act) {
            *norm = saved;
        }
        Ok(())
    }
}

/// Rewrites the checkpoint `dir` as the older `format` that kept the discriminator's statistics
/// in the learner's state files: for each `(state_file, prefix)` the statistics are moved from
/// `{prefix}disc_norms.msgpack` into the state by `put` and `meta.json` is rewritten (tests of
/// the migrations).
#[cfg(test)]
pub(crate) fn downgrade_disc_norms<T: Serialize + serde::de::DeserializeOwned>(
    dir: &std::path::Path,
    files: &[(&str, &str)],
    format: u32,
    put: impl Fn(&mut T, DiscNorms),
) {
    use crate::records::{FileEntry, from_msgpack, read_file, to_msgpack, write_file};
    let meta_path = dir.join("meta.json");
    let mut meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&meta_path).unwrap()).unwrap();
    let mut entries: Vec<FileEntry> = serde_json::from_value(meta["files"].clone()).unwrap();
    for (state_file, prefix) in files {
        let norms_file = format!("{prefix}{}", NORMS_FILE);
        let norms = from_msgpack(&read_file(dir, &norms_file, &entries).unwrap(), dir).unwrap();
        let mut state: T =
            from_msgpack(&read_file(dir, state_file, &entries).unwrap(), dir).unwrap();
        put(&mut state, norms);
        let entry = write_file(dir, state_file, &to_msgpack(&state).unwrap()).unwrap();
        std::fs::remove_file(dir.join(&norms_file)).unwrap();
        entries.retain(|e| e.name != norms_file);
        for e in &mut entries {
            if e.name == *state_file {
                *e = entry.clone();
            }
        }
    }
    meta["format"] = format.into();
    meta["files"] = serde_json::to_value(&entries).unwrap();
    std::fs::write(&meta_path, serde_json::to_string_pretty(&meta).unwrap()).unwrap();
}
