//! The rows of stats.csv: global counts, the bodies of gas, the interface areas (seed eq. 16).

use super::Simulation;

use rayon::prelude::*;

use crate::comm::{Comm, Reduce};
use crate::config::axis_names;
use crate::error::SimError;
use crate::multiphase::interface_counts;
use crate::particles::Kind;

impl<const D: usize> Simulation<D> {
    /// Column names of stats.csv.
    pub fn stats_header(&self) -> Vec<String> {
        let mut h: Vec<String> = [
            "step",
            "time",
            "dt",
            "cg_iterations",
            "cg_residual",
            "max_speed",
            "kinetic_energy",
            "particles",
            "surface_particles",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        for a in axis_names(D) {
            h.push(format!("fluid_min_{a}"));
        }
        for a in axis_names(D) {
            h.push(format!("fluid_max_{a}"));
        }
        let ph = &self.state.phases;
        if ph.with_particles() > 1 {
            for (a, b) in ph.pairs() {
                let (a, b) = (&ph.names[a], &ph.names[b]);
                h.push(format!("interface_{a}_{b}"));
                h.push(format!("area_ratio_{a}_{b}"));
            }
            for g in (0..ph.len()).filter(|&g| ph.gas[g]) {
                let g = &ph.names[g];
                for a in axis_names(D) {
                    h.push(format!("{g}_centroid_{a}"));
                }
                h.push(format!("{g}_top"));
                h.push(format!("{g}_width"));
                h.push(format!("{g}_height"));
                h.push(format!("{g}_rise_velocity"));
            }
            for l in (0..ph.len()).filter(|&l| !ph.gas[l] && !ph.void[l]) {
                h.push(format!("max_height_{}", ph.names[l]));
            }
            for f in &self.models.films {
                let [a, g, o] = [f.fluid, f.gas, f.outside].map(|k| &ph.names[k as usize]);
                h.push(format!("film_{a}_{g}_{o}_particles"));
                h.push(format!("film_{a}_{g}_{o}_thickness"));
            }
        }
        h
    }

    /// The multiphase columns of stats.csv (see `stats_header`). Collective (three
    /// reductions) when the case has several fluids.
    pub(super) fn phase_stats(&self, comm: &Comm, row: &mut Vec<String>) {
        let ph = &self.state.phases;
        let nf = ph.len();
        if ph.with_particles() < 2 {
            return;
        }
        let area = self.interface_totals(comm);
        for (k, &n) in area.iter().enumerate() {
            row.push(n.to_string());
            let a0 = self.diag.area0.get(k).copied().unwrap_or(0);
            row.push(if a0 > 0 {
                format!("{:.6e}", n as f64 / a0 as f64)
            } else {
                "nan".to_string()
            });
        }
        // Per fluid: sums (count, position D, vertical velocity) and maxima (max z, -min z,
        // max x, -min x).
        let p = &self.state.p;
        let (ns, nm) = (D + 2, 4);
        let mut sums = vec![0.0; nf * ns];
        let mut maxs = vec![f64::NEG_INFINITY; nf * nm];
        for i in (0..p.n_owned).filter(|&i| p.kind[i] == Kind::Fluid) {
            let f = p.fluid[i] as usize;
            let (x, z) = (p.pos[i][0], p.pos[i][D - 1]);
            let s = &mut sums[f * ns..(f + 1) * ns];
            s[0] += 1.0;
            for k in 0..D {
                s[1 + k] += p.pos[i][k];
            }
            s[1 + D] += p.vel[i][D - 1];
            let m = &mut maxs[f * nm..(f + 1) * nm];
            m[0] = m[0].max(z);
            m[1] = m[1].max(-z);
            m[2] = m[2].max(x);
            m[3] = m[3].max(-x);
        }
        let sums = comm.sum_f64s(&sums);
        let maxs = comm.max_f64s(&maxs);
        let dp = self.case.particles.spacing;
        let num = |x: f64| {
            if x.is_finite() {
                format!("{x:.6e}")
            } else {
                "nan".to_string()
            }
        };
        for g in (0..nf).filter(|&g| ph.gas[g]) {
            let s = &sums[g * ns..(g + 1) * ns];
            let m = &maxs[g * nm..(g + 1) * nm];
            let n = s[0];
            for k in 0..D {
                row.push(num(s[1 + k] / n));
            }
            row.push(num(m[0]));
            // Extents of the particle centres plus one spacing (each particle fills d_p).
            row.push(num(m[2] + m[3] + dp));
            row.push(num(m[0] + m[1] + dp));
            row.push(num(s[1 + D] / n));
        }
        for l in (0..nf).filter(|&l| !ph.gas[l] && !ph.void[l]) {
            row.push(num(maxs[l * nm]));
        }
        // The films: particles held at the last step, thickness (nan before it forms).
        for f in &self.models.films {
            row.push(f.held.to_string());
            row.push(num(f.thickness(self.clock.time).unwrap_or(f64::NAN)));
        }
    }

    /// One row of stats.csv; fails on non-finite velocity or pressure.
    /// Collective: every rank makes the same reductions, the error comes after them.
    pub fn stats_row(&self, comm: &Comm) -> Result<Vec<String>, SimError> {
        let p = &self.state.p;
        let mut bad: Option<SimError> = None;
        let mut umax: f64 = 0.0;
        let mut ke = 0.0;
        let mut nf = 0u64;
        let mut ns = 0u64;
        let mut lo = [f64::INFINITY; D];
        let mut hi = [f64::NEG_INFINITY; D];
        for i in 0..p.n_owned {
            if p.kind[i] != Kind::Fluid {
                continue;
            }
            let u = p.vel[i];
            let field = if !u.iter().all(|x| x.is_finite()) {
                Some("velocity")
            } else if !p.pressure[i].is_finite() {
                Some("pressure")
            } else {
                None
            };
            if let Some(field) = field {
                bad.get_or_insert(SimError::NonFinite {
                    field,
                    step: self.clock.step,
                    time: self.clock.time,
                    id: p.id[i],
                });
                continue;
            }
            let u2 = u.norm_squared();
            if let Some(limit) = self.case.time.max_speed {
                if u2 > limit * limit {
                    bad.get_or_insert(SimError::SpeedLimit {
                        id: p.id[i],
                        speed: u2.sqrt(),
                        limit,
                        step: self.clock.step,
                        time: self.clock.time,
                    });
                }
            }
            umax = umax.max(u2);
            ke += 0.5 * self.state.phases.density[p.fluid[i] as usize] * self.state.volume * u2;
            nf += 1;
            if self.state.surface[i] {
                ns += 1;
            }
            for k in 0..D {
                lo[k] = lo[k].min(p.pos[i][k]);
                hi[k] = hi[k].max(p.pos[i][k]);
            }
        }
        // Two reductions: sums, and maxima (minima as negated maxima).
        let [ke, nf, ns] = comm.sum_n([ke, nf as f64, ns as f64]);
        let (nf, ns) = (nf as u64, ns as u64);
        let mut mx = [0.0; 7];
        mx[0] = umax;
        for k in 0..D {
            mx[1 + k] = -lo[k];
            mx[1 + D + k] = hi[k];
        }
        let mx = comm.max_n(mx);
        let umax = mx[0].sqrt();
        for k in 0..D {
            lo[k] = -mx[1 + k];
            hi[k] = mx[1 + D + k];
        }
        let mut row = vec![
            self.clock.step.to_string(),
            format!("{:.9e}", self.clock.time),
            format!("{:.6e}", self.clock.last_dt),
            self.diag.last_cg.0.to_string(),
            format!("{:.3e}", self.diag.last_cg.1),
            format!("{umax:.6e}"),
            format!("{ke:.9e}"),
            nf.to_string(),
            ns.to_string(),
        ];
        for l in lo {
            row.push(format!("{l:.9e}"));
        }
        for h in hi {
            row.push(format!("{h:.9e}"));
        }
        self.phase_stats(comm, &mut row);
        match bad {
            Some(e) => Err(e),
            None => Ok(row),
        }
    }

    /// Interface particles of every fluid pair (Phases::pairs order), over all ranks
    /// (seed eqs. 11 and 16). Needs the neighbour list. Collective when there are pairs.
    pub(super) fn interface_totals(&self, comm: &Comm) -> Vec<u64> {
        let pairs = self.state.phases.pairs();
        if pairs.is_empty() {
            return Vec::new();
        }
        let nf = self.state.phases.len();
        let beta = self.case.surface_tension.beta * self.state.consts.count0 as f64;
        let view = self.state.view(&self.domain.list);
        let (kind, fluid, re) = (view.kind, view.fluid, self.state.re);
        // counts[a * nf + b]: particles of a on its interface with b.
        let counts = (0..self.state.p.n_owned)
            .into_par_iter()
            .with_min_len(4096)
            .filter(|&i| kind[i] == Kind::Fluid)
            .fold(
                || (vec![0u64; nf * nf], vec![false; nf]),
                |(mut c, mut seen), i| {
                    let a = fluid[i] as usize;
                    interface_counts(i, &view, re, beta, &mut seen, &mut c[a * nf..(a + 1) * nf]);
                    (c, seen)
                },
            )
            .map(|(c, _)| c)
            .reduce(
                || vec![0u64; nf * nf],
                |mut a, b| {
                    a.iter_mut().zip(&b).for_each(|(x, y)| *x += y);
                    a
                },
            );
        let local: Vec<u64> = pairs
            .iter()
            .map(|&(a, b)| counts[a * nf + b] + counts[b * nf + a])
            .collect();
        comm.sum_u64s(&local)
    }
}
