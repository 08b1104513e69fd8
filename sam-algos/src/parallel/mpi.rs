//! The collective seam over MPI (feature `mpi`): [`MpiGroup`] is an [`AllReduce`] over
//! `MPI_COMM_WORLD`, one member per process.
//!
//! Reductions do not use `MPI_Allreduce` (whose summation order is the library's): every process
//! gathers every contribution and sums them in rank order, exactly as [`super::ThreadGroup`]
//! does, so an MPI run with `P` processes is bit-identical to a one-process run with `P` learner
//! threads, and reproducible from its seed and process count.
//!
//! MPI is initialised by the program ([`init`], which the examples call first) with the
//! `Serialized` threading level: collectives are made by one thread at a time (the learner's),
//! which may be a rayon pool thread rather than the main one. A process that no MPI launcher
//! started is not initialised at all ([`super::launched_by_mpi`]): it runs as the one-process
//! engine, without Open MPI's singleton start-up (which forks a daemon and is a known place to
//! hang).

use super::AllReduce;
use crate::AlgoError;
use mpi::Threading;
use mpi::datatype::PartitionMut;
use mpi::topology::SimpleCommunicator;
use mpi::traits::{Communicator, CommunicatorCollectives, Root};

/// MPI for the lifetime of the program: finalised when dropped. Hold it in `main`, and end it
/// with [`MpiSession::finish`], which ends the whole job when this process fails.
pub struct MpiSession {
    _universe: Option<mpi::environment::Universe>,
}

impl std::fmt::Debug for MpiSession {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("MpiSession")
    }
}

impl MpiSession {
    /// Ends the program's use of MPI with its outcome. On success, or in a world of one
    /// process, MPI is finalised and `result` returned. An error in a world of several
    /// processes is printed (`Error on MPI rank R of P: ...`) and ends the whole job
    /// (`MPI_Abort`) instead: the other processes may be waiting for this one in a collective,
    /// and finalising would wait for them forever. Hold the session for the whole program and
    /// pass `main`'s outcome through this:
    ///
    /// ```no_run
    /// # fn train() -> Result<(), sam_algos::AlgoError> { Ok(()) }
    /// fn main() -> Result<(), sam_algos::AlgoError> {
    ///     let mpi = sam_algos::parallel::mpi::init()?;
    ///     mpi.finish(train())
    /// }
    /// ```
    pub fn finish<T, E: std::fmt::Display>(self, result: Result<T, E>) -> Result<T, E> {
        if let (Err(e), Some(group)) = (&result, MpiGroup::world()) {
            eprintln!(
                "Error on MPI rank {} of {}: {e}",
                group.rank(),
                group.size()
            );
            group.abort(1);
        }
        drop(self);
        result
    }
}

/// Initialises MPI (threading level `Serialized`) if an MPI launcher started this process
/// ([`super::launched_by_mpi`]); otherwise MPI is left alone and runs behave as without the
/// feature (one process). Set `SAM_MPI=1` for a launcher that sets none of
/// [`super::LAUNCHER_VARIABLES`]: without MPI, every process it starts would run a whole run of
/// its own.
///
/// # Errors
/// [`AlgoError::Config`] if `SAM_MPI` has another value than `0` or `1`, MPI was already
/// initialised, or it does not offer the threading level.
pub fn init() -> Result<MpiSession, AlgoError> {
    if !super::launched_by_mpi(|name| std::env::var(name).ok())? {
        return Ok(MpiSession { _universe: None });
    }
    let (universe, level) =
        mpi::initialize_with_threading(Threading::Serialized).ok_or(AlgoError::Config {
            field: "mpi",
            value: "initialised twice".into(),
            expected: "one call of sam_algos::parallel::mpi::init per program",
        })?;
    if level < Threading::Serialized {
        return Err(AlgoError::Config {
            field: "mpi",
            value: format!("threading level {level:?}"),
            expected: "an MPI library with MPI_THREAD_SERIALIZED",
        });
    }
    Ok(MpiSession {
        _universe: Some(universe),
    })
}

/// This process's member of `MPI_COMM_WORLD`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MpiGroup {
    rank: usize,
    size: usize,
}

impl MpiGroup {
    /// The world group, if MPI is initialised (by [`init`]) and the world has more than one
    /// process; `None` otherwise (a one-process run needs no MPI).
    pub fn world() -> Option<Self> {
        if !mpi::environment::is_initialized() || mpi::environment::is_finalized() {
            return None;
        }
        let w = SimpleCommunicator::world();
        let size = usize::try_from(w.size()).ok()?;
        (size > 1).then(|| Self {
            rank: usize::try_from(w.rank()).unwrap_or(0),
            size,
        })
    }

    /// Ends the whole job with `code` after a rank failed, so that no other rank waits for it
    /// in a collective forever.
    pub fn abort(&self, code: i32) -> ! {
        SimpleCommunicator::world().abort(code)
    }

    fn all_gather_equal(&self, values: &[f32]) -> Vec<f32> {
        let mut all = vec![0.0f32; values.len() * self.size];
        SimpleCommunicator::world().all_gather_into(values, &mut all[..]);
        all
    }
}

impl AllReduce for MpiGroup {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.size
    }
    fn mean(&self, values: &mut [f32]) {
        let n = values.len();
        let all = self.all_gather_equal(values);
        let size = self.size as f32;
        for (i, v) in values.iter_mut().enumerate() {
            let mut s = 0.0f32;
            for w in 0..self.size {
                s += all[w * n + i];
            }
            *v = s / size;
        }
    }
    fn broadcast(&self, values: &mut [f32]) {
        SimpleCommunicator::world()
            .process_at_rank(0)
            .broadcast_into(values);
    }
    fn gather(&self, values: &[f32]) -> Vec<Vec<f32>> {
        let world = SimpleCommunicator::world();
        let mut counts = vec![0i32; self.size];
        let mine = i32::try_from(values.len()).unwrap_or(i32::MAX);
        world.all_gather_into(&mine, &mut counts[..]);
        let displs: Vec<i32> = counts
            .iter()
            .scan(0i32, |at, &c| {
                let d = *at;
                *at += c;
                Some(d)
            })
            .collect();
        let total: usize = counts.iter().map(|&c| c as usize).sum();
        let mut buf = vec![0.0f32; total];
        {
            let mut part = PartitionMut::new(&mut buf[..], &counts[..], &displs[..]);
            world.all_gather_varcount_into(values, &mut part);
        }
        counts
            .iter()
            .zip(&displs)
            .map(|(&c, &d)| buf[d as usize..(d + c) as usize].to_vec())
            .collect()
    }
}
