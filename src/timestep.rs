//! Adaptive time step: the smallest of the CFL, explicit-viscosity and body-force limits,
//! capped by dt_max.

#[derive(Debug, Clone, Copy)]
pub struct DtLimits {
    /// cfl d_p / u_max (infinite at rest).
    pub cfl: f64,
    /// viscous d_p^2 / nu_max.
    pub viscous: f64,
    /// body_force sqrt(d_p / |g|).
    pub body_force: f64,
    pub dt_max: f64,
}

impl DtLimits {
    pub fn new(case: &crate::config::Case, u_max: f64, nu_max: f64, g_norm: f64) -> DtLimits {
        let dp = case.particles.spacing;
        let t = &case.time;
        let inf = f64::INFINITY;
        DtLimits {
            cfl: if u_max > 0.0 { t.cfl * dp / u_max } else { inf },
            viscous: if nu_max > 0.0 {
                t.viscous * dp * dp / nu_max
            } else {
                inf
            },
            body_force: if g_norm > 0.0 {
                t.body_force * (dp / g_norm).sqrt()
            } else {
                inf
            },
            dt_max: t.dt_max,
        }
    }

    pub fn dt(&self) -> f64 {
        self.cfl
            .min(self.viscous)
            .min(self.body_force)
            .min(self.dt_max)
    }

    /// Which limit sets dt.
    pub fn binding(&self) -> &'static str {
        let dt = self.dt();
        if dt == self.dt_max {
            "dt_max"
        } else if dt == self.cfl {
            "CFL"
        } else if dt == self.viscous {
            "viscous"
        } else {
            "body force"
        }
    }
}
