//! The queue of candidate collapses: a 4-ary min-heap.
//!
//! Every collapse pushes the edges around the merged vertex again and leaves their old
//! entries in place (they are dropped when popped, by their versions, or in bulk by
//! [`Queue::retain`] now and then), so the queue holds several entries per live edge and
//! grows to megabytes: popping from it was a fifth of the whole simplification with a binary
//! heap, most of it cache misses on the way down. With four children a level the tree is
//! half as deep and the children of a node share a cache line or two. The order is a total
//! order on the entries, so the sequence of pops, hence the output, is the same as with any
//! other correct priority queue.

/// A min-heap with four children per node.
#[derive(Debug)]
pub(super) struct Queue<T> {
    items: Vec<T>,
}

impl<T> Default for Queue<T> {
    fn default() -> Self {
        Queue { items: Vec::new() }
    }
}

const ARITY: usize = 4;

impl<T: Ord> Queue<T> {
    /// A queue of `items`, heapified in linear time.
    pub(super) fn from_vec(items: Vec<T>) -> Self {
        let mut q = Queue { items };
        let n = q.items.len();
        if n > 1 {
            for i in (0..=(n - 2) / ARITY).rev() {
                q.sift_down(i);
            }
        }
        q
    }

    /// Number of items, stale ones included.
    pub(super) fn len(&self) -> usize {
        self.items.len()
    }

    /// Drops the items for which `keep` is false and heapifies the rest in linear time. The
    /// order of the pops that follow is that of the items kept: the order is total.
    pub(super) fn retain(&mut self, keep: impl FnMut(&T) -> bool) {
        let mut items = std::mem::take(&mut self.items);
        items.retain(keep);
        *self = Queue::from_vec(items);
    }

    /// Adds `item`.
    pub(super) fn push(&mut self, item: T) {
        self.items.push(item);
        let mut i = self.items.len() - 1;
        while i > 0 {
            let parent = (i - 1) / ARITY;
            if self.items[i] >= self.items[parent] {
                break;
            }
            self.items.swap(i, parent);
            i = parent;
        }
    }

    /// The smallest item, left in place.
    pub(super) fn peek(&self) -> Option<&T> {
        self.items.first()
    }

    /// Removes and returns the smallest item.
    pub(super) fn pop(&mut self) -> Option<T> {
        let last = self.items.pop()?;
        if self.items.is_empty() {
            return Some(last);
        }
        let top = std::mem::replace(&mut self.items[0], last);
        self.sift_down(0);
        Some(top)
    }

    /// Moves the item at `i` down until no child is smaller.
    fn sift_down(&mut self, mut i: usize) {
        let n = self.items.len();
        loop {
            let first = ARITY * i + 1;
            if first >= n {
                return;
            }
            let mut least = first;
            for c in first + 1..(first + ARITY).min(n) {
                if self.items[c] < self.items[least] {
                    least = c;
                }
            }
            if self.items[least] >= self.items[i] {
                return;
            }
            self.items.swap(i, least);
            i = least;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Pops come out sorted, whatever the mix of bulk building, pushes, pops and
        /// retains: the same sequence a sort (or any correct priority queue) gives.
        #[test]
        fn pops_in_order(
            initial in proptest::collection::vec(0u32..50, 0..200),
            ops in proptest::collection::vec(0u32..60, 0..400),
        ) {
            let mut q = Queue::from_vec(initial.clone());
            let mut reference = initial;
            for op in ops {
                match op {
                    0..50 => {
                        q.push(op);
                        reference.push(op);
                    }
                    50..57 => {
                        reference.sort_unstable_by(|a, b| b.cmp(a));
                        prop_assert_eq!(q.pop(), reference.pop());
                    }
                    // Dropping the items of one residue, as the engine drops stale entries.
                    _ => {
                        let residue = op % 3;
                        q.retain(|x| x % 3 != residue);
                        reference.retain(|x| x % 3 != residue);
                        prop_assert_eq!(q.len(), reference.len());
                    }
                }
            }
            reference.sort_unstable_by(|a, b| b.cmp(a));
            while let Some(x) = reference.pop() {
                prop_assert_eq!(q.pop(), Some(x));
            }
            prop_assert_eq!(q.pop(), None);
        }
    }
}
