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

    /// `k` items drawn uniformly with replacement, appended to `out`.
    pub fn sample(&self, rng: &mut impl Rng, k: usize, out: &mut Vec<T>) {
        for _ in 0..k {
            out.push(self.items[rng.random_range(0..self.items.len())]);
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
        let mut out = Vec::new();
        b.sample(&mut rng, 400, &mut out);
        assert_eq!(out.len(), 400);
        for v in 0..4 {
            let n = out.iter().filter(|&&x| x == v).count();
            assert!((60..140).contains(&n), "value {v} drawn {n} times of 400");
        }
    }
}
