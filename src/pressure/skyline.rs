//! Cholesky factorisation A = L L^T of a sparse symmetric positive definite matrix in
//! skyline (profile) storage: row i of L is kept from its first non-zero column f_i to the
//! diagonal, where all its fill lies. For the coarse matrix of box aggregates numbered
//! x-fastest the profile is about one row of boxes wide, so factorising costs
//! m w^2 / 2 flops and a solve 2 m w instead of m^3 / 3 and 2 m^2 (w: the profile's width).
//! Sequential and in a fixed order: the same input gives the same bits on every rank.

/// The factor L by rows: row i holds columns first[i]..=i at start[i]...
#[derive(Debug, Clone, Default)]
pub struct Skyline {
    first: Vec<usize>,
    start: Vec<usize>,
    l: Vec<f64>,
}

impl Skyline {
    /// Factorises the symmetric matrix of order `m` given by its lower-triangle entries
    /// (row, column, value) with column <= row (entries above the diagonal are ignored,
    /// repeated ones added). None where the matrix is not positive definite.
    pub fn factor(
        m: usize,
        lower: impl Iterator<Item = (usize, usize, f64)> + Clone,
    ) -> Option<Skyline> {
        let mut first: Vec<usize> = (0..m).collect();
        for (i, j, _) in lower.clone() {
            if j <= i && i < m {
                first[i] = first[i].min(j);
            }
        }
        let mut start = Vec::with_capacity(m + 1);
        let mut len = 0;
        for (i, f) in first.iter().enumerate() {
            start.push(len);
            len += i - f + 1;
        }
        start.push(len);
        let mut l = vec![0.0; len];
        for (i, j, v) in lower {
            if j <= i && i < m {
                l[start[i] + j - first[i]] += v;
            }
        }
        // Row by row: L_ij = (A_ij - sum_k L_ik L_jk) / L_jj over the common profile.
        for i in 0..m {
            let (fi, si) = (first[i], start[i]);
            for j in fi..=i {
                let (fj, sj) = (first[j], start[j]);
                let k0 = fi.max(fj);
                let mut s = l[si + j - fi];
                for k in k0..j {
                    s -= l[si + k - fi] * l[sj + k - fj];
                }
                if j < i {
                    s /= l[sj + j - fj];
                } else if s > 0.0 && s.is_finite() {
                    s = s.sqrt();
                } else {
                    return None;
                }
                l[si + j - fi] = s;
            }
        }
        Some(Skyline { first, start, l })
    }

    /// Order of the matrix.
    pub fn len(&self) -> usize {
        self.first.len()
    }

    pub fn is_empty(&self) -> bool {
        self.first.is_empty()
    }

    /// Entries stored (the profile).
    pub fn stored(&self) -> usize {
        self.l.len()
    }

    /// b <- A^-1 b.
    pub fn solve(&self, b: &mut [f64]) {
        let m = self.len();
        // L y = b
        for i in 0..m {
            let (fi, si) = (self.first[i], self.start[i]);
            let row = &self.l[si..si + i - fi + 1];
            let mut s = b[i];
            for (k, lk) in (fi..i).zip(row) {
                s -= lk * b[k];
            }
            b[i] = s / row[i - fi];
        }
        // L^T x = y, by rows of L from the last.
        for i in (0..m).rev() {
            let (fi, si) = (self.first[i], self.start[i]);
            let row = &self.l[si..si + i - fi + 1];
            let xi = b[i] / row[i - fi];
            b[i] = xi;
            for (k, lk) in (fi..i).zip(row) {
                b[k] -= lk * xi;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    #[test]
    fn solves_like_a_dense_cholesky_and_refuses_an_indefinite_matrix() {
        // A banded SPD matrix with a ragged profile.
        let m = 60;
        let mut a = DMatrix::<f64>::zeros(m, m);
        for i in 0..m {
            a[(i, i)] = 4.0 + (i % 3) as f64;
            for d in [1usize, 7] {
                if i >= d && (i * d) % 5 != 0 {
                    a[(i, i - d)] = -1.0;
                    a[(i - d, i)] = -1.0;
                }
            }
        }
        let lower: Vec<(usize, usize, f64)> = (0..m)
            .flat_map(|i| (0..m).map(move |j| (i, j)))
            .filter(|&(i, j)| a[(i, j)] != 0.0)
            .map(|(i, j)| (i, j, a[(i, j)]))
            .collect();
        let f = Skyline::factor(m, lower.iter().copied()).expect("SPD");
        assert!(f.stored() < m * (m + 1) / 2 / 3, "profile {}", f.stored());
        let b: Vec<f64> = (0..m).map(|i| (i as f64 * 0.3).sin()).collect();
        let mut x = b.clone();
        f.solve(&mut x);
        let want = a
            .clone()
            .cholesky()
            .expect("SPD")
            .solve(&DVector::from_vec(b));
        let err = x
            .iter()
            .zip(want.iter())
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-12, "max difference {err}");
        // Not positive definite: refused.
        let mut bad = lower.clone();
        bad.push((5, 5, -10.0));
        assert!(Skyline::factor(m, bad.into_iter()).is_none());
    }
}
