//! The worker pool every parallel kernel runs on (rayon's global pool), and how a caller joins it.
//!
//! A kernel called from a thread outside the pool is *injected*: the caller queues the job, wakes a
//! worker and sleeps on a latch until the workers are done, then is woken itself — two context
//! switches per parallel call. On a 640×512 frame (≈ 200 µs of work on two cores) that hand-over
//! costs 10–15 % (perf: `LockLatch::wait_and_reset`, `try_to_wake_up`, `finish_task_switch`).
//! [`join_from_current_thread`] builds the global pool with the calling thread as worker 0
//! (rayon's `ThreadPoolBuilder::use_current_thread`): that thread's parallel calls then run in
//! place, it works on its share of the frame instead of sleeping, and only the other workers are
//! woken. Calls from any other thread are injected as before; the results are the same either way
//! (every kernel's partial results are combined in a fixed order, whatever thread computed them).

/// Most workers [`join_from_current_thread`] builds a pool of.
pub const MAX_THREADS: usize = 1024;

/// Build rayon's global pool with `threads` workers (0 = rayon's default: `RAYON_NUM_THREADS`,
/// else the logical CPU count), the calling thread being one of them.
///
/// Returns `true` when this call built the pool, `false` (changing nothing) when it did not: fewer
/// than two workers asked for (the calling thread alone could not serve other threads) or more than
/// [`MAX_THREADS`], the
/// global pool exists already — built by an earlier call or by a first parallel kernel — or a
/// worker could not be started (the default pool is then built on first use, as without this
/// call). The calling thread should live as long as the process (a program's main thread): while
/// it runs code outside the pool the other workers still take every job, but it takes none.
pub fn join_from_current_thread(threads: usize) -> bool {
    if rayon::current_thread_index().is_some() {
        return false;
    }
    let n = if threads == 0 {
        default_threads()
    } else {
        threads
    };
    // A pool of the calling thread alone would never run another thread's job while the caller
    // is busy outside it (one worker per process is how campaigns and Dask workers run): deadlock.
    // At least one other worker, or no join.
    if n < 2 {
        return false;
    }
    // A million workers (a typo, or an overflowing count) would be started one by one before any
    // work: refused like a pool that cannot be built.
    if n > MAX_THREADS {
        return false;
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .use_current_thread()
        .build_global()
        .is_ok()
}

/// rayon's default worker count: `RAYON_NUM_THREADS` when it is a positive integer, else the
/// logical CPU count (rayon's own rule, which the pool built here must follow).
fn default_threads() -> usize {
    std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|s| s.trim().parse::<usize>().ok())
        .filter(|&n| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// Workers in the global pool (builds the default pool if none exists yet).
pub fn threads() -> usize {
    rayon::current_num_threads()
}

/// Whether the calling thread is a worker of the pool (after [`join_from_current_thread`] it is).
pub fn in_pool() -> bool {
    rayon::current_thread_index().is_some()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_worker_of_any_pool_does_not_join_again() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        assert!(!pool.install(|| join_from_current_thread(2)));
        assert!(pool.install(in_pool));
    }

    #[test]
    fn one_worker_is_never_the_calling_thread_alone() {
        // runs outside any pool; with one worker asked for, nothing is built (whatever the global
        // pool's state, the answer is false and this thread stays outside)
        let t = std::thread::spawn(|| (join_from_current_thread(1), in_pool()));
        assert_eq!(t.join().unwrap(), (false, false));
    }
}
