//! The bounded worker pool the synchronous, CPU-bound engine runs on.
//!
//! Two semaphores: *admission* has `workers + queue` permits and is taken before a request's body
//! is read — when none is left the request is refused at once (503), so at most
//! `workers + queue` bodies are ever held in memory; *workers* has `workers` permits and is taken
//! before a job starts on tokio's blocking pool. Both permits move into the blocking job, so a job
//! whose caller gave up (deadline, disconnect) still counts against the pool until it really ends
//! and the engine can never be oversubscribed.

use std::panic::AssertUnwindSafe;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use tokio::sync::{OwnedSemaphorePermit, Semaphore};

use super::error::ApiError;

/// The pool: capacities, permits and the gauges they feed.
#[derive(Debug)]
pub struct WorkerPool {
    admission: Arc<Semaphore>,
    workers: Arc<Semaphore>,
    worker_count: usize,
    queue_capacity: usize,
    admitted: AtomicUsize,
    busy: AtomicUsize,
}

/// A request's place in the pool (queued or running); released on drop.
#[derive(Debug)]
pub struct Admission {
    pool: Arc<WorkerPool>,
    _permit: OwnedSemaphorePermit,
}

impl WorkerPool {
    /// A pool of `workers` (≥ 1) engine threads and `queue` waiting places.
    pub fn new(workers: usize, queue: usize) -> Arc<Self> {
        let workers = workers.max(1);
        Arc::new(Self {
            admission: Arc::new(Semaphore::new(workers + queue)),
            workers: Arc::new(Semaphore::new(workers)),
            worker_count: workers,
            queue_capacity: queue,
            admitted: AtomicUsize::new(0),
            busy: AtomicUsize::new(0),
        })
    }

    /// Number of engine threads.
    pub fn worker_count(&self) -> usize {
        self.worker_count
    }

    /// Number of waiting places.
    pub fn queue_capacity(&self) -> usize {
        self.queue_capacity
    }

    /// Requests admitted but not yet running.
    pub fn queue_depth(&self) -> usize {
        self.admitted
            .load(Ordering::SeqCst)
            .saturating_sub(self.busy.load(Ordering::SeqCst))
    }

    /// Jobs running now.
    pub fn busy_workers(&self) -> usize {
        self.busy.load(Ordering::SeqCst)
    }

    /// Takes a place without waiting.
    ///
    /// # Errors
    /// [`ApiError::Overloaded`] when every worker and queue place is taken.
    pub fn try_admit(self: &Arc<Self>) -> Result<Admission, ApiError> {
        let permit = Arc::clone(&self.admission)
            .try_acquire_owned()
            .map_err(|_| ApiError::Overloaded)?;
        self.admitted.fetch_add(1, Ordering::SeqCst);
        self.publish();
        Ok(Admission {
            pool: Arc::clone(self),
            _permit: permit,
        })
    }

    fn publish(&self) {
        metrics::gauge!("expressgesture_queue_depth").set(self.queue_depth() as f64);
        metrics::gauge!("expressgesture_busy_workers").set(self.busy_workers() as f64);
    }
}

impl Drop for Admission {
    fn drop(&mut self) {
        self.pool.admitted.fetch_sub(1, Ordering::SeqCst);
        self.pool.publish();
    }
}

/// Marks a job as running for the gauges while it lives.
struct Busy(Arc<WorkerPool>);

impl Drop for Busy {
    fn drop(&mut self) {
        self.0.busy.fetch_sub(1, Ordering::SeqCst);
        self.0.publish();
    }
}

impl Admission {
    /// Waits for a worker, then runs `job` on the blocking pool inside the caller's tracing span.
    ///
    /// Dropping the returned future before the job starts gives the place back; once started, the
    /// job runs to its end and holds its places until then.
    ///
    /// # Errors
    /// [`ApiError::Internal`] if the job panicked (the panic is contained and logged).
    pub async fn run<T, F>(self, job: F) -> Result<T, ApiError>
    where
        T: Send + 'static,
        F: FnOnce() -> T + Send + 'static,
    {
        let worker = Arc::clone(&self.pool.workers)
            .acquire_owned()
            .await
            .map_err(|closed| ApiError::internal_from("worker pool closed", closed))?;
        let span = tracing::Span::current();
        let handle = tokio::task::spawn_blocking(move || {
            // Both places are held until the job returns, whether or not anyone still waits.
            let admission = self;
            let _worker = worker;
            admission.pool.busy.fetch_add(1, Ordering::SeqCst);
            admission.pool.publish();
            let _busy = Busy(Arc::clone(&admission.pool));
            // Caught here rather than by the JoinHandle so that the message reaches the log
            // inside the request's span.
            span.in_scope(|| std::panic::catch_unwind(AssertUnwindSafe(job)))
        });
        match handle.await {
            Ok(Ok(value)) => Ok(value),
            Ok(Err(panic)) => Err(ApiError::internal(format!(
                "engine panicked: {}",
                panic_message(panic.as_ref())
            ))),
            Err(join) => Err(ApiError::internal_from("engine task failed", join)),
        }
    }
}

/// The text of a panic payload, when it has one.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> &str {
    payload
        .downcast_ref::<&str>()
        .copied()
        .or_else(|| payload.downcast_ref::<String>().map(String::as_str))
        .unwrap_or("(no message)")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn admission_is_refused_beyond_workers_plus_queue() {
        let pool = WorkerPool::new(1, 2);
        let held: Vec<_> = (0..3).map(|_| pool.try_admit().unwrap()).collect();
        assert!(matches!(pool.try_admit(), Err(ApiError::Overloaded)));
        assert_eq!(pool.queue_depth(), 3);
        drop(held);
        assert!(pool.try_admit().is_ok());
    }

    #[tokio::test]
    async fn a_panicking_job_is_an_internal_error_and_frees_its_place() {
        let pool = WorkerPool::new(1, 0);
        let admission = pool.try_admit().unwrap();
        let result: Result<(), _> = admission.run(|| panic!("boom")).await;
        assert!(
            matches!(result, Err(ApiError::Internal { message, .. }) if message.contains("boom"))
        );
        assert_eq!(pool.busy_workers(), 0);
        assert!(pool.try_admit().is_ok());
    }

    #[tokio::test]
    async fn jobs_never_run_more_than_the_worker_count_at_once() {
        let pool = WorkerPool::new(2, 6);
        let running = Arc::new(AtomicUsize::new(0));
        let peak = Arc::new(AtomicUsize::new(0));
        let jobs: Vec<_> = (0..8)
            .map(|_| {
                let admission = pool.try_admit().unwrap();
                let (running, peak) = (Arc::clone(&running), Arc::clone(&peak));
                tokio::spawn(admission.run(move || {
                    let now = running.fetch_add(1, Ordering::SeqCst) + 1;
                    peak.fetch_max(now, Ordering::SeqCst);
                    std::thread::sleep(std::time::Duration::from_millis(20));
                    running.fetch_sub(1, Ordering::SeqCst);
                }))
            })
            .collect();
        for job in jobs {
            job.await.unwrap().unwrap();
        }
        assert_eq!(peak.load(Ordering::SeqCst), 2);
    }
}
