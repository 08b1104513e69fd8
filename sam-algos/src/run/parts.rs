//! What a run gives a user's parts function: the task's dimensions, the run's config and the
//! device, for `train_sam_with` and `train_gail_with` alike.

use burn::tensor::backend::AutodiffBackend;
use sam_core::BoxSpace;

/// What a parts function of `sam::train_sam_with` or `gail::train_gail_with` builds one
/// learner's pieces from. `C` is the algorithm's config (`SamConfig`, `GailConfig`); each
/// algorithm adds `paper_parts()`, its paper's pieces for the context.
#[derive(Debug)]
pub struct PartsContext<'a, B: AutodiffBackend, C> {
    /// The task's observation width (without DAC's absorbing-state indicator).
    pub obs_dim: usize,
    /// The action box.
    pub action_space: &'a BoxSpace,
    /// The run's config (from `config.json` when the run resumes).
    pub cfg: &'a C,
    /// The device of the learner.
    pub device: &'a B::Device,
}
