//! Pressure-gradient schemes of the correction step.
//!
//! Both use the pairwise coefficient beta_ij = 2 / (rho_i + rho_j) of the Poisson equation:
//! a_i = -(d / n0) sum_j beta_ij (p_j - phat_i) r_ij w_ij / |r_ij|^2, with
//! - `Pmin`: phat_i = min(p_i, p_j over neighbours) (Koshizuka & Oka 1996): always repulsive,
//!   stabilising, not exact for a linear field;
//! - `Consistent`: phat_i = p_i: zero for a constant pressure, exact for a linear one on a
//!   symmetric lattice.
//!
//! With `pressure.gradient_correction`, the part linear in p, sum beta_ij (p_j - p_i) ...,
//! is multiplied by the correction matrix of Khayyer & Gotoh (2011) instead of d I on
//! particles away from the free surface and, with `pressure.surface_correction`, on the
//! free-surface particles themselves (see `PressureGradient::velocity_change`).

use super::ppe::{PerPhase, NO_CLASS};
use crate::forces::ParticleView;
use crate::particles::Kind;
use crate::Vector;

type Matrix<const D: usize> = nalgebra::SMatrix<f64, D, D>;

pub use crate::config::GradientScheme;

/// The pressure-gradient model of one step.
#[derive(Debug, Clone, Copy)]
pub struct PressureGradient {
    pub scheme: GradientScheme,
    /// Gradient-correction matrix on the part linear in p.
    pub correction: bool,
    /// The correction also on free-surface particles (not on their neighbours).
    pub surface_correction: bool,
    /// Leave the wall particles judged free-surface out of a fluid particle's gradient
    /// (`walls.surface = "fluid_side"`).
    pub skip_surface_walls: bool,
    /// A wall takes the fluid particle's density in beta (`walls.pair_density = "fluid"`);
    /// if not, its own.
    pub wall_fluid_density: bool,
    pub n0: f64,
    pub re: f64,
}

impl PressureGradient {
    /// Velocity change -dt grad(p)_i / rho_i of particle i, with beta_ij = 2 / (rho_i + rho_j):
    /// -(dt/n0) [C_i sum_j beta_ij (p_j - p_i) r_ij w_ij / r^2
    ///          + d (p_i - phat_i) / rho_i sum_j r_ij w_ij / r^2].
    /// phat_i is found in the same pass over the neighbours: the minimum pressure over i and
    /// its neighbours of its own phase (walls and dummies included) (`Pmin`), or p_i. Other
    /// fluids are left out: across a gas/liquid interface the minimum would come from the
    /// other phase and push the light one with a force of order rho_liquid g d_p / rho_gas.
    /// The stabilising part takes 1 / rho_i, not beta_ij: with beta_ij it would carry a
    /// spurious force (p_i - phat_i) grad(beta), about 1000x larger on gas next to liquid.
    /// C_i is the correction matrix of Khayyer & Gotoh (2011), [(1/n0) sum w r r^T / r^2]^-1,
    /// where `correction` is on, no neighbour is on the free surface and its diagonal lies in
    /// (0, 2d); d I elsewhere (the plain MPS gradient). With `surface_correction`, a
    /// free-surface particle itself takes C_i too where its diagonal lies in (0, 3d): its
    /// neighbourhood is one-sided, so the plain operator gives it about half the gradient
    /// of the pressure below it (the inverse moment of a half neighbourhood is 2d along the
    /// normal, which the bound admits; a sparser one, such as a splash's, keeps d I). The
    /// particles next to the surface keep d I: correcting them too made the top rows of a
    /// tank at rest churn (docs/validation/hydrostatic.md). The stabilising p_i - phat_i part always
    /// keeps d I. With `skip_surface_walls` the wall particles judged free-surface are
    /// left out of the sums and of the correction matrix: they stand in the void above the
    /// liquid or level with its surface, and their p = 0 is no pressure of the liquid. Their
    /// dummies stay (leaving them out too, an experiment in code not kept, made the walled 3D
    /// tank's top layer churn at 0.10-0.20 m/s, against 0.05-0.12 with them:
    /// docs/validation/hydrostatic.md). With per-phase walls (`per_phase`) a wall neighbour contributes
    /// its pressure of i's density class, and a dummy that of its wall partner extrapolated
    /// with that class's density, both with beta = 1 / rho_class, in the sum and in phat.
    #[inline(always)]
    pub fn velocity_change<const D: usize>(
        &self,
        dt: f64,
        i: usize,
        v: &ParticleView<'_, D>,
        pres: &[f64],
        surface: &[bool],
        per_phase: Option<&PerPhase>,
    ) -> Vector<D> {
        let (pos, rho, kind, fluid, list) = (v.pos, v.rho, v.kind, v.fluid, v.list);
        let re = self.re;
        let re2 = re * re;
        let d_f = D as f64;
        let pmin = self.scheme == GradientScheme::Pmin;
        let (pi, fi) = (pos[i], fluid[i]);
        // The pressure of neighbour j as particle i sees it: with per-phase walls, a wall's
        // (or its dummy's, extrapolated hydrostatically with i's class density) of i's class.
        let ci = per_phase.map_or(NO_CLASS, |pp| pp.class[i]);
        let seen = |j: usize| -> f64 {
            match (per_phase, kind[j]) {
                (Some(pp), Kind::Wall | Kind::Dummy) => pp.seen(j, ci),
                _ => pres[j],
            }
        };
        let rho_ci = per_phase.map_or(rho[i], |pp| pp.rho_class[ci as usize]);
        let mut phat = pres[i];
        let mut a = Vector::<D>::zeros();
        let mut a_stab = Vector::<D>::zeros();
        let mut m = Matrix::<D>::zeros();
        let mut near_surface = surface[i];
        // 1 / rho_i, written as beta_ii so that one fluid gives the single-phase operator
        // bit for bit.
        let beta_ii = 2.0 / (rho[i] + rho[i]);
        for &j in list.of(i) {
            let j = j as usize;
            let rij = pos[j] - pi;
            let r2 = rij.norm_squared();
            let pj = seen(j);
            if pmin && pj < phat && (fluid[j] == fi || fluid[j] < 0) && r2 < re2 {
                phat = pj;
            }
            let r = r2.sqrt();
            if r >= re || (self.skip_surface_walls && kind[j] == Kind::Wall && surface[j]) {
                continue;
            }
            let w = re / r - 1.0;
            let beta = if per_phase.is_some() && kind[j] != Kind::Fluid {
                2.0 / (rho_ci + rho_ci)
            } else {
                super::beta(
                    rho[i],
                    rho[j],
                    false,
                    self.wall_fluid_density && kind[j] == Kind::Wall,
                )
            };
            let f = beta * w / r2;
            a += rij * (f * (pj - pres[i]));
            a_stab += rij * (beta_ii * w / r2);
            if self.correction {
                m += rij * rij.transpose() * (w / r2);
                near_surface |= surface[j];
            }
        }
        let on_surface = self.surface_correction && surface[i];
        let bound = if on_surface { 3.0 * d_f } else { 2.0 * d_f };
        let c = if self.correction && (!near_surface || on_surface) {
            (m / self.n0)
                .try_inverse()
                .filter(|c| (0..D).all(|k| c[(k, k)] > 0.0 && c[(k, k)] < bound))
                .unwrap_or_else(|| Matrix::<D>::identity() * d_f)
        } else {
            Matrix::<D>::identity() * d_f
        };
        (c * a + a_stab * ((pres[i] - phat) * d_f)) * (-dt / self.n0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::{Lattice, LatticeConstants};
    use crate::neighbor::NeighborList;
    use crate::neighbor::{build_list, CellGrid};

    /// Vertical velocity change, over g dt, of the particle at the top centre of a half-space
    /// of hex lattice under the hydrostatic pressure rho g (y_top - y), as a Dirichlet (p = 0)
    /// free-surface particle: 1 is the exact gradient.
    fn top_row_support(surface_correction: bool) -> f64 {
        let (dp, re, rho, g, dt) = (0.01, 0.021, 1000.0, 9.81, 1e-3);
        let pos = Lattice::Hex.sites_in_box::<2>(
            dp,
            &[0.0; 2],
            &[-8.0 * dp, -8.0 * dp],
            &[8.0 * dp, 0.0],
        );
        let top = pos.iter().map(|x| x.y).fold(f64::NEG_INFINITY, f64::max);
        let i = (0..pos.len())
            .filter(|&k| pos[k].y > top - 1e-9)
            .min_by(|&a, &b| pos[a].x.abs().total_cmp(&pos[b].x.abs()))
            .unwrap_or(0);
        let n = pos.len();
        let pres: Vec<f64> = pos.iter().map(|x| rho * g * (top - x.y)).collect();
        let ids: Vec<u64> = (0..n as u64).collect();
        let grid = CellGrid::build(&pos, &ids, re);
        let mut list = NeighborList::default();
        build_list(&pos, n, re, &grid, &mut list, |_| true);
        let surface: Vec<bool> = pos.iter().map(|x| x.y > top - 1e-9).collect();
        let grad = PressureGradient {
            scheme: GradientScheme::Pmin,
            correction: true,
            surface_correction,
            skip_surface_walls: false,
            wall_fluid_density: true,
            n0: LatticeConstants::compute::<2>(Lattice::Hex, dp, re).n0,
            re,
        };
        let (rhos, kind, fluid) = (vec![rho; n], vec![Kind::Fluid; n], vec![0; n]);
        let view = ParticleView {
            pos: &pos,
            vel: &[],
            kind: &kind,
            fluid: &fluid,
            rho: &rhos,
            mu: &[],
            fluid_density: &[],
            list: &list,
            n_owned: n,
        };
        let dv = grad.velocity_change(dt, i, &view, &pres, &surface, None);
        assert!(
            dv.x.abs() < 1e-9 * g * dt,
            "no sideways push at the centre: {}",
            dv.x
        );
        dv.y / (g * dt)
    }

    #[test]
    fn the_surface_correction_gives_a_free_surface_particle_the_full_hydrostatic_support() {
        let plain = top_row_support(false);
        let corrected = top_row_support(true);
        eprintln!("top-row support over rho g: plain {plain:.4}, corrected {corrected:.6}");
        assert!(
            (corrected - 1.0).abs() < 1e-9,
            "corrected support {corrected}"
        );
        // The plain operator sees the lower half of the neighbourhood only.
        assert!(plain > 0.35 && plain < 0.65, "plain support {plain}");
    }
}
