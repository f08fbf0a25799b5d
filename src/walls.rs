//! Wall friction: which walls are free-slip.
//!
//! Wall and dummy particles sit behind the walled faces of the domain (scene.rs). By default
//! a wall is no-slip: the viscous term sees the wall particle's velocity (zero) in every
//! component. On a face listed in `walls.slip` the wall is free-slip: the viscous term keeps
//! only the normal components of the velocity difference (u_j - u_i), so the wall resists
//! motion into it but exerts no tangential friction, the mirror condition du_t/dn = 0 of a
//! symmetry plane (Hysing et al. 2009's side walls). A wall particle behind two faces (an
//! edge or corner of the tank) is no-slip if either face is no-slip.

use crate::config::{Domain, Walls};
use crate::error::CaseError;
use crate::Vector;

/// The free-slip faces of a case, for the viscous term.
#[derive(Debug, Clone)]
pub struct WallFriction<const D: usize> {
    lo: [f64; D],
    hi: [f64; D],
    walled_lo: [bool; D],
    walled_hi: [bool; D],
    slip_lo: [bool; D],
    slip_hi: [bool; D],
    tol: f64,
    any_slip: bool,
}

impl<const D: usize> WallFriction<D> {
    /// The walls of `walls` on the faces of `domain`; `spacing`: d_p.
    pub fn new(walls: &Walls, domain: &Domain, spacing: f64) -> Result<Self, CaseError> {
        let mut w = WallFriction {
            lo: [0.0; D],
            hi: [0.0; D],
            walled_lo: [false; D],
            walled_hi: [false; D],
            slip_lo: [false; D],
            slip_hi: [false; D],
            tol: 1e-9 * spacing,
            any_slip: false,
        };
        for k in 0..D {
            w.lo[k] = domain.lo[k];
            w.hi[k] = domain.hi[k];
        }
        for f in walls.faces(D)? {
            if f.high {
                w.walled_hi[f.axis] = true;
            } else {
                w.walled_lo[f.axis] = true;
            }
        }
        for f in walls.slip_faces(D)? {
            w.any_slip = true;
            if f.high {
                w.slip_hi[f.axis] = true;
            } else {
                w.slip_lo[f.axis] = true;
            }
        }
        Ok(w)
    }

    /// True when no face is free-slip (every wall acts as no-slip).
    pub fn all_no_slip(&self) -> bool {
        !self.any_slip
    }

    /// The velocity difference u_wall - u_i that the viscous term of fluid particle i sees
    /// from the wall or dummy particle at `x` with velocity `u_wall`.
    #[inline(always)]
    pub fn difference(&self, x: &Vector<D>, u_wall: Vector<D>, ui: Vector<D>) -> Vector<D> {
        let d = u_wall - ui;
        if !self.any_slip {
            return d;
        }
        // Axes on which x lies behind a walled face, and whether all of those are free-slip.
        let mut normal = [false; D];
        let mut behind_any = false;
        for k in 0..D {
            let behind_lo = self.walled_lo[k] && x[k] <= self.lo[k] + self.tol;
            let behind_hi = self.walled_hi[k] && x[k] >= self.hi[k] - self.tol;
            if (behind_lo && !self.slip_lo[k]) || (behind_hi && !self.slip_hi[k]) {
                return d;
            }
            if behind_lo || behind_hi {
                normal[k] = true;
                behind_any = true;
            }
        }
        if !behind_any {
            return d;
        }
        let mut out = Vector::<D>::zeros();
        for k in 0..D {
            if normal[k] {
                out[k] = d[k];
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Case;

    fn friction(slip: &str) -> WallFriction<2> {
        let c = Case::from_str_with(&text(slip), &[]).unwrap();
        WallFriction::<2>::new(&c.walls, &c.domain, c.particles.spacing).unwrap()
    }

    fn text(slip: &str) -> String {
        format!(
            r#"
version = 1
name = "t"
dim = 2
[domain]
lo = [0.0, 0.0]
hi = [1.0, 1.0]
[particles]
spacing = 0.1
[[fluid]]
name = "water"
density = 1000.0
viscosity = 1.0e-6
[[region]]
fluid = "water"
shape = "box"
lo = [0.0, 0.0]
hi = [1.0, 0.5]
[walls]
faces = ["-x", "+x", "-y"]
slip = [{slip}]
[time]
end = 0.1
dt_max = 1.0e-3
"#
        )
    }

    #[test]
    fn slip_faces_keep_only_the_normal_difference() {
        let w = friction(r#""-x", "+x""#);
        let ui = Vector::<2>::new(0.3, -0.2);
        let zero = Vector::<2>::zeros();
        // Behind the free-slip -x face: only the x component.
        let d = w.difference(&Vector::<2>::new(-0.05, 0.4), zero, ui);
        assert_eq!(d, Vector::<2>::new(-0.3, 0.0));
        // Behind the no-slip floor: both.
        let d = w.difference(&Vector::<2>::new(0.4, -0.05), zero, ui);
        assert_eq!(d, Vector::<2>::new(-0.3, 0.2));
        // The corner behind -x and -y: no-slip wins.
        let d = w.difference(&Vector::<2>::new(-0.05, -0.05), zero, ui);
        assert_eq!(d, Vector::<2>::new(-0.3, 0.2));
        let none = friction("");
        assert!(none.all_no_slip());
        let d = none.difference(&Vector::<2>::new(-0.05, 0.4), zero, ui);
        assert_eq!(d, Vector::<2>::new(-0.3, 0.2));
    }

    #[test]
    fn a_slip_face_without_a_wall_is_an_error() {
        let err = Case::from_str_with(&text(r#""+y""#), &[])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("walls.slip") && err.contains("\"+y\" has no wall"),
            "{err}"
        );
    }
}
