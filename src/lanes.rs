//! The engine's threads, bounded per call: a set of *lanes*, each a rayon pool of a fixed number
//! of threads. A call checks one lane out for its whole run, so concurrent calls never share
//! threads and the engine never keeps more than `lanes × threads_per_lane` cores busy.
//!
//! The server sizes them as `workers` lanes of `--engine-threads` threads each (so a request's
//! parallel stages cannot spill onto the cores of the requests beside it, as they did on rayon's
//! global pool); the command line uses one lane over every core.

use std::cell::Cell;
use std::sync::{Condvar, Mutex, PoisonError};

thread_local! {
    /// Set on the threads of every lane: a call made there is already inside one.
    static ON_A_LANE: Cell<bool> = const { Cell::new(false) };
}

/// How many lanes, of how many threads each.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LaneSizes {
    /// Calls that may run at once without waiting for a lane (≥ 1).
    pub lanes: usize,
    /// Threads each call may use (≥ 1).
    pub threads_per_lane: usize,
}

impl LaneSizes {
    /// One lane over every core: for a single caller, such as the command line.
    pub fn all_cores() -> Self {
        Self {
            lanes: 1,
            threads_per_lane: available_cores(),
        }
    }
}

/// The cores this process may use (the cgroup quota included), at least 1.
pub fn available_cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The lanes; see the module documentation.
pub struct Lanes {
    free: Mutex<Vec<rayon::ThreadPool>>,
    returned: Condvar,
    sizes: LaneSizes,
}

impl std::fmt::Debug for Lanes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Lanes").field("sizes", &self.sizes).finish()
    }
}

impl Lanes {
    /// Starts `sizes.lanes × sizes.threads_per_lane` threads (each at least 1).
    ///
    /// # Errors
    /// The operating system refused a thread.
    pub fn new(sizes: LaneSizes) -> Result<Self, rayon::ThreadPoolBuildError> {
        let sizes = LaneSizes {
            lanes: sizes.lanes.max(1),
            threads_per_lane: sizes.threads_per_lane.max(1),
        };
        let free = (0..sizes.lanes)
            .map(|lane| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(sizes.threads_per_lane)
                    .thread_name(move |i| format!("engine-{lane}.{i}"))
                    .start_handler(|_| ON_A_LANE.with(|on| on.set(true)))
                    .build()
            })
            .collect::<Result<_, _>>()?;
        Ok(Self {
            free: Mutex::new(free),
            returned: Condvar::new(),
            sizes,
        })
    }

    /// The sizes in use.
    pub fn sizes(&self) -> LaneSizes {
        self.sizes
    }

    /// True on a lane's thread, where a call runs in place.
    pub fn on_a_lane() -> bool {
        ON_A_LANE.with(Cell::get)
    }

    /// Runs `job` on a free lane (waiting for one if every lane is busy) and returns its result;
    /// rayon work inside `job` stays on that lane. Called on a lane's thread, `job` runs in place
    /// (an engine call nested in another keeps the outer call's lane). A panic in `job` reaches
    /// the caller, and the lane is given back either way.
    pub fn run<R: Send>(&self, job: impl FnOnce() -> R + Send) -> R {
        if Self::on_a_lane() {
            return job();
        }
        let lane = self.check_out();
        lane.pool
            .as_ref()
            .expect("a checked-out lane holds its pool until dropped")
            .install(job)
    }

    fn check_out(&self) -> CheckedOut<'_> {
        let mut free = self.free.lock().unwrap_or_else(PoisonError::into_inner);
        loop {
            if let Some(pool) = free.pop() {
                return CheckedOut {
                    lanes: self,
                    pool: Some(pool),
                };
            }
            free = self
                .returned
                .wait(free)
                .unwrap_or_else(PoisonError::into_inner);
        }
    }
}

/// A lane taken by one call; dropping it gives the lane back.
struct CheckedOut<'a> {
    lanes: &'a Lanes,
    pool: Option<rayon::ThreadPool>,
}

impl Drop for CheckedOut<'_> {
    fn drop(&mut self) {
        if let Some(pool) = self.pool.take() {
            self.lanes
                .free
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .push(pool);
            self.lanes.returned.notify_one();
        }
    }
}

#[cfg(test)]
mod tests {
    use std::collections::HashSet;
    use std::sync::Arc;

    use rayon::prelude::*;

    use super::*;

    /// The names of the threads that ran `n` parallel items inside one call.
    fn threads_of_one_call(lanes: &Lanes, n: usize) -> HashSet<String> {
        lanes.run(|| {
            (0..n)
                .into_par_iter()
                .map(|_| {
                    std::thread::sleep(std::time::Duration::from_millis(1));
                    std::thread::current().name().unwrap_or("?").to_owned()
                })
                .collect()
        })
    }

    #[test]
    fn a_call_stays_on_one_lane_of_the_given_width() {
        let lanes = Lanes::new(LaneSizes {
            lanes: 2,
            threads_per_lane: 3,
        })
        .unwrap();
        let names = threads_of_one_call(&lanes, 64);
        assert!(names.len() <= 3, "{names:?}");
        let lane: HashSet<_> = names.iter().map(|n| n.split('.').next()).collect();
        assert_eq!(lane.len(), 1, "{names:?}");
        assert!(names.iter().all(|n| n.starts_with("engine-")), "{names:?}");
    }

    #[test]
    fn concurrent_calls_use_different_lanes_and_a_nested_call_keeps_its_lane() {
        let lanes = Arc::new(
            Lanes::new(LaneSizes {
                lanes: 2,
                threads_per_lane: 1,
            })
            .unwrap(),
        );
        let barrier = Arc::new(std::sync::Barrier::new(2));
        let calls: Vec<_> = (0..2)
            .map(|_| {
                let (lanes, barrier) = (Arc::clone(&lanes), Arc::clone(&barrier));
                std::thread::spawn(move || {
                    lanes.run(|| {
                        // Both calls hold a lane at once: with one lane this would never pass.
                        barrier.wait();
                        let outer = std::thread::current().name().unwrap().to_owned();
                        let inner = lanes.run(|| std::thread::current().name().unwrap().to_owned());
                        assert_eq!(inner, outer);
                        outer
                    })
                })
            })
            .collect();
        let names: HashSet<_> = calls.into_iter().map(|c| c.join().unwrap()).collect();
        assert_eq!(names.len(), 2, "{names:?}");
    }

    #[test]
    fn a_panicking_call_gives_its_lane_back() {
        let lanes = Lanes::new(LaneSizes {
            lanes: 1,
            threads_per_lane: 1,
        })
        .unwrap();
        let panicked = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            lanes.run(|| panic!("a bug"));
        }));
        assert!(panicked.is_err());
        assert_eq!(lanes.run(|| 7), 7);
    }

    #[test]
    fn zero_sizes_become_one() {
        let lanes = Lanes::new(LaneSizes {
            lanes: 0,
            threads_per_lane: 0,
        })
        .unwrap();
        assert_eq!(
            lanes.sizes(),
            LaneSizes {
                lanes: 1,
                threads_per_lane: 1
            }
        );
        assert_eq!(threads_of_one_call(&lanes, 8).len(), 1);
    }
}
