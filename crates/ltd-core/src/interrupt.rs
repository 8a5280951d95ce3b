//! A caller's request to stop a long run (Ctrl-C in the Python binding), polled by the run
//! loops at a coarse wall-clock interval. The cores know nothing of signals: the caller passes a
//! function that says whether to stop.

use std::sync::Arc;
use std::time::{Duration, Instant};

/// How often a run asks, wall-clock time (a few checks per second keep Ctrl-C prompt; each
/// check may cost the caller a lock, e.g. the Python GIL).
pub const POLL_INTERVAL: Duration = Duration::from_millis(100);
/// Steps between two looks at the clock.
const STEPS_PER_CLOCK_READ: u64 = 64;

/// `Fn() -> bool` that returns true when the run should stop.
#[derive(Clone)]
pub struct Interrupt(pub Arc<dyn Fn() -> bool + Send + Sync>);

impl Interrupt {
    /// From a function returning true to stop.
    pub fn new(f: impl Fn() -> bool + Send + Sync + 'static) -> Self {
        Self(Arc::new(f))
    }
}

impl std::fmt::Debug for Interrupt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Interrupt(..)")
    }
}

impl PartialEq for Interrupt {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

/// The polling state of one run: asks the [`Interrupt`] at most every [`POLL_INTERVAL`].
pub struct Poll<'a> {
    interrupt: Option<&'a Interrupt>,
    last: Instant,
    steps: u64,
}

impl<'a> Poll<'a> {
    /// Polls `interrupt` (none: never stops).
    pub fn new(interrupt: Option<&'a Interrupt>) -> Self {
        Self {
            interrupt,
            last: Instant::now(),
            steps: 0,
        }
    }

    /// Called once per step; true when the caller asked to stop.
    #[inline]
    pub fn stop_requested(&mut self) -> bool {
        let Some(i) = self.interrupt else {
            return false;
        };
        self.steps += 1;
        if !self.steps.is_multiple_of(STEPS_PER_CLOCK_READ) || self.last.elapsed() < POLL_INTERVAL {
            return false;
        }
        self.last = Instant::now();
        (i.0)()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn asks_at_a_coarse_interval_and_stops_when_told() {
        let calls = Arc::new(AtomicUsize::new(0));
        let c = calls.clone();
        let i = Interrupt::new(move || c.fetch_add(1, Ordering::SeqCst) >= 1);
        let mut p = Poll::new(Some(&i));
        let t0 = Instant::now();
        let mut stopped = false;
        while t0.elapsed() < Duration::from_secs(2) {
            if p.stop_requested() {
                stopped = true;
                break;
            }
        }
        assert!(stopped);
        // the second call said stop: two calls, some 200 ms in, not one per step
        assert_eq!(calls.load(Ordering::SeqCst), 2);
        assert!(t0.elapsed() >= 2 * POLL_INTERVAL);
        assert!(!Poll::new(None).stop_requested());
    }
}
