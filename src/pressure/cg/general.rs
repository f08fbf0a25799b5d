//! Preconditioned CG with the preconditioner applied as its own pass, for the preconditioners
//! whose loops `cg::solve` does not fuse; its dot products are each their own pass (`dots`).

use std::time::Instant;

use rayon::prelude::*;

use super::super::fixed;
use super::super::precond::Preconditioner;
use super::super::SUM_CHUNK as CH;
use super::{start, CgStats, CgWork, System};
use crate::comm::Reduce;

/// Global sums of K terms per row: reproducible fixed-point sums (two reductions) or f64
/// chunk partials in chunk order.
fn dots<const K: usize, R: Reduce>(
    n: usize,
    n_bound: u64,
    reproducible: bool,
    comm: &R,
    term: impl Fn(usize) -> [f64; K] + Sync,
) -> [f64; K] {
    let parts: Vec<([f64; K], [f64; K])> = (0..n.div_ceil(CH))
        .into_par_iter()
        .map(|c| {
            let mut m = [0.0f64; K];
            let mut f = [0.0f64; K];
            for i in c * CH..((c + 1) * CH).min(n) {
                let t = term(i);
                for k in 0..K {
                    m[k] = m[k].max(t[k].abs());
                    f[k] += t[k];
                }
            }
            (m, f)
        })
        .collect();
    if reproducible {
        let m = parts.iter().fold([0.0f64; K], |a, b| fixed::max(a, b.0));
        let m = comm.max_n(m);
        fixed::exact_sums(n, n_bound, m, comm, term)
    } else {
        comm.sum_n(parts.iter().fold([0.0f64; K], |mut a, b| {
            for (o, v) in a.iter_mut().zip(&b.1) {
                *o += v;
            }
            a
        }))
    }
}

/// q = A p, its ghost part of p refreshed first; both timed into `st`.
fn product(
    a: &super::CsrMatrix,
    p: &mut [f64],
    q: &mut [f64],
    st: &mut CgStats,
    refresh: &mut impl FnMut(&mut [f64]),
) {
    let t0 = Instant::now();
    refresh(p);
    st.refresh_seconds += t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    {
        let ps: &[f64] = p;
        q.par_iter_mut()
            .enumerate()
            .for_each(|(i, qi)| *qi = a.row_times(i, ps));
    }
    st.matvec_seconds += t0.elapsed().as_secs_f64();
    st.matvec_bytes += a.matvec_bytes() as f64;
}

/// Preconditioned CG with a preconditioner applied as its own pass (`Preconditioner::
/// apply`), for the preconditioners other than Jacobi (whose loops `solve` fuses).
pub(super) fn solve_general<R: Reduce>(
    sys: &System<R>,
    x: &mut [f64],
    pre: Preconditioner,
    ws: &mut CgWork,
    refresh: impl FnMut(&mut [f64]),
) -> CgStats {
    let mut factors = pre.setup(sys.a, x.len());
    let a = sys.a;
    solve_with(
        sys,
        x,
        ws,
        |r: &[f64], z: &mut [f64]| pre.apply(a, &mut factors, r, z),
        refresh,
    )
}

/// Preconditioned CG with z = M^-1 r made by `apply(r, z)` (over the rows; M symmetric
/// positive definite), its dot products each their own pass.
pub fn solve_with<R: Reduce>(
    sys: &System<R>,
    x: &mut [f64],
    ws: &mut CgWork,
    mut apply: impl FnMut(&[f64], &mut [f64]),
    mut refresh: impl FnMut(&mut [f64]),
) -> CgStats {
    let System { a, b, comm, .. } = *sys;
    let (n_bound, reproducible) = (sys.n_bound, sys.reproducible);
    let n = a.nrows();
    let n_ext = x.len();
    let mut st = CgStats::default();
    crate::placement::resize(&mut ws.r, n, 0.0);
    crate::placement::resize(&mut ws.z, n, 0.0);
    crate::placement::resize(&mut ws.p, n_ext, 0.0);
    crate::placement::resize(&mut ws.q, n, 0.0);
    let CgWork { r, p, q, z, .. } = ws;
    {
        let xs: &[f64] = x;
        r.par_iter_mut()
            .enumerate()
            .for_each(|(i, ri)| *ri = b[i] - a.row_times(i, xs));
    }
    apply(r, z);
    let [bb, rr0, rz0] = {
        let (rs, zs): (&[f64], &[f64]) = (r, z);
        dots(n, n_bound, reproducible, comm, |i| {
            [b[i] * b[i], rs[i] * rs[i], rs[i] * zs[i]]
        })
    };
    let Some(bnorm) = start(&mut st, x, n, bb, rr0, sys.tol) else {
        return st;
    };
    p[..n].copy_from_slice(z);
    let mut rz = rz0;
    for it in 1..=sys.max_iter {
        product(a, p, q, &mut st, &mut refresh);
        let [pq] = {
            let (ps, qs): (&[f64], &[f64]) = (p, q);
            dots(n, n_bound, reproducible, comm, |i| [ps[i] * qs[i]])
        };
        let alpha = rz / pq;
        {
            let (ps, qs): (&[f64], &[f64]) = (p, q);
            x[..n]
                .par_iter_mut()
                .zip(r.par_iter_mut())
                .enumerate()
                .for_each(|(i, (xi, ri))| {
                    *xi += alpha * ps[i];
                    *ri -= alpha * qs[i];
                });
        }
        apply(r, z);
        let [rr, rz_new] = {
            let (rs, zs): (&[f64], &[f64]) = (r, z);
            dots(n, n_bound, reproducible, comm, |i| {
                [rs[i] * rs[i], rs[i] * zs[i]]
            })
        };
        if st.record(it, rr, bnorm, sys.tol) {
            return st;
        }
        let beta = rz_new / rz;
        rz = rz_new;
        let zs: &[f64] = z;
        p[..n]
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, pi)| *pi = zs[i] + beta * *pi);
    }
    st
}
