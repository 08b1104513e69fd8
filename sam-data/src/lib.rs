//! Data for `sam`: expert demonstrations, replay memory with n-step sampling, rollout buffers.
//!
//! This crate is being built issue by issue (see `docs/ARCHITECTURE.md`).
#![warn(missing_docs)]

pub use sam_core;
