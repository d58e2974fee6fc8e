//! The replay buffer of the -ER ablations: FIFO with a fixed capacity, uniform sampling with replacement.

use rand::Rng;
use std::collections::VecDeque;

#[derive(Debug, Clone)]
pub struct ReplayBuffer<T> {
    items: VecDeque<T>,
    capacity: usize,
}

impl<T: Copy> ReplayBuffer<T> {
    pub fn new(capacity: usize) -> ReplayBuffer<T> {
        assert!(capacity > 0, "validated by the configuration");
        ReplayBuffer { items: VecDeque::with_capacity(capacity), capacity }
    }

    /// Adds an item, evicting the oldest once full.
    pub fn push(&mut self, item: T) {
        if self.items.len() == self.capacity {
            self.items.pop_front();
        }
        self.items.push_back(item);
    }

    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Oldest first.
    pub fn iter(&self) -> impl Iterator<Item = &T> {
        self.items.iter()
    }

    /// `k` items drawn uniformly with replacement: their indices, appended to `picks`. Each draw
    /// is asked for its item's memory at once, so that the misses of a large buffer (10 000
    /// experiences of ~160 bytes per tank) overlap instead of stalling the learner one at a time.
    pub fn draw(&self, rng: &mut impl Rng, k: usize, picks: &mut Vec<usize>) {
        for _ in 0..k {
            let i = rng.random_range(0..self.items.len());
            prefetch(&self.items[i]);
            picks.push(i);
        }
    }

    /// The item at index `i` (oldest first), as [`ReplayBuffer::draw`] names it.
    pub fn get(&self, i: usize) -> &T {
        &self.items[i]
    }
}

/// A hint that `item` will be read soon: every cache line it spans is fetched into the cache.
#[inline(always)]
fn prefetch<T>(item: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let start = item as *const T as *const i8;
        for line in (0..size_of::<T>()).step_by(64) {
            // SAFETY: SSE is part of x86_64's baseline; a prefetch never faults and reads nothing
            // the program sees, whatever the address: only the cache changes.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(start.wrapping_add(line)) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn capacity_and_fifo_order() {
        let mut b = ReplayBuffer::new(3);
        for i in 0..5 {
            b.push(i);
        }
        assert_eq!(b.len(), 3);
        assert_eq!(b.iter().copied().collect::<Vec<_>>(), vec![2, 3, 4], "oldest evicted first");
    }

    #[test]
    fn samples_only_what_it_holds_with_replacement() {
        let mut b = ReplayBuffer::new(10);
        for i in 0..4 {
            b.push(i);
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut picks = Vec::new();
        b.draw(&mut rng, 400, &mut picks);
        let out: Vec<i32> = picks.iter().map(|&i| *b.get(i)).collect();
        assert_eq!(out.len(), 400);
        for v in 0..4 {
            let n = out.iter().filter(|&&x| x == v).count();
            assert!((60..140).contains(&n), "value {v} drawn {n} times of 400");
        }
    }
}
