//! Optimal assignment of detections to tracks: the rectangular linear sum assignment problem.
//!
//! Solved with the `lsap` crate, a Rust port of scipy's `linear_sum_assignment` (the shortest
//! augmenting path method of Crouse, 2016, a Jonker–Volgenant variant), so results agree with
//! scipy. This module adds input validation and the acceptance threshold of the tracker.

/// Why a cost matrix was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum AssignmentError {
    /// The matrix does not have `rows × cols` entries.
    #[error("cost matrix has {got} entries, expected {rows} × {cols}")]
    Shape {
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
        /// Entries given.
        got: usize,
    },
    /// A NaN or infinite cost.
    #[error("cost[{row}][{col}] = {value} is not finite")]
    NotFinite {
        /// Row.
        row: usize,
        /// Column.
        col: usize,
        /// The value.
        value: f64,
    },
    /// The solver failed (it cannot for finite costs; kept for completeness).
    #[error("assignment solver failed: {0}")]
    Solver(String),
}

/// A row-major cost matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct CostMatrix {
    /// Rows (e.g. tracks).
    pub rows: usize,
    /// Columns (e.g. detections).
    pub cols: usize,
    /// `rows × cols` costs, row-major.
    pub costs: Vec<f64>,
}

impl CostMatrix {
    /// A matrix from row-major costs.
    pub fn new(rows: usize, cols: usize, costs: Vec<f64>) -> Result<Self, AssignmentError> {
        if costs.len() != rows * cols {
            return Err(AssignmentError::Shape {
                rows,
                cols,
                got: costs.len(),
            });
        }
        if let Some(k) = costs.iter().position(|c| !c.is_finite()) {
            return Err(AssignmentError::NotFinite {
                row: k / cols.max(1),
                col: k % cols.max(1),
                value: costs[k],
            });
        }
        Ok(Self { rows, cols, costs })
    }

    /// The cost of row `r`, column `c`.
    pub fn get(&self, r: usize, c: usize) -> f64 {
        self.costs[r * self.cols + c]
    }
}

/// The minimum-cost assignment: `min(rows, cols)` (row, column) pairs, sorted by row.
pub fn solve(m: &CostMatrix) -> Result<Vec<(usize, usize)>, AssignmentError> {
    let (r, c) = lsap::solve(m.rows, m.cols, &m.costs, false)
        .map_err(|e| AssignmentError::Solver(e.to_string()))?;
    let mut pairs: Vec<(usize, usize)> = r.into_iter().zip(c).collect();
    pairs.sort();
    Ok(pairs)
}

/// Total cost of an assignment.
pub fn total_cost(m: &CostMatrix, pairs: &[(usize, usize)]) -> f64 {
    pairs.iter().map(|&(r, c)| m.get(r, c)).sum()
}

/// The optimal assignment, keeping only pairs whose cost is below `eta` (the tracker's acceptance
/// threshold η); rows and columns left out are unmatched.
pub fn solve_gated(m: &CostMatrix, eta: f64) -> Result<Vec<(usize, usize)>, AssignmentError> {
    Ok(solve(m)?
        .into_iter()
        .filter(|&(r, c)| m.get(r, c) < eta)
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Minimum total cost over all assignments of min(rows, cols) pairs, by enumeration.
    fn brute_force(m: &CostMatrix) -> f64 {
        fn rec(m: &CostMatrix, row: usize, used: &mut Vec<bool>, left: usize) -> f64 {
            if left == 0 {
                return 0.0;
            }
            if m.rows - row < left {
                return f64::INFINITY;
            }
            // Either skip this row (if rows > cols) or assign it.
            let mut best = rec(m, row + 1, used, left);
            for c in 0..m.cols {
                if !used[c] {
                    used[c] = true;
                    best = best.min(m.get(row, c) + rec(m, row + 1, used, left - 1));
                    used[c] = false;
                }
            }
            best
        }
        let mut used = vec![false; m.cols];
        rec(m, 0, &mut used, m.rows.min(m.cols))
    }

    #[test]
    fn hand_computed_square_and_rectangular_cases() {
        // The classic 3×3 example: optimum 1 + 2 + 2 = 5 (rows 0→1, 1→0, 2→2).
        let m = CostMatrix::new(3, 3, vec![4.0, 1.0, 3.0, 2.0, 0.0, 5.0, 3.0, 2.0, 2.0]).unwrap();
        let p = solve(&m).unwrap();
        assert_eq!(p, vec![(0, 1), (1, 0), (2, 2)]);
        assert_eq!(total_cost(&m, &p), 5.0);
        // 2 tracks, 3 detections: each track takes its cheapest distinct detection.
        let m = CostMatrix::new(2, 3, vec![0.9, 0.1, 0.5, 0.2, 0.15, 0.8]).unwrap();
        assert_eq!(solve(&m).unwrap(), vec![(0, 1), (1, 0)]);
        // Gating drops the pair above η.
        assert_eq!(solve_gated(&m, 0.18).unwrap(), vec![(0, 1)]);
    }

    #[test]
    fn bad_matrices_are_refused() {
        assert!(matches!(
            CostMatrix::new(2, 2, vec![0.0; 3]),
            Err(AssignmentError::Shape { .. })
        ));
        let e = CostMatrix::new(2, 2, vec![0.0, 1.0, f64::NAN, 0.0]).unwrap_err();
        assert!(
            matches!(e, AssignmentError::NotFinite { row: 1, col: 0, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("cost[1][0]"));
        assert!(
            solve(&CostMatrix::new(0, 3, vec![]).unwrap())
                .unwrap()
                .is_empty()
        );
    }

    proptest! {
        #[test]
        fn agrees_with_brute_force(rows in 1usize..6, cols in 1usize..6, seed in any::<u64>()) {
            use rand::{RngExt, SeedableRng};
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let costs: Vec<f64> = (0..rows * cols).map(|_| rng.random_range(0.0..10.0)).collect();
            let m = CostMatrix::new(rows, cols, costs).unwrap();
            let p = solve(&m).unwrap();
            prop_assert_eq!(p.len(), rows.min(cols));
            let mut seen_r: Vec<usize> = p.iter().map(|x| x.0).collect();
            let mut seen_c: Vec<usize> = p.iter().map(|x| x.1).collect();
            seen_r.dedup();
            seen_c.sort();
            seen_c.dedup();
            prop_assert_eq!(seen_r.len(), p.len());
            prop_assert_eq!(seen_c.len(), p.len());
            prop_assert!((total_cost(&m, &p) - brute_force(&m)).abs() < 1e-9);
        }
    }
}
