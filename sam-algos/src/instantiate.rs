//! The default backend's pipelines, compiled once in this crate when it builds at opt-level 0
//! or 1 (the `dev` and `test` profiles of this workspace).
//!
//! Everything in this crate is generic over the backend, so every binary that trains
//! ([`crate::CpuAutodiff`]) used to compile SAM's and GAIL's whole pipelines (learners, workers,
//! checkpoints, burn's autodiff operations) again: about a minute of CPU per test binary and
//! example, ~40 of them in `cargo test --workspace`. Below opt-level 2 rustc shares generic
//! instances between crates (`-Z share-generics` is on by default there): a binary that needs
//! `start_agent::<CpuAutodiff, _>` links the copy an upstream crate compiled instead of compiling
//! its own. Naming the entry points' default-backend instances here makes this crate compile
//! them once, and every test binary and example of a debug build reuses them.
//!
//! Only at opt-level 0 or 1 (`build.rs` sets `sam_share_generics`): optimised builds do not
//! share generics, so the copies would only cost time there. docs/DECISIONS.md ("Test builds
//! compile the default backend's pipelines once") has the measurements.

use crate::{AlgoError, Cpu, CpuAutodiff, TrainedPolicy};
use sam_core::Env;

/// The environment factory the anchored instances are made with (the pipelines below the
/// entry points do not depend on the factory's type, only on the backend).
type Factory = fn(usize) -> Result<Box<dyn Env>, AlgoError>;

/// Referenced by [`INSTANCES`], so that it (and what it names) is compiled.
fn instances() -> usize {
    use std::hint::black_box;
    // Each function pointer makes rustc compile that instance (and its callees) in this crate.
    let pointers: [*const (); 10] = [
        crate::train_sam::<CpuAutodiff, Factory> as *const (),
        crate::resume_sam::<CpuAutodiff, Factory> as *const (),
        crate::train_gail::<CpuAutodiff, Factory> as *const (),
        crate::resume_gail::<CpuAutodiff, Factory> as *const (),
        crate::train_bc::<CpuAutodiff> as *const (),
        crate::train_td3::<CpuAutodiff, dyn Env, dyn Env> as *const (),
        TrainedPolicy::<Cpu>::load as *const (),
        TrainedPolicy::<Cpu>::act_unchecked as *const (),
        crate::nn::load_actor::<Cpu> as *const (),
        crate::nn::load_policy::<Cpu> as *const (),
    ];
    pointers
        .iter()
        .filter(|p| !black_box(**p).is_null())
        .count()
}

/// Statics are always compiled: this one roots [`instances`].
#[used]
static INSTANCES: fn() -> usize = instances;
