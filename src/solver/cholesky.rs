//! Cholesky factorisation of one person's normal equations, in a fill-reducing order.
//!
//! A keypoint's residual depends on the root (translation, shape, global orientation) and on
//! its own kinematic chain only, so most of H is structurally zero: the two hands do not
//! couple, nor do the fingers of one hand, nor the legs with the arms. Eliminating the
//! sparsest parameters first (the fingers and limbs, the root last), a right-looking
//! factorisation that skips zero multipliers creates almost no fill-in. With the same
//! arithmetic per entry as a dense factorisation, it does several times less of it.
//!
//! Our own rather than a crate's: nalgebra's Cholesky is dense, and the sparse crates factor a
//! general pattern with a symbolic analysis per matrix, where this order is fixed by the body's
//! kinematic tree and known before any matrix exists.

use nalgebra::{DMatrix, DVector};

/// L Lᵀ = P (H + D) Pᵀ, with P ordering the parameters by their number of non-zeros in H and D
/// an optional diagonal (the damping). L is stored by columns, its non-zeros only.
#[derive(Debug, Clone)]
pub(crate) struct PersonCholesky {
    n: usize,
    /// `order[k]` is the parameter eliminated k-th.
    order: Vec<usize>,
    /// L's diagonal.
    diagonal: Vec<f64>,
    /// Column k's rows below the diagonal where L is non-zero, ascending, are
    /// `below[below_start[k]..below_start[k + 1]]`, and L's entries there are `values[…]`
    /// over the same range.
    below: Vec<usize>,
    values: Vec<f64>,
    below_start: Vec<usize>,
}

/// The elimination order of [`PersonCholesky`]: the parameters by their number of non-zeros
/// in H, stable on ties (the same order for the same pattern). A damped H has the same
/// pattern, so one order serves every damping of it.
pub(crate) fn fill_reducing_order(h: &DMatrix<f64>) -> Vec<usize> {
    let n = h.nrows().max(1);
    let mut count: Vec<(usize, usize)> = h
        .as_slice()
        .chunks(n)
        .enumerate()
        .map(|(c, column)| (column.iter().map(|x| usize::from(*x != 0.0)).sum(), c))
        .collect();
    count.sort();
    count.into_iter().map(|(_, c)| c).collect()
}

impl PersonCholesky {
    /// Factors a symmetric matrix; `None` if it is not positive definite.
    #[cfg(test)]
    pub fn new(h: &DMatrix<f64>) -> Option<Self> {
        Self::with_order(h, &fill_reducing_order(h), None)
    }

    /// Factors H + diag(`diagonal`) eliminating in `order` (a permutation of H's parameters,
    /// see [`fill_reducing_order`]); `None` if it is not positive definite or the shapes do
    /// not match.
    pub fn with_order(h: &DMatrix<f64>, order: &[usize], diagonal: Option<&[f64]>) -> Option<Self> {
        let n = h.nrows();
        if h.ncols() != n || order.len() != n || diagonal.is_some_and(|d| d.len() != n) {
            return None;
        }
        // Only the lower triangle is written and read.
        let mut dense = vec![0.0; n * n];
        Self::factor_in(h, order, diagonal, &mut dense)
    }

    /// The right-looking factorisation in `l` (n × n, column-major; only its lower triangle
    /// is written and read).
    fn factor_in(
        h: &DMatrix<f64>,
        order: &[usize],
        diagonal: Option<&[f64]>,
        l: &mut [f64],
    ) -> Option<Self> {
        let n = h.nrows();
        let hs = h.as_slice();
        for (j, &cj) in order.iter().enumerate() {
            let column = hs.get(cj * n..(cj + 1) * n)?;
            for (i, &ci) in order.iter().enumerate().skip(j) {
                l[i + j * n] = *column.get(ci)?;
            }
            if let Some(d) = diagonal {
                l[j + j * n] += d[cj];
            }
        }
        let mut diag = Vec::with_capacity(n);
        let mut below: Vec<usize> = Vec::with_capacity(n * 8);
        let mut values: Vec<f64> = Vec::with_capacity(n * 8);
        let mut below_start: Vec<usize> = Vec::with_capacity(n + 1);
        let mut runs: Vec<(usize, usize)> = Vec::with_capacity(n);
        for k in 0..n {
            let pivot = l[k + k * n];
            if pivot.is_nan() || pivot <= 0.0 || pivot.is_infinite() {
                return None;
            }
            let lkk = pivot.sqrt();
            diag.push(lkk);
            let start = below.len();
            below_start.push(start);
            for i in k + 1..n {
                let v = l[i + k * n];
                if v != 0.0 {
                    below.push(i);
                    values.push(v / lkk);
                }
            }
            let rows = &below[start..];
            let column = &values[start..];
            // The non-zero rows come in runs of consecutive indices (a joint's three
            // parameters share their pattern and are eliminated together; the dense root
            // block closes the order): (first position in `rows`, one past the last).
            runs.clear();
            for (p, &i) in rows.iter().enumerate() {
                match runs.last_mut() {
                    Some((first, end)) if rows[*first] + (*end - *first) == i => *end = p + 1,
                    _ => runs.push((p, p + 1)),
                }
            }
            // The trailing update A[i, j] -= L[i, k] L[j, k] over the non-zero rows only
            // (the lower triangle, i ≥ j), run by run on slices.
            for (a, (&j, &ljk)) in rows.iter().zip(column).enumerate() {
                let col_j = &mut l[j * n..(j + 1) * n];
                for &(first, end) in &runs {
                    if end <= a {
                        continue;
                    }
                    let from = first.max(a);
                    let i0 = rows[from];
                    let target = &mut col_j[i0..i0 + (end - from)];
                    for (x, &lik) in target.iter_mut().zip(&column[from..end]) {
                        *x -= lik * ljk;
                    }
                }
            }
        }
        below_start.push(below.len());
        Some(Self {
            n,
            order: order.to_vec(),
            diagonal: diag,
            below,
            values,
            below_start,
        })
    }

    /// Column k's non-zero rows below the diagonal and L's entries there.
    fn below(&self, k: usize) -> (&[usize], &[f64]) {
        let range = self.below_start[k]..self.below_start[k + 1];
        (&self.below[range.clone()], &self.values[range])
    }

    /// y ← L⁻¹ y on a permuted vector.
    fn forward_permuted(&self, y: &mut [f64]) {
        for k in 0..self.n {
            y[k] /= self.diagonal[k];
            let yk = y[k];
            let (rows, column) = self.below(k);
            for (&i, &lik) in rows.iter().zip(column) {
                y[i] -= lik * yk;
            }
        }
    }

    /// L⁻¹ P B, column by column: with W = L⁻¹ P B, Bᵀ H⁻¹ B = Wᵀ W (a Schur complement from
    /// forward substitutions alone).
    pub fn forward_matrix(&self, b: &DMatrix<f64>) -> DMatrix<f64> {
        let mut w = DMatrix::zeros(self.n, b.ncols());
        let mut y = vec![0.0; self.n];
        for col in 0..b.ncols() {
            for (k, &c) in self.order.iter().enumerate() {
                y[k] = b[(c, col)];
            }
            self.forward_permuted(&mut y);
            w.column_mut(col).copy_from_slice(&y);
        }
        w
    }

    /// Solves H x = b in place on the permuted vector.
    fn solve_permuted(&self, y: &mut [f64]) {
        self.forward_permuted(y);
        for k in (0..self.n).rev() {
            let (rows, column) = self.below(k);
            let mut s = y[k];
            for (&i, &lik) in rows.iter().zip(column) {
                s -= lik * y[i];
            }
            y[k] = s / self.diagonal[k];
        }
    }

    /// H⁻¹ b.
    pub fn solve(&self, b: &DVector<f64>) -> DVector<f64> {
        let mut y: Vec<f64> = self.order.iter().map(|&c| b[c]).collect();
        self.solve_permuted(&mut y);
        let mut x = DVector::zeros(self.n);
        for (k, &c) in self.order.iter().enumerate() {
            x[c] = y[k];
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A symmetric positive definite matrix with a person-like pattern: a dense root block
    /// and independent chains that couple to the root only.
    fn arrow(n_root: usize, chains: usize, chain_len: usize) -> DMatrix<f64> {
        let n = n_root + chains * chain_len;
        let mut j = DMatrix::<f64>::zeros(3 * n, n);
        let mut row = 0;
        let next = |k: usize| ((k * 7919 + 13) % 101) as f64 / 50.0 - 1.0;
        let mut seed = 0usize;
        for c in 0..chains {
            for r in 0..chain_len * 3 {
                for col in 0..n_root {
                    seed += 1;
                    j[(row, col)] = next(seed);
                }
                for col in 0..=(r / 3).min(chain_len - 1) {
                    seed += 1;
                    j[(row, n_root + c * chain_len + col)] = next(seed);
                }
                row += 1;
            }
        }
        // Interleave the root among the chains so that the ordering has work to do.
        let mut h = j.transpose() * &j + DMatrix::<f64>::identity(n, n) * 0.1;
        let p: Vec<usize> = (0..n).map(|k| (k * 5) % n).collect();
        let mut permuted = h.clone();
        for a in 0..n {
            for b in 0..n {
                permuted[(a, b)] = h[(p[a], p[b])];
            }
        }
        std::mem::swap(&mut h, &mut permuted);
        h
    }

    #[test]
    fn solves_match_nalgebras_dense_cholesky() {
        let h = arrow(13, 10, 9);
        let n = h.nrows();
        let ours = PersonCholesky::new(&h).expect("positive definite");
        let dense = h.clone().cholesky().expect("positive definite");
        let b = DVector::from_fn(n, |i, _| (i as f64 * 0.37).sin());
        let (x, reference) = (ours.solve(&b), dense.solve(&b));
        assert!(
            (&x - &reference).norm() <= 1e-10 * reference.norm(),
            "{}",
            (&x - &reference).norm()
        );
        assert!((&h * &x - &b).norm() <= 1e-10 * b.norm());
        let m = DMatrix::from_fn(n, 9, |i, j| ((i * 3 + j) as f64 * 0.11).cos());
        let rm = dense.solve(&m);
        // Forward substitutions give the Schur complement Mᵀ H⁻¹ M = Wᵀ W.
        let w = ours.forward_matrix(&m);
        let schur = m.transpose() * &rm;
        assert!((w.transpose() * &w - &schur).norm() <= 1e-10 * schur.norm());
        // The chains were eliminated before the root: little fill-in.
        let stored = ours.below.len();
        assert!(
            stored < n * (n - 1) / 2 / 2,
            "{stored} of {}",
            n * (n - 1) / 2
        );
    }

    #[test]
    fn a_diagonal_added_in_the_factorisation_equals_a_damped_matrix() {
        let h = arrow(13, 10, 9);
        let n = h.nrows();
        let d: Vec<f64> = (0..n).map(|k| 0.01 * (1 + k % 7) as f64).collect();
        let ours = PersonCholesky::with_order(&h, &fill_reducing_order(&h), Some(&d))
            .expect("positive definite");
        let damped = &h + DMatrix::from_diagonal(&DVector::from_column_slice(&d));
        let b = DVector::from_fn(n, |i, _| (i as f64 * 0.53).cos());
        let reference = damped
            .clone()
            .cholesky()
            .expect("positive definite")
            .solve(&b);
        let x = ours.solve(&b);
        assert!((&x - &reference).norm() <= 1e-10 * reference.norm());
        // A wrong-length order or diagonal is refused, not indexed out of bounds.
        assert!(PersonCholesky::with_order(&h, &[0, 1], None).is_none());
        assert!(PersonCholesky::with_order(&h, &fill_reducing_order(&h), Some(&d[1..])).is_none());
    }

    #[test]
    fn an_indefinite_matrix_is_refused() {
        let mut h = arrow(4, 2, 3);
        h[(3, 3)] = -1.0;
        assert!(PersonCholesky::new(&h).is_none());
        assert!(PersonCholesky::new(&DMatrix::<f64>::zeros(2, 3)).is_none());
    }
}
