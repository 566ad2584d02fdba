//! Cholesky factorisation of one person's normal equations, in a fill-reducing order.
//!
//! A keypoint's residual depends on the root (translation, shape, global orientation) and on
//! its own kinematic chain only, so most of H is structurally zero: the two hands do not
//! couple, nor do the fingers of one hand, nor the legs with the arms. Eliminating the
//! sparsest parameters first (the fingers and limbs, the root last), a right-looking
//! factorisation that skips zero multipliers creates almost no fill-in. With the same
//! arithmetic per entry as a dense factorisation, it does several times less of it.

use nalgebra::{DMatrix, DVector};

/// L Lᵀ = P H Pᵀ, with P ordering the parameters by their number of non-zeros in H.
#[derive(Debug, Clone)]
pub(crate) struct PersonCholesky {
    n: usize,
    /// `order[k]` is the parameter eliminated k-th.
    order: Vec<usize>,
    /// L, column-major n × n (lower triangle used).
    l: Vec<f64>,
    /// Per column k, the rows below the diagonal where L is non-zero, ascending.
    below: Vec<Vec<usize>>,
}

impl PersonCholesky {
    /// Factors a symmetric matrix; `None` if it is not positive definite.
    pub fn new(h: &DMatrix<f64>) -> Option<Self> {
        let n = h.nrows();
        if h.ncols() != n {
            return None;
        }
        let mut count: Vec<(usize, usize)> = (0..n)
            .map(|c| (h.column(c).iter().filter(|x| **x != 0.0).count(), c))
            .collect();
        // Stable on ties: the same order for the same pattern.
        count.sort();
        let order: Vec<usize> = count.into_iter().map(|(_, c)| c).collect();
        let mut l = vec![0.0; n * n];
        for (j, &cj) in order.iter().enumerate() {
            for (i, &ci) in order.iter().enumerate().skip(j) {
                l[i + j * n] = h[(ci, cj)];
            }
        }
        let mut below: Vec<Vec<usize>> = Vec::with_capacity(n);
        let mut rows: Vec<usize> = Vec::with_capacity(n);
        for k in 0..n {
            let pivot = l[k + k * n];
            if pivot.is_nan() || pivot <= 0.0 || pivot.is_infinite() {
                return None;
            }
            let lkk = pivot.sqrt();
            l[k + k * n] = lkk;
            rows.clear();
            for i in k + 1..n {
                let v = l[i + k * n];
                if v != 0.0 {
                    l[i + k * n] = v / lkk;
                    rows.push(i);
                }
            }
            // The trailing update A[i, j] -= L[i, k] L[j, k] over the non-zero rows only.
            for (a, &j) in rows.iter().enumerate() {
                let ljk = l[j + k * n];
                let (head, tail) = l.split_at_mut(j * n);
                let col_k = &head[k * n..k * n + n];
                let col_j = &mut tail[..n];
                for &i in &rows[a..] {
                    col_j[i] -= col_k[i] * ljk;
                }
            }
            below.push(rows.clone());
        }
        Some(Self { n, order, l, below })
    }

    /// y ← L⁻¹ y on a permuted vector.
    fn forward_permuted(&self, y: &mut [f64]) {
        let n = self.n;
        for k in 0..n {
            y[k] /= self.l[k + k * n];
            let yk = y[k];
            for &i in &self.below[k] {
                y[i] -= self.l[i + k * n] * yk;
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
        let n = self.n;
        self.forward_permuted(y);
        for k in (0..n).rev() {
            let mut s = y[k];
            for &i in &self.below[k] {
                s -= self.l[i + k * n] * y[i];
            }
            y[k] = s / self.l[k + k * n];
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
        let stored: usize = ours.below.iter().map(Vec::len).sum();
        assert!(
            stored < n * (n - 1) / 2 / 2,
            "{stored} of {}",
            n * (n - 1) / 2
        );
    }

    #[test]
    fn an_indefinite_matrix_is_refused() {
        let mut h = arrow(4, 2, 3);
        h[(3, 3)] = -1.0;
        assert!(PersonCholesky::new(&h).is_none());
        assert!(PersonCholesky::new(&DMatrix::<f64>::zeros(2, 3)).is_none());
    }
}
