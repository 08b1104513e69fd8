//! Sum and min segment trees over a fixed number of leaves.
//!
//! Written by hand: the few sum-tree crates on crates.io are unmaintained or allocate per node;
//! this one is two flat `Vec<f64>`s with `O(log n)` update and prefix-sum search.

/// A complete binary tree whose internal nodes hold the sum and the minimum of their leaves.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct SumTree {
    leaves: usize,
    sum: Vec<f64>,
    min: Vec<f64>,
}

impl SumTree {
    /// A tree of at least `n` leaves (rounded up to a power of two), all zero.
    pub fn new(n: usize) -> Self {
        let leaves = n.max(1).next_power_of_two();
        Self {
            leaves,
            sum: vec![0.0; 2 * leaves],
            min: vec![f64::INFINITY; 2 * leaves],
        }
    }

    /// A tree of `leaves` leaves (a power of two, at least the values' count) holding `values`
    /// first and zeros after: the same sums and minima, bit for bit, as setting the leaves one
    /// by one (every inner node is the sum and the minimum of its two children either way).
    pub fn from_leaves(leaves: usize, values: impl IntoIterator<Item = f64>) -> Self {
        let mut t = Self::new(leaves);
        let n = t.leaves;
        for (i, v) in values.into_iter().take(n).enumerate() {
            t.sum[n + i] = v;
            t.min[n + i] = v;
        }
        for node in (1..n).rev() {
            t.sum[node] = t.sum[2 * node] + t.sum[2 * node + 1];
            t.min[node] = t.min[2 * node].min(t.min[2 * node + 1]);
        }
        t
    }

    /// Sets leaf `i` to `value` (`>= 0`).
    pub fn set(&mut self, i: usize, value: f64) {
        let mut node = i + self.leaves;
        self.sum[node] = value;
        self.min[node] = value;
        while node > 1 {
            node /= 2;
            self.sum[node] = self.sum[2 * node] + self.sum[2 * node + 1];
            self.min[node] = self.min[2 * node].min(self.min[2 * node + 1]);
        }
    }

    /// Value of leaf `i`.
    pub fn get(&self, i: usize) -> f64 {
        self.sum[i + self.leaves]
    }

    /// Whether the arrays fit the leaf count (for trees read back from a checkpoint).
    pub fn is_consistent(&self) -> bool {
        self.leaves.is_power_of_two()
            && self.sum.len() == 2 * self.leaves
            && self.min.len() == 2 * self.leaves
    }

    /// Number of leaves (a power of two).
    pub fn leaves(&self) -> usize {
        self.leaves
    }

    /// Sum over all leaves.
    pub fn total(&self) -> f64 {
        self.sum[1]
    }

    /// Smallest leaf that was ever set (unset leaves count as infinite).
    pub fn min(&self) -> f64 {
        self.min[1]
    }

    /// The leaf `i` such that `sum(leaves[..i]) <= mass < sum(leaves[..=i])`, for
    /// `0 <= mass < total()`; masses at or beyond the total give the last non-zero leaf.
    pub fn find(&self, mut mass: f64) -> usize {
        let mut node = 1;
        while node < self.leaves {
            let left = 2 * node;
            if mass < self.sum[left] || self.sum[left + 1] <= 0.0 {
                node = left;
            } else {
                mass -= self.sum[left];
                node = left + 1;
            }
        }
        node - self.leaves
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_mins_and_prefix_search() {
        let mut t = SumTree::new(5);
        for (i, v) in [1.0, 2.0, 3.0, 4.0, 0.5].into_iter().enumerate() {
            t.set(i, v);
        }
        assert_eq!(t.total(), 10.5);
        assert_eq!(t.min(), 0.5);
        assert_eq!(t.find(0.0), 0);
        assert_eq!(t.find(0.99), 0);
        assert_eq!(t.find(1.0), 1);
        assert_eq!(t.find(2.99), 1);
        assert_eq!(t.find(3.0), 2);
        assert_eq!(t.find(9.99), 3);
        assert_eq!(t.find(10.0), 4);
        assert_eq!(
            t.find(10.5),
            4,
            "mass at the total gives the last non-zero leaf"
        );
        t.set(2, 0.0);
        assert_eq!(t.total(), 7.5);
        // Built at once from its leaves: the same arrays, bit for bit.
        let values = [1.0, 2.0, 0.0, 4.0, 0.5];
        let built = SumTree::from_leaves(8, values);
        assert_eq!(
            (built.sum.clone(), built.min.clone()),
            (t.sum.clone(), t.min.clone())
        );
        let odd: Vec<f64> = (0..100).map(|i| 0.1 + f64::from(i % 7) / 3.0).collect();
        let mut one_by_one = SumTree::new(128);
        for (i, v) in odd.iter().enumerate() {
            one_by_one.set(i, *v);
        }
        let at_once = SumTree::from_leaves(128, odd);
        assert!(one_by_one.sum == at_once.sum && one_by_one.min == at_once.min);
        assert_eq!(t.find(3.0), 3, "zero leaves are never found");
    }
}
