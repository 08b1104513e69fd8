//! Collective operations between workers: gradient averaging and statistics gathering.
//!
//! [`AllReduce`] is the seam a multi-machine engine (MPI, NCCL, TCP) can implement later; the
//! default [`ThreadGroup`] joins worker threads of one process. Reductions always combine
//! contributions in rank order, so results are bit-identical on every worker and reproducible.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};

/// Collective operations among `size()` workers. Every worker must call the same operations in
/// the same order (they block until all have arrived).
pub trait AllReduce: Send {
    /// This worker's rank in `0..size()`.
    fn rank(&self) -> usize;
    /// Number of workers.
    fn size(&self) -> usize;
    /// Replaces `values` by the element-wise mean over workers (summed in rank order).
    fn mean(&self, values: &mut [f32]);
    /// Every worker's `values`, in rank order.
    fn gather(&self, values: &[f32]) -> Vec<Vec<f32>>;
    /// Replaces `values` by rank 0's (the initial parameters: no member depends on initialising
    /// exactly as rank 0 did). The default gathers; values of another length are left alone.
    fn broadcast(&self, values: &mut [f32]) {
        if self.size() > 1 {
            let all = self.gather(values);
            if let Some(first) = all.first().filter(|f| f.len() == values.len()) {
                values.copy_from_slice(first);
            }
        }
    }
}

/// The trivial group of one worker.
#[derive(Debug, Clone, Copy, Default)]
pub struct Single;

impl AllReduce for Single {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn mean(&self, _values: &mut [f32]) {}
    fn gather(&self, values: &[f32]) -> Vec<Vec<f32>> {
        vec![values.to_vec()]
    }
}

struct Shared {
    slots: Mutex<Vec<Vec<f32>>>,
    barrier: AbortableBarrier,
}

/// The payload a worker unwinds with when its group was aborted (another worker failed): the
/// runner recognises it and reports the other worker's error instead.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GroupAborted;

/// A reusable barrier that can be aborted, so that one worker's error cannot leave the others
/// blocked forever.
///
/// Waiters first spin briefly on the generation counter, then yield, and only then sleep on the
/// condition variable: with one thread per core the others usually arrive within microseconds,
/// and a futex sleep and wake-up per barrier cost more than the work between two barriers.
struct AbortableBarrier {
    state: Mutex<(usize, u64)>,
    generation: AtomicU64,
    cv: Condvar,
    size: usize,
    aborted: AtomicBool,
}

/// Busy-wait rounds (`spin_loop` hints) before a waiter starts yielding.
const SPINS: u32 = 200;
/// `yield_now` rounds before a waiter sleeps on the condition variable.
const YIELDS: u32 = 100;

impl AbortableBarrier {
    fn new(size: usize) -> Self {
        Self {
            state: Mutex::new((0, 0)),
            generation: AtomicU64::new(0),
            cv: Condvar::new(),
            size,
            aborted: AtomicBool::new(false),
        }
    }

    fn check(&self) {
        if self.aborted.load(Ordering::SeqCst) {
            // Not a panic: no message, no hook; the runner turns it into the failing worker's
            // error.
            std::panic::resume_unwind(Box::new(GroupAborted));
        }
    }

    fn wait(&self) {
        self.check();
        let mut g = self.state.lock().unwrap_or_else(|p| p.into_inner());
        let generation = g.1;
        g.0 += 1;
        if g.0 == self.size {
            g.0 = 0;
            g.1 += 1;
            self.generation.store(g.1, Ordering::SeqCst);
            self.cv.notify_all();
            return;
        }
        drop(g);
        let passed = || {
            self.generation.load(Ordering::SeqCst) != generation
                || self.aborted.load(Ordering::SeqCst)
        };
        for k in 0..SPINS + YIELDS {
            if passed() {
                self.check();
                return;
            }
            if k < SPINS {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
        let mut g = self.state.lock().unwrap_or_else(|p| p.into_inner());
        while g.1 == generation && !self.aborted.load(Ordering::SeqCst) {
            g = self.cv.wait(g).unwrap_or_else(|p| p.into_inner());
        }
        drop(g);
        self.check();
    }

    fn abort(&self) {
        self.aborted.store(true, Ordering::SeqCst);
        let _g = self.state.lock().unwrap_or_else(|p| p.into_inner());
        self.cv.notify_all();
    }
}

/// Worker threads of one process; create with [`ThreadGroup::new`] and hand one member to each
/// thread.
#[derive(Clone)]
pub struct ThreadGroup {
    rank: usize,
    size: usize,
    shared: Arc<Shared>,
}

impl std::fmt::Debug for ThreadGroup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ThreadGroup(rank {} of {})", self.rank, self.size)
    }
}

impl ThreadGroup {
    /// `size` members, ranks `0..size`.
    pub fn new(size: usize) -> Vec<Self> {
        let size = size.max(1);
        let shared = Arc::new(Shared {
            slots: Mutex::new(vec![Vec::new(); size]),
            barrier: AbortableBarrier::new(size),
        });
        (0..size)
            .map(|rank| Self {
                rank,
                size,
                shared: shared.clone(),
            })
            .collect()
    }

    /// Aborts the group: every member blocked in (or later entering) a collective call unwinds
    /// with [`GroupAborted`]. Called by the runner when a worker fails.
    pub fn abort(&self) {
        self.shared.barrier.abort();
    }

    fn exchange(&self, values: &[f32]) -> Vec<Vec<f32>> {
        if self.size == 1 {
            return vec![values.to_vec()];
        }
        {
            let mut slots = self.shared.slots.lock().unwrap_or_else(|p| p.into_inner());
            slots[self.rank] = values.to_vec();
        }
        self.shared.barrier.wait();
        let all = self
            .shared
            .slots
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone();
        // Nobody may overwrite a slot before everyone has read it.
        self.shared.barrier.wait();
        all
    }
}

impl AllReduce for ThreadGroup {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.size
    }
    fn mean(&self, values: &mut [f32]) {
        if self.size == 1 {
            return;
        }
        let all = self.exchange(values);
        let n = self.size as f32;
        for (i, v) in values.iter_mut().enumerate() {
            let mut s = 0.0f32;
            for w in &all {
                s += w[i];
            }
            *v = s / n;
        }
    }
    fn gather(&self, values: &[f32]) -> Vec<Vec<f32>> {
        self.exchange(values)
    }
}

/// Every member's `parts` (any number each, of any lengths), flattened in rank order and, within
/// a member, in part order: the global order of the collectors when each member owns a
/// consecutive range of them. With one member this is just `parts`.
pub(crate) fn gather_parts<G: AllReduce + ?Sized>(group: &G, parts: &[Vec<f32>]) -> Vec<Vec<f32>> {
    if group.size() == 1 {
        return parts.to_vec();
    }
    // Length-prefixed parts in one message (lengths below 2^24 are exact in f32).
    let mut msg = Vec::with_capacity(parts.iter().map(|p| p.len() + 1).sum::<usize>() + 1);
    msg.push(parts.len() as f32);
    for p in parts {
        msg.push(p.len() as f32);
        msg.extend_from_slice(p);
    }
    let mut out = Vec::new();
    for m in group.gather(&msg) {
        let mut k = 1;
        for _ in 0..m[0] as usize {
            let n = m[k] as usize;
            out.push(m[k + 1..k + 1 + n].to_vec());
            k += 1 + n;
        }
    }
    out
}

/// Runs `f` inside a one-thread rayon pool: burn's CPU backends hand every op to rayon, and for
/// networks this small the hand-offs cost more than they save (3-7x slower, burn-notes).
///
/// # Errors
/// [`crate::AlgoError::Io`] if the pool cannot be built.
pub fn single_threaded<T: Send>(f: impl FnOnce() -> T + Send) -> Result<T, crate::AlgoError> {
    in_pool(1, f)
}

/// Runs `f` inside a rayon pool of `threads` threads (see [`single_threaded`]).
///
/// # Errors
/// [`crate::AlgoError::Io`] if the pool cannot be built.
pub fn in_pool<T: Send>(
    threads: usize,
    f: impl FnOnce() -> T + Send,
) -> Result<T, crate::AlgoError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| crate::AlgoError::Io {
            path: "rayon pool".into(),
            message: e.to_string(),
        })?;
    Ok(pool.install(f))
}

#[cfg(feature = "mpi")]
pub mod mpi;

/// The environment variable that overrides [`launched_by_mpi`]: `1` initialises MPI in any
/// case (a singleton world of one without a launcher), `0` never.
pub const SAM_MPI: &str = "SAM_MPI";

/// Variables one of which every common MPI launcher sets in the processes it starts: Open MPI's
/// `mpirun` (`OMPI_COMM_WORLD_SIZE`), PMIx launchers such as `prterun` and `srun --mpi=pmix`
/// (`PMIX_RANK`), MPICH's and Intel MPI's Hydra, MVAPICH and `srun --mpi=pmi2` (`PMI_RANK`,
/// `PMI_SIZE`, `PMI_FD`, `MV2_COMM_WORLD_SIZE`).
pub const LAUNCHER_VARIABLES: [&str; 6] = [
    "OMPI_COMM_WORLD_SIZE",
    "PMIX_RANK",
    "PMI_RANK",
    "PMI_SIZE",
    "PMI_FD",
    "MV2_COMM_WORLD_SIZE",
];

/// Whether this process should initialise MPI (in a build with the feature `mpi`; see
/// `parallel::mpi::init`), read from its environment through `var`
/// (`|name| std::env::var(name).ok()` for the real one): [`SAM_MPI`] if set, otherwise whether
/// any of [`LAUNCHER_VARIABLES`] is set.
///
/// # Errors
/// [`crate::AlgoError::Config`] if `SAM_MPI` is set to anything but `0` or `1`.
///
/// # Example
/// ```
/// use sam_algos::parallel::launched_by_mpi;
/// let env = |vars: &'static [(&'static str, &'static str)]| {
///     move |name: &str| vars.iter().find(|(k, _)| *k == name).map(|(_, v)| v.to_string())
/// };
/// assert!(!launched_by_mpi(env(&[])).unwrap());
/// assert!(launched_by_mpi(env(&[("OMPI_COMM_WORLD_SIZE", "2")])).unwrap());
/// assert!(!launched_by_mpi(env(&[("PMI_RANK", "0"), ("SAM_MPI", "0")])).unwrap());
/// assert!(launched_by_mpi(env(&[("SAM_MPI", "1")])).unwrap());
/// assert!(launched_by_mpi(env(&[("SAM_MPI", "yes")])).is_err());
/// ```
pub fn launched_by_mpi(var: impl Fn(&str) -> Option<String>) -> Result<bool, crate::AlgoError> {
    match var(SAM_MPI).as_deref() {
        Some("1") => Ok(true),
        Some("0") => Ok(false),
        Some(other) => Err(crate::AlgoError::Config {
            field: SAM_MPI,
            value: other.to_string(),
            expected: "1 (initialise MPI), 0 (do not) or unset (initialise it when an MPI \
                       launcher started the process)",
        }),
        None => Ok(LAUNCHER_VARIABLES.iter().any(|name| var(name).is_some())),
    }
}

/// This process's rank among the processes of the run (MPI's world rank with the `mpi` feature
/// under `mpirun`; 0 otherwise): only rank 0 writes a run directory's shared files.
pub fn process_rank() -> usize {
    #[cfg(feature = "mpi")]
    if let Some(g) = mpi::MpiGroup::world() {
        return g.rank();
    }
    0
}

/// The number of processes of the run (1 without MPI).
pub fn process_count() -> usize {
    #[cfg(feature = "mpi")]
    if let Some(g) = mpi::MpiGroup::world() {
        return g.size();
    }
    1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn launched_by_mpi_reads_every_launcher_variable_and_the_override() {
        for name in LAUNCHER_VARIABLES {
            let var = move |n: &str| (n == name).then(|| "0".to_string());
            assert!(
                launched_by_mpi(var).unwrap(),
                "{name} alone means a launcher"
            );
        }
        assert!(!launched_by_mpi(|_| None).unwrap());
        assert!(!launched_by_mpi(|n| (n == "SLURM_PROCID").then(|| "0".into())).unwrap());
        // SAM_MPI=0 wins over every launcher variable, SAM_MPI=1 needs none.
        let all_but =
            |v: &'static str| move |n: &str| Some(if n == SAM_MPI { v } else { "1" }.into());
        assert!(!launched_by_mpi(all_but("0")).unwrap());
        assert!(launched_by_mpi(|n| (n == SAM_MPI).then(|| "1".into())).unwrap());
        let e = launched_by_mpi(all_but("true")).unwrap_err().to_string();
        assert!(e.contains("SAM_MPI") && e.contains("true"), "{e}");
    }

    #[test]
    fn thread_group_means_and_gathers_in_rank_order() {
        let group = ThreadGroup::new(3);
        let handles: Vec<_> = group
            .into_iter()
            .map(|g| {
                std::thread::spawn(move || {
                    let mut v = vec![g.rank() as f32, 1.0];
                    g.mean(&mut v);
                    let all = g.gather(&[g.rank() as f32 * 10.0]);
                    (v, all)
                })
            })
            .collect();
        for h in handles {
            let (v, all) = h.join().unwrap();
            assert_eq!(v, vec![1.0, 1.0]);
            assert_eq!(all, vec![vec![0.0], vec![10.0], vec![20.0]]);
        }
    }

    #[test]
    fn parts_are_gathered_in_rank_then_part_order() {
        let group = ThreadGroup::new(2);
        let handles: Vec<_> = group
            .into_iter()
            .map(|g| {
                std::thread::spawn(move || {
                    let r = g.rank() as f32;
                    // Rank 0 holds parts 0 and 1, rank 1 parts 2 and 3, of different lengths.
                    gather_parts(&g, &[vec![2.0 * r; 1], vec![2.0 * r + 1.0; 3]])
                })
            })
            .collect();
        for h in handles {
            assert_eq!(
                h.join().unwrap(),
                vec![vec![0.0], vec![1.0; 3], vec![2.0], vec![3.0; 3]]
            );
        }
        assert_eq!(
            gather_parts(&Single, &[vec![5.0], vec![]]),
            vec![vec![5.0], vec![]]
        );
    }
}
