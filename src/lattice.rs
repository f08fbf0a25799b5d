//! Initial particle lattices (2D square/hex, 3D cubic/HCP) and the constants n0, N0 and
//! lambda computed from the lattice itself (never from continuum integrals).

use crate::kernel::weight;
use crate::Vector;

/// The lattice of a case (`particles.lattice`; its geometry in `config::particles`).
pub use crate::config::Lattice;

impl Lattice {
    /// Position of site `idx` (in units of d_p, relative to the lattice origin). Index 0 on
    /// every axis sits half a step inside the origin, so a box from the origin is filled
    /// symmetrically.
    fn site(self, idx: &[i64]) -> [f64; 3] {
        let s = self.steps();
        let mut x = [0.0; 3];
        for k in 0..idx.len() {
            x[k] = (idx[k] as f64 + 0.5) * s[k];
        }
        match self {
            Lattice::Square | Lattice::Cubic => {}
            Lattice::Hex => {
                x[0] += self.first_axis_shift(idx);
            }
            Lattice::Hcp => {
                let layer = idx[2].rem_euclid(2) as f64;
                x[0] += self.first_axis_shift(idx);
                x[1] += layer * s[1] / 3.0;
            }
        }
        x
    }

    /// The offset along the first axis of the staggered lattices' rows and layers (in d_p).
    fn first_axis_shift(self, idx: &[i64]) -> f64 {
        match self {
            Lattice::Square | Lattice::Cubic => 0.0,
            Lattice::Hex => 0.5 * idx[1].rem_euclid(2) as f64,
            Lattice::Hcp => 0.5 * idx[1].rem_euclid(2) as f64 + 0.5 * idx[2].rem_euclid(2) as f64,
        }
    }

    /// All sites of the lattice anchored at `origin` with spacing `dp` that lie in the closed
    /// box [lo, hi] (with a tolerance of 1e-9 d_p).
    pub fn sites_in_box<const D: usize>(
        self,
        dp: f64,
        origin: &[f64],
        lo: &[f64],
        hi: &[f64],
    ) -> Vec<Vector<D>> {
        let mut out = Vec::new();
        let (first, last) = self.layers_of_box::<D>(dp, origin, lo, hi);
        for layer in first..=last {
            self.for_each_site_in_layer::<D>(dp, origin, lo, hi, layer, |p| out.push(p));
        }
        out
    }

    /// The last coordinate of every site whose last lattice index is `layer` (the same
    /// arithmetic as the sites themselves, so equal to it bit for bit).
    pub fn layer_height<const D: usize>(self, dp: f64, origin: &[f64], layer: i64) -> f64 {
        let k = D - 1;
        origin[k] + ((layer as f64 + 0.5) * self.steps()[k]) * dp
    }

    /// The range of the last axis's lattice index that `for_each_site_in_layer` covers for
    /// the box [lo, hi] (a margin of two layers each way).
    pub fn layers_of_box<const D: usize>(
        self,
        dp: f64,
        origin: &[f64],
        lo: &[f64],
        hi: &[f64],
    ) -> (i64, i64) {
        let s = self.steps();
        let k = D - 1;
        (
            ((lo[k] - origin[k]) / (s[k] * dp)).floor() as i64 - 2,
            ((hi[k] - origin[k]) / (s[k] * dp)).ceil() as i64 + 2,
        )
    }

    /// Calls `f` for each site of the closed box [lo, hi] (tolerance 1e-9 d_p) whose last
    /// lattice index is `layer`, first axis fastest: layer by layer, the order of
    /// `sites_in_box`, without storing them (the rows of `for_each_row_in_layer`, site by
    /// site).
    pub fn for_each_site_in_layer<const D: usize>(
        self,
        dp: f64,
        origin: &[f64],
        lo: &[f64],
        hi: &[f64],
        layer: i64,
        mut f: impl FnMut(Vector<D>),
    ) {
        self.for_each_row_in_layer::<D>(dp, origin, lo, hi, layer, |row| {
            for i in row.first..=row.last {
                f(row.site(i));
            }
        });
    }
}

/// One row of a layer: the sites with the same lattice indices but the first, which lie in
/// a box (`Lattice::for_each_row_in_layer`); sites `first..=last` along the first axis, in
/// steps of one d_p.
pub struct Row<const D: usize> {
    lattice: Lattice,
    dp: f64,
    origin: [f64; 3],
    idx: [i64; 3],
    /// A site of the row (its other coordinates), and its first axis's step and shift.
    fixed: Vector<D>,
    step: f64,
    shift: f64,
    pub first: i64,
    pub last: i64,
}

impl<const D: usize> Row<D> {
    /// The site of first-axis index `i`: bit for bit the one `for_each_site_in_layer` gives
    /// (the same operations as `Lattice::site` on the first axis).
    #[inline]
    pub fn site(&self, i: i64) -> Vector<D> {
        let mut p = self.fixed;
        let x = (i as f64 + 0.5) * self.step;
        let x = match self.lattice {
            Lattice::Square | Lattice::Cubic => x,
            Lattice::Hex | Lattice::Hcp => x + self.shift,
        };
        p[0] = self.origin[0] + x * self.dp;
        p
    }

    /// Sets the row's other indices.
    fn set(&mut self, idx: [i64; 3]) {
        self.idx = idx;
        let x = self.lattice.site(&idx[..D]);
        for (k, xk) in x.iter().enumerate().take(D) {
            self.fixed[k] = self.origin[k] + xk * self.dp;
        }
        self.shift = self.lattice.first_axis_shift(&idx[..D]);
    }
}

impl Lattice {
    /// Calls `f` for each row of the sites of the closed box [lo, hi] (tolerance 1e-9 d_p)
    /// whose last lattice index is `layer`: the sites `for_each_site_in_layer` gives, a row at
    /// a time, in its order. Rows without a site in the box are skipped.
    pub fn for_each_row_in_layer<const D: usize>(
        self,
        dp: f64,
        origin: &[f64],
        lo: &[f64],
        hi: &[f64],
        layer: i64,
        mut f: impl FnMut(&Row<D>),
    ) {
        let s = self.steps();
        let tol = 1e-9 * dp;
        let mut first = [0i64; 3];
        let mut last = [0i64; 3];
        for k in 0..D {
            first[k] = ((lo[k] - origin[k]) / (s[k] * dp)).floor() as i64 - 2;
            last[k] = ((hi[k] - origin[k]) / (s[k] * dp)).ceil() as i64 + 2;
        }
        first[D - 1] = layer;
        last[D - 1] = layer;
        let mut o = [0.0; 3];
        o[..D].copy_from_slice(&origin[..D]);
        let mut row = Row::<D> {
            lattice: self,
            dp,
            origin: o,
            idx: first,
            fixed: Vector::<D>::zeros(),
            step: s[0],
            shift: 0.0,
            first: 0,
            last: -1,
        };
        row.set(first);
        let inside = |p: &Vector<D>, k: usize| p[k] >= lo[k] - tol && p[k] <= hi[k] + tol;
        loop {
            // The other axes are fixed along the row; the first axis's inside sites are
            // contiguous.
            let probe = row.site(first[0]);
            if (1..D).all(|k| inside(&probe, k)) {
                let (mut a, mut b) = (first[0], last[0]);
                while a <= b && !inside(&row.site(a), 0) {
                    a += 1;
                }
                while b >= a && !inside(&row.site(b), 0) {
                    b -= 1;
                }
                if a <= b {
                    row.first = a;
                    row.last = b;
                    f(&row);
                }
            }
            // Odometer over the other axes but the last, second axis fastest.
            let mut k = 1;
            loop {
                if k >= D - 1 {
                    return;
                }
                let mut idx = row.idx;
                idx[k] += 1;
                if idx[k] <= last[k] {
                    row.set(idx);
                    break;
                }
                idx[k] = first[k];
                row.set(idx);
                k += 1;
            }
        }
    }
}

/// Constants of an interior particle of a perfect lattice, computed by summing over the
/// lattice sites around one site.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatticeConstants {
    /// Particle number density n0 = sum_j w(r_ij).
    pub n0: f64,
    /// Neighbour count N0 within r_e.
    pub count0: usize,
    /// Laplacian constant lambda = sum r^2 w / sum w [m^2].
    pub lambda: f64,
}

impl Lattice {
    /// Distances from an interior site of the lattice (the one nearest the centre of a box
    /// a few supports wide) to its neighbours within r_e.
    fn interior_distances<const D: usize>(self, dp: f64, re: f64) -> Vec<f64> {
        let m = (re / dp).ceil() + 3.0;
        let origin = vec![0.0; D];
        let lo = vec![-m * dp; D];
        let hi = vec![m * dp; D];
        let sites = self.sites_in_box::<D>(dp, &origin, &lo, &hi);
        let centre = sites
            .iter()
            .min_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared()))
            .copied()
            .unwrap_or_else(Vector::<D>::zeros);
        sites
            .iter()
            .map(|s| (s - centre).norm())
            .filter(|&r| r > 1e-12 * dp && r < re)
            .collect()
    }

    /// sum_j f(r_ij) over the neighbours within r_e of an interior site.
    pub fn interior_sum<const D: usize>(self, dp: f64, re: f64, f: impl Fn(f64) -> f64) -> f64 {
        self.interior_distances::<D>(dp, re)
            .into_iter()
            .map(f)
            .sum()
    }
}

impl LatticeConstants {
    pub fn compute<const D: usize>(lattice: Lattice, dp: f64, re: f64) -> LatticeConstants {
        let rs = lattice.interior_distances::<D>(dp, re);
        let n0: f64 = rs.iter().map(|&r| weight(r, re)).sum();
        let r2w: f64 = rs.iter().map(|&r| r * r * weight(r, re)).sum();
        LatticeConstants {
            n0,
            count0: rs.len(),
            lambda: r2w / n0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(l: Lattice, n_count: usize, n0: f64, lam: f64) {
        let dp = 0.01;
        let c = match l.dim() {
            2 => LatticeConstants::compute::<2>(l, dp, 2.1 * dp),
            _ => LatticeConstants::compute::<3>(l, dp, 2.1 * dp),
        };
        assert_eq!(c.count0, n_count, "{l:?} N0");
        assert!((c.n0 - n0).abs() < 1e-3, "{l:?} n0 {} vs {n0}", c.n0);
        let lr = c.lambda / (dp * dp);
        assert!((lr - lam).abs() < 1e-3, "{l:?} lambda {lr} vs {lam}");
    }

    /// The table of ../shared/notes/method.md section 1.
    #[test]
    fn lattice_constants_match_table() {
        check(Lattice::Cubic, 32, 14.4186, 1.7017);
        check(Lattice::Hcp, 56, 21.9656, 1.7059);
        check(Lattice::Square, 12, 6.5397, 1.3884);
        check(Lattice::Hex, 18, 8.1746, 1.4219);
    }

    /// MPS gradient of a linear field and Laplacian of a quadratic one at an interior site.
    /// Returns (grad of x_k per axis k, lap of x_k^2 per axis k).
    fn operators<const D: usize>(l: Lattice) -> (Vec<f64>, Vec<f64>) {
        let dp = 0.01;
        let re = 2.1 * dp;
        let c = LatticeConstants::compute::<D>(l, dp, re);
        let sites = l.sites_in_box::<D>(dp, &[0.0; D], &[-8.0 * dp; D], &[8.0 * dp; D]);
        let ci = sites
            .iter()
            .min_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared()))
            .copied()
            .unwrap();
        let mut grad = vec![0.0; D];
        let mut lap = vec![0.0; D];
        for k in 0..D {
            // phi = 3 x_k + 1 (gradient 3); psi = x_k^2 (Laplacian 2).
            let mut g = Vector::<D>::zeros();
            let mut ls = 0.0;
            for s in &sites {
                let rij = s - ci;
                let r = rij.norm();
                if r <= 1e-12 || r >= re {
                    continue;
                }
                let w = weight(r, re);
                let dphi = 3.0 * (s[k] - ci[k]);
                g += rij * (dphi * w / (r * r));
                ls += (s[k] * s[k] - ci[k] * ci[k]) * w;
            }
            grad[k] = g[k] * D as f64 / c.n0;
            lap[k] = ls * 2.0 * D as f64 / (c.lambda * c.n0);
        }
        (grad, lap)
    }

    #[test]
    fn operators_exact_on_isotropic_lattices() {
        type Ops = (Vec<f64>, Vec<f64>);
        let cases: [(Lattice, Ops); 3] = [
            (Lattice::Square, operators::<2>(Lattice::Square)),
            (Lattice::Hex, operators::<2>(Lattice::Hex)),
            (Lattice::Cubic, operators::<3>(Lattice::Cubic)),
        ];
        for (l, (g, lap)) in cases {
            for k in 0..g.len() {
                assert!((g[k] - 3.0).abs() < 1e-9, "{l:?} grad axis {k}: {}", g[k]);
                assert!(
                    (lap[k] - 2.0).abs() < 1e-9,
                    "{l:?} lap axis {k}: {}",
                    lap[k]
                );
            }
        }
    }

    /// HCP's second-moment tensor is slightly anisotropic (method.md section 2): the plain
    /// operators are off by the tabulated amounts, which the gradient-correction matrix removes.
    #[test]
    fn operators_on_hcp_show_known_anisotropy() {
        let (g, lap) = operators::<3>(Lattice::Hcp);
        eprintln!("HCP: grad of 3 x_k = {g:?}, lap of x_k^2 = {lap:?}");
        for k in 0..2 {
            assert!((lap[k] - 1.9865).abs() < 2e-3, "lap axis {k}: {}", lap[k]);
            assert!(
                (g[k] / 3.0 - 0.9978).abs() < 3e-3,
                "grad axis {k}: {}",
                g[k]
            );
        }
        assert!((lap[2] - 2.0270).abs() < 2e-3, "lap z: {}", lap[2]);
        assert!((g[2] / 3.0 - 1.0041).abs() < 1e-3, "grad z: {}", g[2]);
    }

    #[test]
    fn nearest_neighbour_distance_is_spacing() {
        let dp = 0.5;
        for l in [Lattice::Hex, Lattice::Square] {
            let s = l.sites_in_box::<2>(dp, &[0.0, 0.0], &[0.0, 0.0], &[5.0, 5.0]);
            let mut dmin = f64::INFINITY;
            for (i, a) in s.iter().enumerate() {
                for b in &s[i + 1..] {
                    dmin = dmin.min((a - b).norm());
                }
            }
            assert!((dmin - dp).abs() < 1e-12, "{l:?}: {dmin}");
        }
        for l in [Lattice::Hcp, Lattice::Cubic] {
            let s = l.sites_in_box::<3>(dp, &[0.0; 3], &[0.0; 3], &[3.0; 3]);
            let mut dmin = f64::INFINITY;
            for (i, a) in s.iter().enumerate() {
                for b in &s[i + 1..] {
                    dmin = dmin.min((a - b).norm());
                }
            }
            assert!((dmin - dp).abs() < 1e-12, "{l:?}: {dmin}");
        }
    }

    #[test]
    fn site_density_matches_volume_factor() {
        let dp = 0.01;
        let n = 40.0;
        for l in [Lattice::Hcp, Lattice::Cubic] {
            let s = l.sites_in_box::<3>(dp, &[0.0; 3], &[0.0; 3], &[n * dp; 3]);
            let expect = (n * dp).powi(3) / (l.volume_factor() * dp.powi(3));
            let rel = (s.len() as f64 - expect).abs() / expect;
            assert!(rel < 0.05, "{l:?}: {} sites vs {expect}", s.len());
        }
    }
}
