//! A factor-once, solve-many symmetric positive definite sparse solver.
//!
//! Both ARAP methods minimise quadratic energies whose normal matrix depends
//! only on the rest mesh and the anchor set (Igarashi et al. 2005, §4: "the
//! matrices G' and H' are computed and factored once when the user places the
//! handles"; Alexa et al. 2000, §4: the matrix is the same for every frame).
//! This module builds such a matrix from `(row, col, value)` triplets
//! (duplicates are summed) and keeps its sparse Cholesky factor
//! `P A Pᵀ = L Lᵀ` (faer's supernodal/simplicial LLᵀ with an AMD fill-reducing
//! ordering `P`). Every later solve is two triangular back-substitutions.

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::Llt;
use faer::sparse::{SparseColMat, Triplet};
use faer::{MatMut, Side};

use crate::error::{Error, Result};

/// A factored symmetric positive definite matrix of size `n × n`.
#[derive(Clone, Debug)]
pub(crate) struct SpdSolver {
    n: usize,
    llt: Option<Llt<usize, f64>>,
}

impl SpdSolver {
    /// Factors the matrix given by `entries` (both triangles may be given;
    /// only the lower one is read; duplicates are summed). `what` names the
    /// system in error messages.
    pub(crate) fn new(n: usize, entries: &[(usize, usize, f64)], what: &str) -> Result<Self> {
        if n == 0 {
            return Ok(SpdSolver { n, llt: None });
        }
        let mut triplets = Vec::with_capacity(entries.len());
        for &(row, col, val) in entries {
            if row >= n || col >= n || !val.is_finite() {
                return Err(Error::Internal(format!(
                    "{what}: bad matrix entry ({row}, {col}) = {val} for size {n}"
                )));
            }
            if row >= col {
                triplets.push(Triplet::new(row, col, val));
            }
        }
        let mat = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets)
            .map_err(|e| Error::Internal(format!("{what}: cannot build sparse matrix: {e:?}")))?;
        let llt = mat.sp_cholesky(Side::Lower).map_err(|e| {
            Error::Internal(format!(
                "{what}: matrix is not positive definite (degenerate mesh or anchors?): {e:?}"
            ))
        })?;
        Ok(SpdSolver { n, llt: Some(llt) })
    }

    /// The size of the system.
    pub(crate) fn size(&self) -> usize {
        self.n
    }

    /// Solves `A X = B` in place for `cols` right-hand sides stored column
    /// after column in `rhs` (`rhs.len() == n * cols`).
    pub(crate) fn solve_in_place(&self, rhs: &mut [f64], cols: usize) {
        let Some(llt) = &self.llt else { return };
        if cols == 0 || rhs.len() != self.n * cols {
            return;
        }
        let mat = MatMut::from_column_major_slice_mut(rhs, self.n, cols);
        llt.solve_in_place(mat);
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn solves_small_spd_system_with_summed_duplicates() {
        // A = [[4, 1, 0], [1, 3, 1], [0, 1, 2]], given with split entries.
        let entries = [
            (0, 0, 3.0),
            (0, 0, 1.0),
            (1, 0, 1.0),
            (0, 1, 1.0),
            (1, 1, 3.0),
            (2, 1, 0.5),
            (2, 1, 0.5),
            (1, 2, 1.0),
            (2, 2, 2.0),
        ];
        let s = SpdSolver::new(3, &entries, "test").unwrap();
        let x = [1.0, -2.0, 3.0];
        let mut b = vec![
            4.0 * x[0] + x[1],
            x[0] + 3.0 * x[1] + x[2],
            x[1] + 2.0 * x[2],
        ];
        // Second column: 2x.
        b.extend(b.clone().iter().map(|v| 2.0 * v));
        s.solve_in_place(&mut b, 2);
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-12);
            assert!((b[3 + i] - 2.0 * x[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn singular_matrix_is_an_error() {
        let entries = [(0, 0, 1.0), (1, 0, 1.0), (0, 1, 1.0), (1, 1, 1.0)];
        assert!(SpdSolver::new(2, &entries, "test").is_err());
    }
}
