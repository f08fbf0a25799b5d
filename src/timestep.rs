//! Adaptive time step: the smallest of the CFL, explicit-viscosity, body-force and
//! capillary limits, capped by dt_max.

use crate::config::{Case, Fluid, TensionModel, TimeCfg};
use crate::viscosity::ViscosityMean;

#[derive(Debug, Clone, Copy)]
pub struct DtLimits {
    /// cfl d_p / u_max (infinite at rest).
    pub cfl: f64,
    /// viscous d_p^2 / nu_max.
    pub viscous: f64,
    /// body_force sqrt(d_p / |g|).
    pub body_force: f64,
    /// capillary sqrt(rho_light d_p^3 / (2 pi sigma)), the smallest over the fluid pairs
    /// with a tension; infinite without surface tension.
    pub capillary: f64,
    /// acceleration sqrt(d_p / a_max), a_max the largest velocity change per unit time that
    /// the last pressure correction gave a fluid particle (`time.acceleration`; infinite
    /// when unset or at rest).
    pub acceleration: f64,
    pub dt_max: f64,
    /// Whether a gas particle is the fastest (the CFL limit's) and the one with the largest
    /// acceleration (the acceleration limit's), for `binding`.
    pub gas_fastest: bool,
    pub gas_accelerated: bool,
}

/// The capillary time-step limit of a case (before the `time.capillary` factor): the
/// smallest sqrt(rho d_p^3 / (2 pi sigma)) over the pairs of fluids with a tension, and over
/// the liquids with a tension against void. Brackbill et al. (1992) take rho as the mean
/// density of the pair; with the gas as particles the light phase's density is the one that
/// holds: on cases/bubble_2d.toml (air/water, d_p = 1 mm) the mean gives 1.05e-3 s, and the
/// run blows up at dt = 2e-4 s but not at 1e-4 s; the light density gives 5.1e-5 s (x 1.5,
/// the default factor: 7.7e-5 s).
pub fn capillary_time(case: &Case) -> f64 {
    if case.surface_tension.model == TensionModel::None {
        return f64::INFINITY;
    }
    let dp = case.particles.spacing;
    let f = &case.fluids;
    let limit = |rho: f64, sigma: f64| {
        if sigma > 0.0 {
            (rho * dp.powi(3) / (2.0 * std::f64::consts::PI * sigma)).sqrt()
        } else {
            f64::INFINITY
        }
    };
    let mut t = f64::INFINITY;
    for a in (0..f.len()).filter(|&a| !f[a].is_void()) {
        t = t.min(limit(f[a].density, f[a].surface_tension));
        for b in (a + 1..f.len()).filter(|&b| !f[b].is_void()) {
            let rho = f[a].density.min(f[b].density);
            t = t.min(limit(rho, case.pair_tension(a, b)));
        }
    }
    t
}

/// The kinematic viscosity of the viscous time-step limit: the largest over the fluids of
/// their own nu, and of what a particle of fluid a meets with half of its neighbourhood in
/// fluid b (a particle at a flat interface has less than half), (nu_a + mu_ab / rho_a) / 2
/// with mu_ab the pair's mean of the dynamic viscosities (`physics.viscosity_mean`). Under the
/// arithmetic mean the light fluid's particles at an interface feel most of the heavy one's
/// dynamic viscosity over their own density: in the Hysing bubble (mu 10 / 1, rho 1000 /
/// 100) mu_ab / rho_bubble = 0.055 m^2/s against its nu = 0.01. Under the harmonic mean
/// mu_ab < 2 min(mu_a, mu_b), so the figure is below 1.5 nu_a.
pub fn viscous_nu(fluids: &[Fluid], mean: ViscosityMean) -> f64 {
    let f: Vec<_> = fluids.iter().filter(|f| !f.is_void()).collect();
    let mut nu = 0.0f64;
    for a in &f {
        nu = nu.max(a.viscosity);
        let mu_a = a.density * a.viscosity;
        for b in &f {
            let mu_ab = mean.of(mu_a, b.density * b.viscosity);
            nu = nu.max(0.5 * (a.viscosity + mu_ab / a.density));
        }
    }
    nu
}

impl DtLimits {
    /// The limits of `[time]` at spacing `dp`, with the case's `capillary_time`, the fastest
    /// particle's speed `u_max`, the viscous limit's `nu_max` (`viscous_nu`) and |g|.
    pub fn new(
        t: &TimeCfg,
        dp: f64,
        capillary_time: f64,
        u_max: f64,
        nu_max: f64,
        g_norm: f64,
    ) -> DtLimits {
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
            capillary: t.capillary * capillary_time,
            acceleration: inf,
            dt_max: t.dt_max(),
            gas_fastest: false,
            gas_accelerated: false,
        }
    }

    /// With the acceleration limit of `[time]`, where it is set, for the largest pressure
    /// acceleration `a_max` of the last step at spacing `dp`.
    pub fn with_acceleration(mut self, t: &TimeCfg, dp: f64, a_max: f64) -> DtLimits {
        if let Some(c) = t.acceleration {
            if a_max > 0.0 {
                self.acceleration = c * (dp / a_max).sqrt();
            }
        }
        self
    }

    pub fn dt(&self) -> f64 {
        self.cfl
            .min(self.viscous)
            .min(self.body_force)
            .min(self.capillary)
            .min(self.acceleration)
            .min(self.dt_max)
    }

    /// Which limit sets dt; the CFL and acceleration limits say where a gas particle sets
    /// them (\"CFL, gas\").
    pub fn binding(&self) -> &'static str {
        let dt = self.dt();
        if dt == self.dt_max {
            "dt_max"
        } else if dt == self.cfl {
            if self.gas_fastest {
                "CFL, gas"
            } else {
                "CFL"
            }
        } else if dt == self.viscous {
            "viscous"
        } else if dt == self.capillary {
            "capillary"
        } else if dt == self.acceleration {
            if self.gas_accelerated {
                "acceleration, gas"
            } else {
                "acceleration"
            }
        } else {
            "body force"
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_binding_limit_says_whether_the_gas_sets_it() {
        let t: TimeCfg = toml::from_str("end = 1.0\nacceleration = 0.15").expect("[time]");
        // d_p = 1 mm, 2 m/s: CFL 0.2 x 1e-3 / 2 = 1e-4 s, below the others.
        let mut l = DtLimits::new(&t, 1e-3, 1.0, 2.0, 1e-6, 9.81);
        assert_eq!(l.binding(), "CFL");
        l.gas_fastest = true;
        assert_eq!(l.binding(), "CFL, gas");
        // 1e5 m/s^2: 0.15 sqrt(1e-3 / 1e5) = 1.5e-5 s.
        let mut a = l.with_acceleration(&t, 1e-3, 1e5);
        assert!((a.dt() - 1.5e-5).abs() < 1e-18, "{}", a.dt());
        assert_eq!(a.binding(), "acceleration");
        a.gas_accelerated = true;
        assert_eq!(a.binding(), "acceleration, gas");
    }

    #[test]
    fn the_viscous_limit_takes_the_pair_viscosity_of_half_a_neighbourhood() {
        let case = Case::from_str_with(include_str!("../cases/hysing_2d.toml"), &[])
            .expect("the Hysing case parses");
        // mu 10 / 1, rho 1000 / 100, nu 0.01 for both: the bubble's particles set the figure.
        let a = viscous_nu(&case.fluids, ViscosityMean::Arithmetic);
        assert!((a - 0.5 * (0.01 + 5.5 / 100.0)).abs() < 1e-15, "{a}");
        let h = viscous_nu(&case.fluids, ViscosityMean::Harmonic);
        assert!(
            (h - 0.5 * (0.01 + 20.0 / 11.0 / 100.0)).abs() < 1e-15,
            "{h}"
        );
        assert!(h < 1.5 * 0.01);
        // One fluid: its own nu, under either mean.
        let one = Case::from_str_with(include_str!("../cases/dam_break_2d.toml"), &[])
            .expect("the dam break parses");
        for mean in [ViscosityMean::Harmonic, ViscosityMean::Arithmetic] {
            assert_eq!(viscous_nu(&one.fluids, mean), one.fluids[0].viscosity);
        }
    }
}
