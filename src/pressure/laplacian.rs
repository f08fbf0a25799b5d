//! Laplacian models of the pressure Poisson equation. Each is a symmetric pairwise sum
//!
//!   lap(p)_i = C sum_j K(r_ij) (p_j - p_i),   C = 2d / sum_j K(r_ij) r_ij^2,
//!
//! with the sum in C taken over the interior sites of the initial lattice (as lambda is),
//! so that the Laplacian of a quadratic field is exact on that lattice. A symmetric pair
//! weight keeps the PPE matrix symmetric, so CG applies unchanged.
//!
//! - `Standard` (Koshizuka & Oka 1996): K = w = r_e / r - 1, C = 2d / (lambda n0).
//! - `HigherOrder` (Khayyer & Gotoh 2010, Appl. Ocean Res. 32, 124-131): K = r_e / r^3, the
//!   divergence of the MPS gradient's kernel derivative, w'' + (d - 1) w' / r, for w = r_e/r - 1
//!   in 2D. Khayyer & Gotoh take C = 1/n0 from the continuum; on the hex lattice at
//!   r_e = 2.1 d_p that Laplacian of x^2 is 1.60 instead of 2, so mpsflow calibrates C on the
//!   lattice instead. In 3D the same derivation gives zero for this w; mpsflow keeps the pair
//!   weight r_e / r^3 with the calibrated C there too (a consistent Laplacian on the lattice,
//!   not a published 3D model).

use crate::kernel::weight;
use crate::lattice::{Lattice, LatticeConstants};

pub use crate::config::LaplacianScheme;

impl LaplacianScheme {
    /// Pair weight K of a pair within r_e whose MPS weight is w = r_e / r - 1 (so that
    /// r_e / r = 1 + w); dimensionless: the higher-order K is r_e^2 times r_e / r^3, and C
    /// absorbs the scale.
    #[inline(always)]
    pub fn pair(self, w: f64) -> f64 {
        match self {
            LaplacianScheme::Standard => w,
            LaplacianScheme::HigherOrder => {
                let q = 1.0 + w;
                q * q * q
            }
        }
    }

    /// C = 2d / sum_j K(r_ij) r_ij^2 over the neighbours of an interior site of the lattice.
    /// The standard form's is 2d / (lambda n0) from `consts`, the same bits as the viscous
    /// Laplacian's constant.
    pub fn constant<const D: usize>(
        self,
        lattice: Lattice,
        consts: &LatticeConstants,
        dp: f64,
        re: f64,
    ) -> f64 {
        match self {
            LaplacianScheme::Standard => 2.0 * D as f64 / (consts.lambda * consts.n0),
            LaplacianScheme::HigherOrder => {
                let s = lattice.interior_sum::<D>(dp, re, |r| self.pair(weight(r, re)) * r * r);
                2.0 * D as f64 / s
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Vector;

    #[test]
    fn standard_constant_is_two_d_over_lambda_n0() {
        let (dp, re) = (0.01, 0.021);
        let c = LatticeConstants::compute::<2>(Lattice::Hex, dp, re);
        let k = LaplacianScheme::Standard.constant::<2>(Lattice::Hex, &c, dp, re);
        assert!((k * c.lambda * c.n0 / 4.0 - 1.0).abs() < 1e-12);
        // The general sum gives the same constant, to rounding.
        let s = Lattice::Hex.interior_sum::<2>(dp, re, |r| weight(r, re) * r * r);
        assert!((k * s / 4.0 - 1.0).abs() < 1e-12);
    }

    /// Laplacian of p = x_k^2 (exactly 2) at an interior site, per axis, and of a smooth
    /// non-polynomial field, p = cos(x / L) cos(y / L) (3D: times cos(z / L)), against -d/L^2 p.
    fn errors<const D: usize>(l: Lattice, s: LaplacianScheme) -> (f64, f64) {
        let dp = 0.01;
        let re = 2.1 * dp;
        let consts = LatticeConstants::compute::<D>(l, dp, re);
        let c = s.constant::<D>(l, &consts, dp, re);
        let sites = l.sites_in_box::<D>(dp, &[0.0; D], &[-8.0 * dp; D], &[8.0 * dp; D]);
        let ci = sites
            .iter()
            .min_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared()))
            .copied()
            .unwrap_or_else(Vector::<D>::zeros);
        let big_l = 4.0 * dp;
        let f = |x: &Vector<D>| (0..D).map(|k| (x[k] / big_l + 0.3).cos()).product::<f64>();
        let mut quad = 0.0f64;
        for k in 0..D {
            let mut sum = 0.0;
            for x in &sites {
                let r = (x - ci).norm();
                if r > 1e-12 && r < re {
                    sum += s.pair(weight(r, re)) * (x[k] * x[k] - ci[k] * ci[k]);
                }
            }
            quad = quad.max((c * sum - 2.0).abs() / 2.0);
        }
        let mut sum = 0.0;
        for x in &sites {
            let r = (x - ci).norm();
            if r > 1e-12 && r < re {
                sum += s.pair(weight(r, re)) * (f(x) - f(&ci));
            }
        }
        let exact = -(D as f64) / (big_l * big_l) * f(&ci);
        (quad, (c * sum - exact).abs() / exact.abs())
    }

    #[test]
    fn both_laplacians_are_exact_for_quadratics_on_isotropic_lattices() {
        for s in [LaplacianScheme::Standard, LaplacianScheme::HigherOrder] {
            for (l, (q, smooth)) in [
                (Lattice::Square, errors::<2>(Lattice::Square, s)),
                (Lattice::Hex, errors::<2>(Lattice::Hex, s)),
                (Lattice::Cubic, errors::<3>(Lattice::Cubic, s)),
            ] {
                assert!(q < 1e-9, "{s:?} {l:?}: quadratic error {q}");
                // A field varying on 4 d_p: 1.3-2.0% for both, from the fourth-order terms.
                assert!(smooth < 0.03, "{s:?} {l:?}: smooth-field error {smooth}");
            }
        }
    }
}
