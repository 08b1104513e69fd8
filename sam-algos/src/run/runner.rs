//! What every learner's run shares: worker threads with their envs, evaluation episodes.

use crate::AlgoError;
use crate::parallel::{AllReduce, ThreadGroup};
use sam_core::{Env, EnvError};

/// Builds `workers` envs with `make_env(rank)` and an evaluation env `make_env(usize::MAX)` on
/// the calling thread (compiling MuJoCo models concurrently is not reproducible), then runs
/// `body(group, env, eval_env)` on one thread per worker, each inside a one-thread rayon pool.
/// Worker 0 gets the evaluation env; its `Some` result is returned.
pub(crate) fn run_workers<R, F, B>(workers: usize, make_env: F, body: B) -> Result<R, AlgoError>
where
    R: Send,
    F: Fn(usize) -> Result<Box<dyn Env>, AlgoError>,
    B: Fn(ThreadGroup, Box<dyn Env>, Option<Box<dyn Env>>) -> Result<Option<R>, AlgoError> + Sync,
{
    run_groups(workers, 1, 1, make_env, |group, mut envs, eval| {
        let env = envs.pop().ok_or_else(|| AlgoError::Io {
            path: "worker".into(),
            message: "no env".into(),
        })?;
        body(group, env, eval)
    })
}

/// Builds `threads * per_thread` envs with `make_env(rank)` (rank = global collector index) and
/// an evaluation env `make_env(usize::MAX)` on the calling thread (compiling MuJoCo models
/// concurrently is not reproducible), then runs `body(group, envs, eval_env)` on `threads`
/// threads, thread `t` with the envs of ranks `t * per_thread..(t + 1) * per_thread`, each inside
/// its own rayon pool of `pool_threads` threads (burn's CPU backends hand operations to rayon;
/// for networks this small a one-thread pool avoids the hand-offs, burn-notes). Thread 0 gets the evaluation env; its `Some` result is returned. A
/// failing thread aborts the group, so that no other thread waits for it forever.
pub(crate) fn run_groups<R, F, B>(
    threads: usize,
    per_thread: usize,
    pool_threads: usize,
    make_env: F,
    body: B,
) -> Result<R, AlgoError>
where
    R: Send,
    F: Fn(usize) -> Result<Box<dyn Env>, AlgoError>,
    B: Fn(ThreadGroup, Vec<Box<dyn Env>>, Option<Box<dyn Env>>) -> Result<Option<R>, AlgoError>
        + Sync,
{
    let groups = ThreadGroup::new(threads);
    let mut envs = Vec::with_capacity(threads);
    for t in 0..threads {
        let mut mine = Vec::with_capacity(per_thread);
        for k in 0..per_thread {
            mine.push(make_env(t * per_thread + k)?);
        }
        envs.push(mine);
    }
    let mut eval_env = Some(make_env(usize::MAX)?);
    let results: Vec<Result<Option<R>, AlgoError>> = std::thread::scope(|s| {
        let body = &body;
        let handles: Vec<_> = groups
            .into_iter()
            .zip(envs)
            .map(|(group, env)| {
                let eval = if group.rank() == 0 {
                    eval_env.take()
                } else {
                    None
                };
                s.spawn(move || {
                    let handle = group.clone();
                    let r = crate::parallel::in_pool(pool_threads, || body(group, env, eval))
                        .and_then(|r| r);
                    if r.is_err() {
                        // The others would wait for this thread forever.
                        handle.abort();
                    }
                    r
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| match h.join() {
                Ok(r) => Some(r),
                // Unwound because another thread failed: that thread's error is reported.
                Err(p) if p.is::<crate::parallel::GroupAborted>() => None,
                Err(_) => Some(Err(AlgoError::Io {
                    path: "worker thread".into(),
                    message: "panicked".into(),
                })),
            })
            .collect::<Vec<_>>()
            .into_iter()
            .flatten()
            .collect()
    });
    let mut out = None;
    for r in results {
        if let Some(rep) = r? {
            out = Some(rep);
        }
    }
    out.ok_or_else(|| AlgoError::Io {
        path: "worker 0".into(),
        message: "produced no report".into(),
    })
}

/// Runs `episodes` evaluation episodes of `act` (the first reset seeded with `seed`), returning
/// `(return, length)` for each. A simulation that becomes unstable ends its episode (counted
/// with the return so far); other env errors are returned.
pub(crate) fn eval_episodes<E: Env + ?Sized>(
    env: &mut E,
    act: &mut dyn FnMut(&[f32]) -> Vec<f32>,
    episodes: usize,
    seed: u64,
) -> Result<Vec<(f64, usize)>, AlgoError> {
    let mut out = Vec::with_capacity(episodes);
    for k in 0..episodes {
        let mut o = env.reset((k == 0).then_some(seed))?;
        let (mut ret, mut len) = (0.0, 0usize);
        loop {
            let step = match env.step(&act(&o)) {
                Ok(s) => s,
                Err(EnvError::Unstable { .. }) => break,
                Err(e) => return Err(e.into()),
            };
            ret += step.reward;
            len += 1;
            if step.done() {
                break;
            }
            o = step.obs;
        }
        out.push((ret, len));
    }
    Ok(out)
}

/// Runs `episodes` episodes of a deterministic policy; returns `(return, length)` per episode.
/// The first episode resets with `Some(seed)`. A simulation that becomes unstable ends its
/// episode (counted with the return so far), as in every trainer's evaluation.
///
/// # Errors
/// [`AlgoError::Env`] for env errors other than instability.
pub fn evaluate<E: Env + ?Sized>(
    env: &mut E,
    policy: &mut dyn FnMut(&[f32]) -> Vec<f32>,
    episodes: usize,
    seed: u64,
) -> Result<Vec<(f64, usize)>, AlgoError> {
    eval_episodes(env, policy, episodes, seed)
}

/// The MPI counterpart of [`run_groups`]: this process is member `group.rank()` of the world,
/// builds the envs of its `per_process` collectors (global ranks `rank * per_process ..`) and,
/// on rank 0, the evaluation env, and runs `body` inside a rayon pool of `pool_threads`. A
/// failing rank prints its error and aborts the whole job, so that no rank waits for it in a
/// collective forever. Returns rank 0's result (`None` on the other ranks).
#[cfg(feature = "mpi")]
pub(crate) fn run_process<R, F, B>(
    group: crate::parallel::mpi::MpiGroup,
    per_process: usize,
    pool_threads: usize,
    make_env: F,
    body: B,
) -> Result<Option<R>, AlgoError>
where
    R: Send,
    F: Fn(usize) -> Result<Box<dyn Env>, AlgoError>,
    B: FnOnce(
            crate::parallel::mpi::MpiGroup,
            Vec<Box<dyn Env>>,
            Option<Box<dyn Env>>,
        ) -> Result<Option<R>, AlgoError>
        + Send,
{
    let rank = group.rank();
    let result = (|| {
        let first = rank * per_process;
        let envs = (0..per_process)
            .map(|k| make_env(first + k))
            .collect::<Result<Vec<_>, _>>()?;
        let eval = if rank == 0 {
            Some(make_env(usize::MAX)?)
        } else {
            None
        };
        crate::parallel::in_pool(pool_threads, move || body(group, envs, eval))?
    })();
    match result {
        Ok(r) => Ok(r),
        Err(e) => {
            eprintln!("Error on MPI rank {rank} of {}: {e}", group.size());
            group.abort(1)
        }
    }
}
