//! Preconditioned conjugate gradient on the assembled PPE, warm-started from the previous
//! pressure. Dot products are sums of fixed-size chunk partials combined in chunk order
//! (deterministic for any thread count), then reduced over ranks.

use std::time::Instant;

use nalgebra::DVector;
use rayon::prelude::*;

use super::coarse::{Boxes, GlobalCoarse};
use super::fixed::{self, Acc, Bound};
use super::ppe::CsrMatrix;
use super::precond::Preconditioner;
use super::SUM_CHUNK as CH;
use crate::comm::Reduce;

#[derive(Debug, Clone, Copy, Default)]
pub struct CgStats {
    pub iterations: usize,
    /// Final relative residual |b - A x| / |b|.
    pub residual: f64,
    pub converged: bool,
    /// Seconds spent in matrix-vector products.
    pub matvec_seconds: f64,
    /// Bytes streamed by those products (see `CsrMatrix::matvec_bytes`).
    pub matvec_bytes: f64,
    /// Seconds spent refreshing ghost entries before the products.
    pub refresh_seconds: f64,
    /// Seconds spent building the coarse space of `two_level_additive`: the rank-local sums
    /// of A_c's entries, then their gather, merge and factorisation (replicated on every
    /// rank).
    pub coarse_seconds: f64,
}

impl CgStats {
    /// Records iteration `it`, whose residual has |r|^2 = `rr`; true where CG stops there:
    /// converged to `tol`, or a residual that is not finite (the run reports it).
    fn record(&mut self, it: usize, rr: f64, bnorm: f64, tol: f64) -> bool {
        self.iterations = it;
        self.residual = rr.sqrt() / bnorm;
        self.converged = self.residual < tol;
        self.converged || !self.residual.is_finite()
    }
}

/// Work vectors kept between solves.
#[derive(Debug, Clone, Default)]
pub struct CgWork {
    r: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
    inv_d: Vec<f64>,
    z: Vec<f64>,
}

/// Headroom bits of a predicted scale: the terms may grow 16-fold from one iteration to the
/// next before the fused sum must be redone.
const HEADROOM: i32 = 4;

/// One CG product q = A p, timed into `st`: the ghost part of p refreshed first, then the
/// rows in chunks of CH, each chunk's rows made before `per_chunk(p_chunk, q_chunk)` reads
/// them (the chunk is then in L1). Returns the per-chunk results in chunk order.
fn timed_product<T: Send>(
    a: &CsrMatrix,
    p: &mut [f64],
    q: &mut [f64],
    st: &mut CgStats,
    refresh: &mut impl FnMut(&mut [f64]),
    per_chunk: impl Fn(&[f64], &[f64]) -> T + Sync,
) -> Vec<T> {
    let t0 = Instant::now();
    refresh(p);
    st.refresh_seconds += t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let ps: &[f64] = p;
    let out = q
        .par_chunks_mut(CH)
        .enumerate()
        .map(|(c, qc)| {
            for (k, qk) in qc.iter_mut().enumerate() {
                *qk = a.row_times(c * CH + k, ps);
            }
            per_chunk(&ps[c * CH..c * CH + qc.len()], qc)
        })
        .collect();
    st.matvec_seconds += t0.elapsed().as_secs_f64();
    st.matvec_bytes += a.matvec_bytes() as f64;
    out
}

/// q = A p (`timed_product`) and p.q: with `reproducible` an exact sum at the predicted
/// scale `s_pq`, made chunk by chunk in the product's loop (`fixed::dot_chunk`, in L1, which
/// vectorises) and redone in a pass of its own where the global bound shows the prediction
/// unfit; `s_pq` becomes the next iteration's prediction. Otherwise f64 chunk partials in
/// chunk order. Collective.
#[allow(clippy::too_many_arguments)]
fn product_and_pq<R: Reduce>(
    a: &CsrMatrix,
    p: &mut [f64],
    q: &mut [f64],
    st: &mut CgStats,
    refresh: &mut impl FnMut(&mut [f64]),
    reproducible: bool,
    s_pq: &mut f64,
    n_bound: u64,
    comm: &R,
) -> f64 {
    let (n, bits, scale) = (a.nrows(), fixed::bits_for(n_bound), *s_pq);
    let parts = timed_product(a, p, q, st, refresh, |pc, qc| {
        if reproducible {
            let (m, acc) = fixed::dot_chunk(pc, qc, scale);
            (m.get(), acc.value(), 0.0)
        } else {
            (0.0, 0, pc.iter().zip(qc.iter()).map(|(x, y)| x * y).sum())
        }
    });
    if !reproducible {
        return comm.sum(parts.iter().map(|p| p.2).sum());
    }
    let (ps, qs): (&[f64], &[f64]) = (p, q);
    let (mq, acc) = parts
        .iter()
        .fold((0.0f64, 0i128), |a, b| (a.0.max(b.0), a.1 + b.1));
    let mq = comm.max_n([mq]);
    let [pq] = if fixed::scale_fits(scale, mq[0], bits) {
        fixed::reduce([acc], [scale], mq, comm)
    } else {
        fixed::exact_sums(n, n_bound, mq, comm, |i| [ps[i] * qs[i]])
    };
    *s_pq = fixed::scale_for(mq[0], bits, HEADROOM);
    pq
}

/// Solves A x = b to the relative residual `tol`.
///
/// The matrix has `a.nrows()` rows (this rank's unknowns) and may reference ghost columns
/// past them (unknowns owned by the neighbouring ranks). `x` holds the initial guess for
/// the rows and the ghosts; `refresh(v)` fills the ghost part `v[nrows..]` of a vector from
/// its owners before every matrix-vector product. Dot products are reproducible sums
/// (`fixed`, `n_bound` at least the global number of rows): the iterates are bit-identical
/// on any number of ranks and threads. Each dot product is summed in the same parallel loop
/// that makes its terms, chunk by chunk, in a pass over the chunk after its terms are made
/// (contiguous and in L1, so that it vectorises; `fixed::dot_chunk`), at a scale predicted
/// from the previous iteration's bound; when the global bound shows the prediction unfit,
/// the sum is redone in a second pass over all rows at the right scale.
/// With `reproducible` false, dot products are f64 sums of chunk partials in chunk order
/// instead (bit-identical for a given number of ranks, not across rank counts), which saves
/// the fixed-point conversions and two reductions per iteration. `boxes`: each row's box,
/// for the coarse space of `TwoLevelAdditive` (read by no other preconditioner; empty
/// keys leave that coarse space with one box).
#[allow(clippy::too_many_arguments)]
pub fn solve<R: Reduce>(
    a: &CsrMatrix,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iter: usize,
    pre: Preconditioner,
    comm: &R,
    ws: &mut CgWork,
    n_bound: u64,
    reproducible: bool,
    boxes: &Boxes,
    refresh: impl FnMut(&mut [f64]),
) -> CgStats {
    if pre != Preconditioner::Jacobi && pre != Preconditioner::TwoLevelAdditive {
        return solve_general(
            a,
            b,
            x,
            tol,
            max_iter,
            pre,
            comm,
            ws,
            n_bound,
            reproducible,
            refresh,
        );
    }
    solve_fused(
        a,
        b,
        x,
        tol,
        max_iter,
        comm,
        ws,
        n_bound,
        reproducible,
        (pre == Preconditioner::TwoLevelAdditive).then_some(boxes),
        refresh,
    )
}

/// CG with Jacobi's preconditioner, z = D^-1 r, or (`boxes` given) the additive two-level
/// one, z = D^-1 r + P A_c^-1 P^T r on the global coarse space (`GlobalCoarse`), its loops
/// fused: each iteration makes q = A p with p.q in one pass (`product_and_pq`), the
/// updates of x and r with |r|^2, r.D^-1 r and the restriction s = P^T r in a second, and
/// p = z + beta p in a third; then r.z = r.D^-1 r + s.A_c^-1 s, where s and A_c^-1 s are
/// the same on every rank (without a coarse space s is empty and these are Jacobi's CG).
/// With `reproducible`, the sums of the norms and of the restriction are exact fixed-point
/// sums at scales predicted from the previous iteration's bound of r (redone in a pass of
/// their own where the bound shows a prediction unfit), reduced together in one reduction:
/// the iterates are then the same on any number of ranks and threads. Otherwise they are
/// f64 sums of chunk partials in chunk order (bit-identical for a given number of ranks).
#[allow(clippy::too_many_arguments)]
fn solve_fused<R: Reduce>(
    a: &CsrMatrix,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iter: usize,
    comm: &R,
    ws: &mut CgWork,
    n_bound: u64,
    reproducible: bool,
    boxes: Option<&Boxes>,
    mut refresh: impl FnMut(&mut [f64]),
) -> CgStats {
    let n = a.nrows();
    let n_ext = x.len();
    let bits = fixed::bits_for(n_bound);
    let mut st = CgStats::default();
    ws.r.resize(n, 0.0);
    ws.p.resize(n_ext, 0.0);
    ws.q.resize(n, 0.0);
    ws.inv_d.clear();
    ws.inv_d.extend(a.diag.iter().map(|d| 1.0 / d));
    let t_coarse = std::time::Instant::now();
    let coarse = match boxes {
        Some(bx) => GlobalCoarse::new(a, bx, n_bound, comm, n_ext, &mut refresh),
        None => GlobalCoarse::none(n),
    };
    st.coarse_seconds = t_coarse.elapsed().as_secs_f64();
    let CgWork { r, p, q, inv_d, .. } = ws;
    let inv_d: &[f64] = inv_d;
    // The bound of |r_i| from that of r_i^2 (rounded down at most by an ulp or two).
    let root = |m: f64| m.sqrt() * (1.0 + 4.0 * f64::EPSILON);
    // s = P^T r as exact sums in a pass of its own, at the scale of the bound `mr` of |r|.
    let restrict_exact = |r: &[f64], mr: f64| {
        if coarse.is_empty() {
            return DVector::zeros(0);
        }
        let scale = fixed::scale_for(mr, bits, 0);
        let parts: Vec<Vec<Acc>> = r
            .par_chunks(CH)
            .enumerate()
            .map(|(c, rc)| coarse.restrict_chunk_fixed(c * CH, rc, scale))
            .collect();
        let local = coarse.combine_fixed(parts.iter());
        DVector::from_vec(fixed::reduce_vec(&local, |_| (scale, mr), comm))
    };

    // r = b - A x; |b|^2, |r|^2, r.D^-1 r and s = P^T r.
    let xs: &[f64] = x;
    let parts = r
        .par_chunks_mut(CH)
        .enumerate()
        .map(|(c, rc)| {
            let mut m = [Bound::default(); 3];
            let mut f = [0.0f64; 3];
            for (k, rk) in rc.iter_mut().enumerate() {
                let i = c * CH + k;
                let ri = b[i] - a.row_times(i, xs);
                *rk = ri;
                let t = [b[i] * b[i], ri * ri, ri * (inv_d[i] * ri)];
                for j in 0..3 {
                    m[j].add(t[j]);
                    f[j] += t[j];
                }
            }
            let s = if reproducible {
                Vec::new()
            } else {
                coarse.restrict_chunk_f64(c * CH, rc)
            };
            (m.map(Bound::get), f, s)
        })
        .collect::<Vec<_>>();
    // Predicted scales of p.q, of (r.r, r.D^-1 r) and of s.
    let mut s_pq = 0.0;
    let mut s_r = [0.0; 2];
    let (bb, rr0, rd0, s, mut mr) = if reproducible {
        let m = comm.max_n(parts.iter().fold([0.0; 3], |a, b| fixed::max(a, b.0)));
        s_r = [m[1], m[2]].map(|v| fixed::scale_for(v, bits, HEADROOM));
        let rs: &[f64] = r;
        let [bb, rr0, rd0] = fixed::exact_sums(n, n_bound, m, comm, |i| {
            [b[i] * b[i], rs[i] * rs[i], rs[i] * (inv_d[i] * rs[i])]
        });
        let mr = root(m[1]);
        (bb, rr0, rd0, restrict_exact(rs, mr), mr)
    } else {
        let f = comm.sum_n(parts.iter().fold([0.0; 3], |a, b| {
            [a[0] + b.1[0], a[1] + b.1[1], a[2] + b.1[2]]
        }));
        let s = coarse.reduce_f64(parts.iter().map(|p| &p.2), comm);
        (f[0], f[1], f[2], s, 0.0)
    };
    let mut cz = s.clone();
    coarse.solve(&mut cz);
    if bb == 0.0 {
        x[..n].iter_mut().for_each(|v| *v = 0.0);
        st.converged = true;
        return st;
    }
    let bnorm = bb.sqrt();
    st.residual = rr0.sqrt() / bnorm;
    if st.residual < tol {
        st.converged = true;
        return st;
    }
    {
        let (rs, cs) = (&*r, &cz);
        p[..n]
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, pi)| *pi = coarse.plus(cs, i, inv_d[i] * rs[i]));
    }
    let mut rz = rd0 + s.dot(&cz);
    let mut s_s = fixed::scale_for(mr, bits, HEADROOM);
    for it in 1..=max_iter {
        // q = A p, p.q
        let pq = product_and_pq(
            a,
            p,
            q,
            &mut st,
            &mut refresh,
            reproducible,
            &mut s_pq,
            n_bound,
            comm,
        );
        let ps: &[f64] = p;
        let qs: &[f64] = q;
        let alpha = rz / pq;
        // x += alpha p, r -= alpha q; |r|^2, r.D^-1 r, s = P^T r.
        let parts = x[..n]
            .par_chunks_mut(CH)
            .zip(r.par_chunks_mut(CH))
            .enumerate()
            .map(|(c, (xc, rc))| {
                let i0 = c * CH;
                let (pc, qc) = (&ps[i0..i0 + xc.len()], &qs[i0..i0 + xc.len()]);
                for ((xk, rk), (pk, qk)) in xc.iter_mut().zip(rc.iter_mut()).zip(pc.iter().zip(qc))
                {
                    *xk += alpha * pk;
                    *rk -= alpha * qk;
                }
                let dc = &inv_d[i0..i0 + xc.len()];
                if reproducible {
                    let (m, acc) = fixed::norm_chunk(rc, dc, s_r);
                    let s = coarse.restrict_chunk_fixed(i0, rc, s_s);
                    (
                        m.map(Bound::get),
                        acc.map(Acc::value),
                        [0.0; 2],
                        s,
                        Vec::new(),
                    )
                } else {
                    let mut f = [0.0; 2];
                    for (ri, di) in rc.iter().zip(dc) {
                        let r2 = ri * ri;
                        f[0] += r2;
                        f[1] += r2 * di;
                    }
                    let s = coarse.restrict_chunk_f64(i0, rc);
                    ([0.0; 2], [0; 2], f, Vec::new(), s)
                }
            })
            .collect::<Vec<_>>();
        let rs: &[f64] = r;
        let (rr, rd, s) = if reproducible {
            let (m, acc) = parts.iter().fold(([0.0; 2], [0i128; 2]), |a, b| {
                (fixed::max(a.0, b.0), fixed::add(a.1, b.1))
            });
            let m = comm.max_n(m);
            mr = root(m[0]);
            let fits_r =
                fixed::scale_fits(s_r[0], m[0], bits) && fixed::scale_fits(s_r[1], m[1], bits);
            let fits_s = coarse.is_empty() || fixed::scale_fits(s_s, mr, bits);
            let local_s = coarse.combine_fixed(parts.iter().map(|p| &p.3));
            let out = if fits_r && fits_s {
                // Norms and restriction in one reduction.
                let mut local = acc.to_vec();
                local.extend(local_s);
                fixed::reduce_vec(
                    &local,
                    |k| if k < 2 { (s_r[k], m[k]) } else { (s_s, mr) },
                    comm,
                )
            } else {
                let [rr, rd] = if fits_r {
                    fixed::reduce(acc, s_r, m, comm)
                } else {
                    fixed::exact_sums(n, n_bound, m, comm, |i| {
                        let r2 = rs[i] * rs[i];
                        [r2, r2 * inv_d[i]]
                    })
                };
                let s = if fits_s {
                    fixed::reduce_vec(&local_s, |_| (s_s, mr), comm)
                } else {
                    restrict_exact(rs, mr).as_slice().to_vec()
                };
                let mut out = vec![rr, rd];
                out.extend(s);
                out
            };
            s_r = m.map(|v| fixed::scale_for(v, bits, HEADROOM));
            s_s = fixed::scale_for(mr, bits, HEADROOM);
            (out[0], out[1], DVector::from_column_slice(&out[2..]))
        } else {
            let [rr, rd] = comm.sum_n(
                parts
                    .iter()
                    .fold([0.0; 2], |a, b| [a[0] + b.2[0], a[1] + b.2[1]]),
            );
            (rr, rd, coarse.reduce_f64(parts.iter().map(|p| &p.4), comm))
        };
        cz.copy_from(&s);
        coarse.solve(&mut cz);
        let rz_new = rd + s.dot(&cz);
        if st.record(it, rr, bnorm, tol) {
            return st;
        }
        let beta = rz_new / rz;
        rz = rz_new;
        let cs = &cz;
        p[..n].par_chunks_mut(CH).enumerate().for_each(|(c, pc)| {
            let i0 = c * CH;
            let (dc, rc) = (&inv_d[i0..i0 + pc.len()], &rs[i0..i0 + pc.len()]);
            if coarse.is_empty() {
                // Jacobi: a loop over slices, which vectorises.
                for ((pk, di), ri) in pc.iter_mut().zip(dc).zip(rc) {
                    *pk = di * ri + beta * *pk;
                }
            } else {
                for (k, pk) in pc.iter_mut().enumerate() {
                    *pk = coarse.plus(cs, i0 + k, dc[k] * rc[k]) + beta * *pk;
                }
            }
        });
    }
    st
}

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

/// Preconditioned CG with a preconditioner applied as its own pass (`Preconditioner::
/// apply`), for the preconditioners other than Jacobi (whose loops `solve` fuses).
#[allow(clippy::too_many_arguments)]
fn solve_general<R: Reduce>(
    a: &CsrMatrix,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iter: usize,
    pre: Preconditioner,
    comm: &R,
    ws: &mut CgWork,
    n_bound: u64,
    reproducible: bool,
    mut refresh: impl FnMut(&mut [f64]),
) -> CgStats {
    let n = a.nrows();
    let n_ext = x.len();
    let mut st = CgStats::default();
    ws.r.resize(n, 0.0);
    ws.z.resize(n, 0.0);
    ws.p.resize(n_ext, 0.0);
    ws.q.resize(n, 0.0);
    let mut factors = pre.setup(a, n_ext);
    let CgWork { r, p, q, z, .. } = ws;
    {
        let xs: &[f64] = x;
        r.par_iter_mut()
            .enumerate()
            .for_each(|(i, ri)| *ri = b[i] - a.row_times(i, xs));
    }
    pre.apply(a, &mut factors, r, z);
    let [bb, rr0, rz0] = {
        let (rs, zs): (&[f64], &[f64]) = (r, z);
        dots(n, n_bound, reproducible, comm, |i| {
            [b[i] * b[i], rs[i] * rs[i], rs[i] * zs[i]]
        })
    };
    if bb == 0.0 {
        x[..n].iter_mut().for_each(|v| *v = 0.0);
        st.converged = true;
        return st;
    }
    let bnorm = bb.sqrt();
    st.residual = rr0.sqrt() / bnorm;
    if st.residual < tol {
        st.converged = true;
        return st;
    }
    p[..n].copy_from_slice(z);
    let mut rz = rz0;
    let bytes = a.matvec_bytes() as f64;
    for it in 1..=max_iter {
        let t0 = Instant::now();
        refresh(&mut p[..]);
        st.refresh_seconds += t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        {
            let ps: &[f64] = p;
            q.par_iter_mut()
                .enumerate()
                .for_each(|(i, qi)| *qi = a.row_times(i, ps));
        }
        st.matvec_seconds += t0.elapsed().as_secs_f64();
        st.matvec_bytes += bytes;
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
        pre.apply(a, &mut factors, r, z);
        let [rr, rz_new] = {
            let (rs, zs): (&[f64], &[f64]) = (r, z);
            dots(n, n_bound, reproducible, comm, |i| {
                [rs[i] * rs[i], rs[i] * zs[i]]
            })
        };
        if st.record(it, rr, bnorm, tol) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::comm::Comm;

    /// 1D Laplacian with Dirichlet ends: a known SPD system.
    #[test]
    fn solves_tridiagonal_system() {
        let n = 10_000;
        let mut m = CsrMatrix::default();
        m.row_ptr.push(0);
        for i in 0..n {
            if i > 0 {
                m.cols.push((i - 1) as u32);
                m.vals.push(-1.0);
            }
            if i + 1 < n {
                m.cols.push((i + 1) as u32);
                m.vals.push(-1.0);
            }
            m.row_ptr.push(m.cols.len());
            m.diag.push(2.0 + 1e-3);
        }
        let xs: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.01).sin()).collect();
        let b: Vec<f64> = (0..n).map(|i| m.row_times(i, &xs)).collect();
        let mut x = vec![0.0; n];
        let comm = Comm::serial();
        let mut ws = CgWork::default();
        let st = solve(
            &m,
            &b,
            &mut x,
            1e-10,
            5000,
            Preconditioner::Jacobi,
            &comm,
            &mut ws,
            n as u64,
            true,
            &Boxes::default(),
            |_| {},
        );
        assert!(st.converged, "{st:?}");
        let err = x
            .iter()
            .zip(&xs)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-6, "max error {err}");
        // Warm start from the solution: converged at once.
        let st2 = solve(
            &m,
            &b,
            &mut x,
            1e-8,
            5000,
            Preconditioner::Jacobi,
            &comm,
            &mut ws,
            n as u64,
            true,
            &Boxes::default(),
            |_| {},
        );
        assert_eq!(st2.iterations, 0);
        // Block SSOR: the same solution in fewer iterations.
        let mut y = vec![0.0; n];
        let st3 = solve(
            &m,
            &b,
            &mut y,
            1e-10,
            5000,
            Preconditioner::Ssor,
            &comm,
            &mut ws,
            n as u64,
            true,
            &Boxes::default(),
            |_| {},
        );
        assert!(st3.converged, "{st3:?}");
        let err = y
            .iter()
            .zip(&xs)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-6, "max error {err} with SSOR");
        assert!(
            st3.iterations * 3 < st.iterations * 2,
            "SSOR {} iterations against Jacobi {}",
            st3.iterations,
            st.iterations
        );
    }

    /// A variable-density 2D Poisson matrix like the PPE's: a square grid, coupling
    /// 2 / (rho_i + rho_j) between 4-neighbours, a gas disk of density 1 in a liquid of 1000,
    /// and a Dirichlet top row (its coupling moved to the diagonal) unless `neumann`.
    fn bubble_matrix(m: usize, neumann: bool) -> CsrMatrix {
        let rho = |i: usize, j: usize| {
            let (x, y) = (i as f64 / m as f64 - 0.5, j as f64 / m as f64 - 0.4);
            if x * x + y * y < 0.04 {
                1.0
            } else {
                1000.0
            }
        };
        let mut a = CsrMatrix::default();
        a.row_ptr.push(0);
        for j in 0..m {
            for i in 0..m {
                let mut d = 0.0;
                let nb = [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)];
                for (di, dj) in nb {
                    let (ii, jj) = (i as i64 + di, j as i64 + dj);
                    let k = |ii: usize, jj: usize| 2.0 / (rho(i, j) + rho(ii, jj));
                    if ii >= 0 && jj >= 0 && (ii as usize) < m && (jj as usize) < m {
                        let c = k(ii as usize, jj as usize);
                        a.cols.push((jj as usize * m + ii as usize) as u32);
                        a.vals.push(-c);
                        d += c;
                    } else if jj as usize == m && !neumann {
                        d += k(i, j);
                    }
                }
                a.diag.push(d);
                a.row_ptr.push(a.cols.len());
            }
        }
        a
    }

    #[test]
    fn two_level_preconditioners_cut_the_iterations_of_a_variable_density_system() {
        let comm = Comm::serial();
        for neumann in [false, true] {
            let a = bubble_matrix(120, neumann);
            let n = a.nrows();
            // The grid's boxes: row j * 120 + i at (i, j).
            let boxes = Boxes {
                dim: 2,
                keys: (0..n as u64)
                    .map(|r| (r % 120) | ((r / 120) << super::super::coarse::AXIS_BITS))
                    .collect(),
            };
            let xs: Vec<f64> = (0..n).map(|i| ((i % 120) as f64 * 0.05).sin()).collect();
            let mut b: Vec<f64> = (0..n).map(|i| a.row_times(i, &xs)).collect();
            if neumann {
                let mean = b.iter().sum::<f64>() / n as f64;
                b.iter_mut().for_each(|v| *v -= mean);
            }
            let mut its = Vec::new();
            let mut sols = Vec::new();
            for pre in [
                Preconditioner::Jacobi,
                Preconditioner::TwoLevel,
                Preconditioner::TwoLevelAdditive,
            ] {
                let mut x = vec![0.0; n];
                let mut ws = CgWork::default();
                let st = solve(
                    &a,
                    &b,
                    &mut x,
                    1e-10,
                    20_000,
                    pre,
                    &comm,
                    &mut ws,
                    n as u64,
                    true,
                    &boxes,
                    |_| {},
                );
                assert!(st.converged, "{pre:?}, neumann {neumann}: {st:?}");
                // The residual reported is the true one.
                let res = (0..n)
                    .map(|i| (b[i] - a.row_times(i, &x)).powi(2))
                    .sum::<f64>()
                    .sqrt()
                    / b.iter().map(|v| v * v).sum::<f64>().sqrt();
                assert!(res < 2e-10, "{pre:?}: true residual {res:e}");
                if neumann {
                    let mean = x.iter().sum::<f64>() / n as f64;
                    x.iter_mut().for_each(|v| *v -= mean);
                }
                its.push(st.iterations);
                sols.push(x);
            }
            eprintln!("neumann {neumann}: iterations {its:?}");
            let scale = sols[0].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for s in &sols[1..] {
                let diff = sols[0]
                    .iter()
                    .zip(s)
                    .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
                assert!(
                    diff < 1e-5 * scale,
                    "solutions differ by {diff} (scale {scale})"
                );
            }
            assert!(
                its[1] * 5 < its[0],
                "neumann {neumann}: two-level {} iterations against Jacobi {}",
                its[1],
                its[0]
            );
            assert!(
                its[2] * 3 < its[0],
                "neumann {neumann}: additive two-level {} iterations against Jacobi {}",
                its[2],
                its[0]
            );
        }
    }
}
