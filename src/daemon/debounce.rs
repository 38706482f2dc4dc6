//! Debouncing of file-system events: a pure function of (key, time) pairs.
//!
//! notify reports one rename into `new/` as one or several events (create,
//! rename-to, attribute changes), and a client that wrongly writes straight
//! into `new/<id>/` produces a burst. The daemon feeds every event's key
//! (`new/<id>` or `cancel/<id>`) here and acts on a key once it has been
//! quiet for `quiet`, or at the latest `max_delay` after its first event, in
//! the order keys were first seen (arrival order). Time is passed in, so the
//! behaviour is tested without clocks; notify stays at the edge.

use std::time::{Duration, Instant};

#[derive(Clone, Debug)]
struct Pending<K> {
    key: K,
    first: Instant,
    last: Instant,
}

/// Trailing-edge debouncer with a maximum delay, keyed by `K`.
#[derive(Clone, Debug)]
pub struct Debouncer<K> {
    quiet: Duration,
    max_delay: Duration,
    pending: Vec<Pending<K>>,
}

impl<K: PartialEq + Clone> Debouncer<K> {
    pub fn new(quiet: Duration, max_delay: Duration) -> Self {
        Debouncer {
            quiet,
            max_delay,
            pending: Vec::new(),
        }
    }

    /// Records an event for `key` at `now`.
    pub fn push(&mut self, key: K, now: Instant) {
        match self.pending.iter_mut().find(|p| p.key == key) {
            Some(p) => p.last = p.last.max(now),
            None => self.pending.push(Pending {
                key,
                first: now,
                last: now,
            }),
        }
    }

    fn due(&self, p: &Pending<K>) -> Instant {
        (p.last + self.quiet).min(p.first + self.max_delay)
    }

    /// Removes and returns the keys that are due at `now`, in first-seen
    /// order.
    pub fn pop_ready(&mut self, now: Instant) -> Vec<K> {
        let mut ready = Vec::new();
        let mut keep = Vec::with_capacity(self.pending.len());
        for p in self.pending.drain(..) {
            if (p.last + self.quiet).min(p.first + self.max_delay) <= now {
                ready.push(p.key);
            } else {
                keep.push(p);
            }
        }
        self.pending = keep;
        ready
    }

    /// When the next key becomes due, if any is pending.
    pub fn next_due(&self) -> Option<Instant> {
        self.pending.iter().map(|p| self.due(p)).min()
    }

    pub fn is_empty(&self) -> bool {
        self.pending.is_empty()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    #[test]
    fn a_burst_becomes_one_key_after_the_quiet_time() {
        let t0 = Instant::now();
        let mut d = Debouncer::new(ms(10), ms(100));
        d.push("a", t0);
        d.push("a", t0 + ms(4));
        d.push("a", t0 + ms(8));
        assert!(d.pop_ready(t0 + ms(17)).is_empty());
        assert_eq!(d.next_due(), Some(t0 + ms(18)));
        assert_eq!(d.pop_ready(t0 + ms(18)), vec!["a"]);
        assert!(d.is_empty());
        assert_eq!(d.next_due(), None);
    }

    #[test]
    fn a_key_that_never_settles_is_released_at_max_delay() {
        let t0 = Instant::now();
        let mut d = Debouncer::new(ms(10), ms(30));
        for i in 0..10 {
            d.push(1, t0 + ms(5 * i));
            let ready = d.pop_ready(t0 + ms(5 * i));
            if 5 * i >= 30 {
                assert_eq!(ready, vec![1]);
                return;
            }
            assert!(ready.is_empty(), "released early at {}", 5 * i);
        }
        panic!("never released");
    }

    #[test]
    fn keys_come_out_in_first_seen_order() {
        let t0 = Instant::now();
        let mut d = Debouncer::new(ms(10), ms(100));
        d.push("b", t0);
        d.push("a", t0 + ms(1));
        d.push("c", t0 + ms(2));
        d.push("b", t0 + ms(3)); // b stays first
        assert_eq!(d.pop_ready(t0 + ms(50)), vec!["b", "a", "c"]);
    }

    #[test]
    fn only_due_keys_are_released() {
        let t0 = Instant::now();
        let mut d = Debouncer::new(ms(10), ms(100));
        d.push("a", t0);
        d.push("b", t0 + ms(8));
        assert_eq!(d.pop_ready(t0 + ms(12)), vec!["a"]);
        assert_eq!(d.pop_ready(t0 + ms(18)), vec!["b"]);
    }
}
