//! Minimum-cost assignment (Hungarian method with potentials, O(n^2 m)) for rectangular cost
//! matrices. Gating is the caller's business: forbidden pairs carry a large finite cost and
//! are dropped after solving.

/// Solves `min sum cost[i][assign[i]]` over one-to-one assignments. `cost` is row-major
/// `rows x cols`. Returns for each row the column it gets, or `None` when there are more
/// rows than columns and the row is left out. Non-finite costs are treated as `forbidden`.
pub fn assign(cost: &[f64], rows: usize, cols: usize, forbidden: f64) -> Vec<Option<usize>> {
    if rows == 0 || cols == 0 || cost.len() != rows * cols {
        return vec![None; rows];
    }
    let at = |i: usize, j: usize| {
        let c = cost[i * cols + j];
        if c.is_finite() { c } else { forbidden }
    };
    if rows > cols {
        // Solve the transpose so that the row side is the smaller one.
        let t = assign_le(cols, rows, |i, j| at(j, i));
        let mut out = vec![None; rows];
        for (j, r) in t.into_iter().enumerate() {
            if let Some(i) = r {
                out[i] = Some(j);
            }
        }
        return out;
    }
    assign_le(rows, cols, at).into_iter().collect()
}

/// The potentials algorithm for `n <= m`; every row gets a column.
fn assign_le(n: usize, m: usize, c: impl Fn(usize, usize) -> f64) -> Vec<Option<usize>> {
    // 1-based arrays with column 0 as the virtual start, as in the textbook formulation.
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; m + 1];
    let mut p = vec![0usize; m + 1];
    let mut way = vec![0usize; m + 1];
    let mut minv = vec![0.0f64; m + 1];
    let mut used = vec![false; m + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0usize;
        minv.fill(f64::INFINITY);
        used.fill(false);
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0usize;
            for j in 1..=m {
                if !used[j] {
                    let cur = c(i0 - 1, j - 1) - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            if j1 == 0 {
                // Only possible with NaN potentials; costs are finite, so bail out safely.
                break;
            }
            for j in 0..=m {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut out = vec![None; n];
    for j in 1..=m {
        if p[j] != 0 {
            out[p[j] - 1] = Some(j - 1);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn total(cost: &[f64], cols: usize, a: &[Option<usize>]) -> f64 {
        a.iter()
            .enumerate()
            .filter_map(|(i, j)| j.map(|j| cost[i * cols + j]))
            .sum()
    }

    /// Exhaustive optimum over all injective maps of the smaller side.
    fn brute(cost: &[f64], rows: usize, cols: usize) -> f64 {
        fn rec(cost: &[f64], rows: usize, cols: usize, i: usize, used: &mut Vec<bool>) -> f64 {
            if i == rows {
                return 0.0;
            }
            let mut best = f64::INFINITY;
            let free = cols - used.iter().filter(|u| **u).count();
            if rows - i > free {
                // More rows left than columns: this row may stay unassigned.
                best = rec(cost, rows, cols, i + 1, used);
            }
            for j in 0..cols {
                if !used[j] {
                    used[j] = true;
                    best = best.min(cost[i * cols + j] + rec(cost, rows, cols, i + 1, used));
                    used[j] = false;
                }
            }
            best
        }
        rec(cost, rows, cols, 0, &mut vec![false; cols])
    }

    #[test]
    fn classic_example() {
        let c = [4.0, 1.0, 3.0, 2.0, 0.0, 5.0, 3.0, 2.0, 2.0];
        let a = assign(&c, 3, 3, 1e6);
        assert_eq!(a, vec![Some(1), Some(0), Some(2)]);
        assert_eq!(total(&c, 3, &a), 5.0);
    }

    #[test]
    fn degenerate_inputs() {
        assert_eq!(assign(&[], 0, 3, 1e6), Vec::<Option<usize>>::new());
        assert_eq!(assign(&[], 2, 0, 1e6), vec![None, None]);
        assert_eq!(assign(&[1.0], 2, 2, 1e6), vec![None, None], "wrong length");
        let a = assign(&[f64::NAN, 1.0], 1, 2, 1e6);
        assert_eq!(a, vec![Some(1)]);
    }

    proptest! {
        /// The assignment is one-to-one, covers min(rows, cols) rows, and its cost equals the
        /// exhaustive optimum.
        #[test]
        fn optimal_and_injective(rows in 1usize..6, cols in 1usize..6, seed in prop::collection::vec(0.0f64..10.0, 36)) {
            let cost: Vec<f64> = seed[..rows * cols].to_vec();
            let a = assign(&cost, rows, cols, 1e6);
            let mut seen = vec![false; cols];
            for j in a.iter().flatten() {
                prop_assert!(!seen[*j]);
                seen[*j] = true;
            }
            prop_assert_eq!(a.iter().flatten().count(), rows.min(cols));
            prop_assert!((total(&cost, cols, &a) - brute(&cost, rows, cols)).abs() < 1e-9);
        }
    }
}
