//! Film drainage (`[[film]]`): a thin film of one liquid between a gas body and another
//! liquid (the water a bubble carries up into the oil, seed Fig. 9) drains at the lubrication
//! rate, and ruptures when it has thinned to a critical thickness, not when the particles
//! lose their last layer.
//!
//! Particles cannot resolve a film thinner than d_p: one layer of the film's liquid stands
//! for any thickness h below it. The film's thickness is carried as a number, from d_p when
//! the film forms (the first particle of the film's liquid with gas and the outside liquid
//! within r_e on opposite sides), by Reynolds' drainage between immobile surfaces under the
//! bubble's capillary pressure dp = (D - 1) sigma / R, over a film of radius R_f = R (R the
//! gas body's equivalent radius):
//!
//!   dh/dt = -c_h dp h^3 / (mu R_f^2),  so  1/h^2 = 1/h0^2 + (t - t_f) / tau,
//!   tau = 1 / (2 c_h dp / (mu R_f^2)),  c_h = 2/3 (a disc, 3D), 1/4 (a slot, 2D),
//!
//! mu the film liquid's dynamic viscosity. While h is above `critical_thickness`, each film
//! particle's velocity along the film, relative to the gas body's mean velocity, is held to
//! the drainage speed at the film's rim, u_d = c_u dp h^2 / (mu R_f) (c_u = 1/3 in 3D, 1/4 in
//! 2D): the film's liquid moves with the bubble instead of sliding off it, and its normal
//! motion is the pressure solve's. Once h reaches the critical thickness the film is
//! ruptured and no longer held. The hold takes the film particles' momentum along the film
//! and gives it to no one (the lubrication stress on the bubble is not resolved).

use crate::neighbor::NeighborList;
use crate::particles::Kind;
use crate::Vector;

/// One film and its state.
#[derive(Debug, Clone)]
pub struct Film {
    /// "water between bubble and oil", for messages.
    pub name: String,
    /// The film's liquid, the gas inside it and the liquid outside it (fluid indices).
    pub fluid: i32,
    pub gas: i32,
    pub outside: i32,
    /// [m]
    pub critical: f64,
    /// The thickness when the film forms: the spacing [m].
    pub h0: f64,
    /// The gas body's equivalent radius R = R_f [m] and capillary pressure dp [Pa].
    pub radius: f64,
    pub pressure: f64,
    /// tau [s m^2]: 1/h^2 = 1/h0^2 + (t - t_f) / tau.
    pub tau: f64,
    /// u_d / h^2 [1/(m s)].
    pub speed: f64,
    /// When the film formed [s].
    pub formed: Option<f64>,
    /// Film particles at the last step (all ranks).
    pub held: u64,
}

impl Film {
    /// The film of `fluid` (dynamic viscosity `mu`, tension `sigma` against the gas) around a
    /// gas body of `gas_volume` [m^D], in D dimensions at spacing `dp`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: String,
        [fluid, gas, outside]: [i32; 3],
        critical: f64,
        dp: f64,
        dim: usize,
        mu: f64,
        sigma: f64,
        gas_volume: f64,
    ) -> Film {
        let radius = if dim == 3 {
            (3.0 * gas_volume / (4.0 * std::f64::consts::PI)).cbrt()
        } else {
            (gas_volume / std::f64::consts::PI).sqrt()
        };
        let pressure = (dim as f64 - 1.0) * sigma / radius;
        let (c_h, c_u) = if dim == 3 {
            (2.0 / 3.0, 1.0 / 3.0)
        } else {
            (0.25, 0.25)
        };
        let a = pressure / (mu * radius * radius);
        Film {
            name,
            fluid,
            gas,
            outside,
            critical,
            h0: dp,
            radius,
            pressure,
            tau: 1.0 / (2.0 * c_h * a),
            speed: c_u * pressure / (mu * radius),
            formed: None,
            held: 0,
        }
    }

    /// The time from the film's forming to its rupture [s].
    pub fn lifetime(&self) -> f64 {
        self.tau * (1.0 / (self.critical * self.critical) - 1.0 / (self.h0 * self.h0))
    }

    /// The film's thickness at time t [m] (None before it forms).
    pub fn thickness(&self, t: f64) -> Option<f64> {
        self.formed.map(|tf| {
            let inv2 = 1.0 / (self.h0 * self.h0) + (t - tf).max(0.0) / self.tau;
            1.0 / inv2.sqrt()
        })
    }

    /// The film has thinned to its critical thickness by time t.
    pub fn ruptured(&self, t: f64) -> bool {
        self.thickness(t).is_some_and(|h| h <= self.critical)
    }

    /// The drainage speed u_d at time t [m/s]; before the film forms, that of a film of
    /// thickness h0.
    pub fn drainage_speed(&self, t: f64) -> f64 {
        let h = self.thickness(t).unwrap_or(self.h0);
        self.speed * h * h
    }

    /// Particle i's film normal (from the gas to the outside liquid) if it is in the film:
    /// of the film's liquid, with gas and outside liquid within `re` on opposite sides (the
    /// w-weighted mean offsets of the two point away from each other).
    pub fn normal<const D: usize>(
        &self,
        i: usize,
        pos: &[Vector<D>],
        kind: &[Kind],
        fluid: &[i32],
        list: &NeighborList,
        re: f64,
    ) -> Option<Vector<D>> {
        if kind[i] != Kind::Fluid || fluid[i] != self.fluid {
            return None;
        }
        let (mut cg, mut co) = (Vector::<D>::zeros(), Vector::<D>::zeros());
        let (mut wg, mut wo) = (0.0, 0.0);
        for &j in list.of(i) {
            let j = j as usize;
            if kind[j] != Kind::Fluid || (fluid[j] != self.gas && fluid[j] != self.outside) {
                continue;
            }
            let d = pos[j] - pos[i];
            let r = d.norm();
            if r >= re || r == 0.0 {
                continue;
            }
            let w = re / r - 1.0;
            if fluid[j] == self.gas {
                cg += d * w;
                wg += w;
            } else {
                co += d * w;
                wo += w;
            }
        }
        if wg == 0.0 || wo == 0.0 || cg.dot(&co) >= 0.0 {
            return None;
        }
        let n = co / wo - cg / wg;
        let len = n.norm();
        (len > 0.0).then(|| n / len)
    }

    /// The velocity change that holds velocity `u` of a film particle with normal `n`
    /// along the film, relative to the gas body's `body`, to the speed `ud`.
    pub fn hold<const D: usize>(u: Vector<D>, n: Vector<D>, body: Vector<D>, ud: f64) -> Vector<D> {
        let rel = u - body;
        let along = rel - n * rel.dot(&n);
        let s = along.norm();
        if s <= ud {
            return Vector::<D>::zeros();
        }
        along * (ud / s - 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The seed's water film around its bubble (R = 12.04 mm, sigma 0.072 N/m, water's
    /// mu 8.9e-4 Pa s) at d_p = 2 mm.
    fn seed(critical: f64) -> Film {
        let v = 4.0 / 3.0 * std::f64::consts::PI * 0.01204f64.powi(3);
        Film::new(
            "w".into(),
            [0, 2, 1],
            critical,
            0.002,
            3,
            997.0 * 8.93e-7,
            0.072,
            v,
        )
    }

    #[test]
    fn a_film_thins_by_reynolds_law_and_ruptures_at_its_critical_thickness() {
        let mut f = seed(1e-4);
        assert!((f.radius - 0.01204).abs() < 1e-12);
        assert!((f.pressure - 2.0 * 0.072 / 0.01204).abs() < 1e-9);
        assert_eq!(f.thickness(1.0), None);
        assert!(!f.ruptured(1.0));
        // tau = 3 mu R^2 / (4 dp): from 2 mm to 0.1 mm in 0.80 s.
        let tau = 3.0 * 997.0 * 8.93e-7 * 0.01204f64.powi(2) / (4.0 * f.pressure);
        assert!((f.tau / tau - 1.0).abs() < 1e-12);
        assert!((f.lifetime() - 0.80).abs() < 0.01, "{}", f.lifetime());
        f.formed = Some(0.2);
        assert_eq!(f.thickness(0.2), Some(0.002));
        let t = 0.2 + f.lifetime();
        assert!((f.thickness(t).unwrap_or(0.0) - 1e-4).abs() < 1e-12);
        assert!(!f.ruptured(t - 1e-3) && f.ruptured(t + 1e-3));
        // Reynolds: dh/dt = -(2/3) dp h^3 / (mu R^2), checked by a difference quotient.
        let (h, dt) = (f.thickness(0.3).unwrap_or(0.0), 1e-6);
        let dhdt = (f.thickness(0.3 + dt).unwrap_or(0.0) - h) / dt;
        let want = -2.0 / 3.0 * f.pressure * h.powi(3) / (997.0 * 8.93e-7 * 0.01204f64.powi(2));
        assert!((dhdt / want - 1.0).abs() < 1e-4, "{dhdt} {want}");
    }

    #[test]
    fn the_hold_keeps_the_normal_motion_and_limits_the_slip_along_the_film() {
        let n = Vector::<2>::new(0.0, 1.0);
        let body = Vector::<2>::new(0.0, 0.3);
        let u = Vector::<2>::new(0.5, 0.1);
        let du = Film::hold(u, n, body, 0.1);
        let v = u + du;
        assert!((v.y - 0.1).abs() < 1e-15, "normal motion untouched");
        assert!((v.x - 0.1).abs() < 1e-15, "slip cut to u_d");
        assert_eq!(Film::hold(u, n, body, 1.0), Vector::<2>::zeros());
    }

    #[test]
    fn only_a_particle_between_the_gas_and_the_outside_liquid_is_in_the_film() {
        let f = seed(1e-4);
        // Particle 0 (film liquid) at the origin; gas below, oil above, or oil beside gas.
        let case = |oil: Vector<2>| {
            let pos = vec![Vector::<2>::zeros(), Vector::<2>::new(0.0, -1.0), oil];
            let kind = vec![Kind::Fluid; 3];
            let fluid = vec![0, 2, 1];
            let list = NeighborList::from_rows(&[vec![1, 2], vec![0], vec![0]], 2.1);
            f.normal(0, &pos, &kind, &fluid, &list, 2.1)
        };
        let n = case(Vector::<2>::new(0.0, 1.0)).expect("sandwiched");
        assert!((n - Vector::<2>::new(0.0, 1.0)).norm() < 1e-12);
        assert!(case(Vector::<2>::new(1.0, -0.5)).is_none(), "same side");
    }
}
