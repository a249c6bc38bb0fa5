//! Where posefix starts threads: [`pool`], the rayon pool one log's pipeline runs its scans on,
//! and [`for_each_job`], the bounded runner that corrects the logs of a batch side by side
//! (each log then building its own [`pool`]).
//!
//! Both leave the order of results to their caller's index, never to the threads: the pipeline
//! writes chunks in input order, the batch reports logs in plan order.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// The worker threads could not be started.
#[derive(Debug, thiserror::Error)]
#[error("cannot start worker threads")]
pub struct PoolError(#[source] pub rayon::ThreadPoolBuildError);

/// A rayon pool of `threads` worker threads (0: one per core, rayon's default).
pub fn pool(threads: usize) -> Result<rayon::ThreadPool, PoolError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(PoolError)
}

/// Calls `f(index, job)` for every job, at most `concurrency` (at least 1) at a time, and returns
/// the results in the order of `jobs`. A job that returns an error value does not stop the
/// others; a panic in `f` is re-raised once every thread has stopped.
///
/// Scoped threads taking the next job from a shared counter, not a rayon pool: a rayon worker
/// that waits for another pool (a log's pipeline in estimate mode calls `install` on its own
/// pool) steals work from its own pool meanwhile, which would start more than `concurrency`
/// jobs at once.
pub fn for_each_job<T, R, F>(jobs: &[T], concurrency: usize, f: F) -> Vec<R>
where
    T: Sync,
    R: Send,
    F: Fn(usize, &T) -> R + Sync,
{
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, R)>> = Mutex::new(Vec::with_capacity(jobs.len()));
    std::thread::scope(|s| {
        for _ in 0..concurrency.max(1) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(job) = jobs.get(i) else { break };
                let result = f(i, job);
                results
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push((i, result));
            });
        }
    });
    let mut results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    results.sort_by_key(|(i, _)| *i);
    results.into_iter().map(|(_, r)| r).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_in_job_order_and_at_most_concurrency_at_once() {
        let jobs: Vec<u64> = (0..20).collect();
        let running = AtomicUsize::new(0);
        let most = AtomicUsize::new(0);
        let out = for_each_job(&jobs, 3, |i, &job| {
            let now = running.fetch_add(1, Ordering::SeqCst) + 1;
            most.fetch_max(now, Ordering::SeqCst);
            // later jobs finish first: the order must come from the index
            std::thread::sleep(std::time::Duration::from_millis(20 - job));
            running.fetch_sub(1, Ordering::SeqCst);
            (i, job * 2)
        });
        assert_eq!(
            out,
            (0..20).map(|j| (j as usize, j * 2)).collect::<Vec<_>>()
        );
        assert!(most.load(Ordering::SeqCst) <= 3);
    }

    #[test]
    fn no_jobs_and_zero_concurrency() {
        assert!(for_each_job(&[] as &[u8], 4, |_, _| ()).is_empty());
        assert_eq!(for_each_job(&[1, 2], 0, |_, &x| x + 1), vec![2, 3]);
    }

    #[test]
    fn a_pool_of_the_asked_size() {
        assert_eq!(pool(2).unwrap().current_num_threads(), 2);
    }
}
