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

mod general;
pub use general::solve_with;
#[cfg(test)]
mod tests;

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
    /// Seconds spent building the coarse space of `two_level_additive` (the rank-local sums
    /// of A_c's entries, then their gather, merge and factorisation, replicated on every
    /// rank), or handing the matrix to hypre and building BoomerAMG's hierarchy.
    pub coarse_seconds: f64,
    /// Hierarchies built for this solve (BoomerAMG: 0 where the last one was kept).
    pub setups: u32,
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

/// One solve's inputs: the system A x = b (`n_bound` at least its global number of rows),
/// the stopping rule, and how its dot products are summed.
pub struct System<'a, R> {
    /// The matrix (owned rows, ghost columns) and the right-hand side.
    pub a: &'a CsrMatrix,
    pub b: &'a [f64],
    /// Relative tolerance |r| / |b| and the most iterations.
    pub tol: f64,
    pub max_iter: usize,
    pub comm: &'a R,
    /// The bound of the reproducible sums (the global particle count).
    pub n_bound: u64,
    /// Exact fixed-point dot products (`pressure.reproducible`).
    pub reproducible: bool,
}

/// The checks before the first iteration, from |b|^2 = `bb` and |r_0|^2 = `rr0`: with b = 0
/// the solution x = 0 (its `n` rows), with r_0 small enough the guess. Returns |b| where CG
/// iterates, None where `st` is the answer.
fn start(st: &mut CgStats, x: &mut [f64], n: usize, bb: f64, rr0: f64, tol: f64) -> Option<f64> {
    if bb == 0.0 {
        x[..n].iter_mut().for_each(|v| *v = 0.0);
        st.converged = true;
        return None;
    }
    let bnorm = bb.sqrt();
    st.residual = rr0.sqrt() / bnorm;
    if st.residual < tol {
        st.converged = true;
        return None;
    }
    Some(bnorm)
}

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
pub fn solve<R: Reduce>(
    sys: &System<'_, R>,
    x: &mut [f64],
    pre: Preconditioner,
    ws: &mut CgWork,
    boxes: &Boxes,
    refresh: impl FnMut(&mut [f64]),
) -> CgStats {
    // An unresolved `auto` (resolved in Simulation::new) is the small system's choice.
    let pre = match pre {
        Preconditioner::Auto => Preconditioner::TwoLevelAdditive,
        p => p,
    };
    if pre != Preconditioner::Jacobi && pre != Preconditioner::TwoLevelAdditive {
        return general::solve_general(sys, x, pre, ws, refresh);
    }
    let boxes = (pre == Preconditioner::TwoLevelAdditive).then_some(boxes);
    solve_fused(sys, x, ws, boxes, refresh)
}

/// CG with Jacobi's preconditioner, z = D^-1 r, or (`boxes` given) the additive two-level
/// one, z = D^-1 r + P A_c^-1 P^T r on the global coarse space (`GlobalCoarse`), its loops
/// fused: each iteration makes q = A p with p.q in one pass (`Fused::product_and_pq`), the
/// updates of x and r with |r|^2, r.D^-1 r and the restriction s = P^T r in a second
/// (`Fused::update`, then `Fused::reduce`), and p = z + beta p in a third
/// (`Fused::next_direction`); then r.z = r.D^-1 r + s.A_c^-1 s, where s and A_c^-1 s are
/// the same on every rank (without a coarse space s is empty and these are Jacobi's CG).
/// With `reproducible`, the sums of the norms and of the restriction are exact fixed-point
/// sums at scales predicted from the previous iteration's bound of r (redone in a pass of
/// their own where the bound shows a prediction unfit), reduced together in one reduction:
/// the iterates are then the same on any number of ranks and threads. Otherwise they are
/// f64 sums of chunk partials in chunk order (bit-identical for a given number of ranks).
fn solve_fused<R: Reduce>(
    sys: &System<R>,
    x: &mut [f64],
    ws: &mut CgWork,
    boxes: Option<&Boxes>,
    mut refresh: impl FnMut(&mut [f64]),
) -> CgStats {
    let a = sys.a;
    let n = a.nrows();
    let n_ext = x.len();
    let mut st = CgStats::default();
    crate::placement::resize(&mut ws.r, n, 0.0);
    crate::placement::resize(&mut ws.p, n_ext, 0.0);
    crate::placement::resize(&mut ws.q, n, 0.0);
    ws.inv_d.clear();
    crate::placement::reserve(&mut ws.inv_d, n, 0.0);
    ws.inv_d.par_extend(a.diag.par_iter().map(|d| 1.0 / d));
    let t_coarse = Instant::now();
    let coarse = match boxes {
        Some(bx) => GlobalCoarse::new(a, bx, sys.n_bound, sys.comm, n_ext, &mut refresh),
        None => GlobalCoarse::none(n),
    };
    st.coarse_seconds = t_coarse.elapsed().as_secs_f64();
    let CgWork { r, p, q, inv_d, .. } = ws;
    let f = Fused {
        sys,
        inv_d,
        coarse: &coarse,
        bits: fixed::bits_for(sys.n_bound),
    };
    let mut sc = Scales::default();
    let (bb, sums) = f.residual(x, r, &mut sc);
    let mut cz = sums.s.clone();
    coarse.solve(&mut cz);
    let Some(bnorm) = start(&mut st, x, n, bb, sums.rr, sys.tol) else {
        return st;
    };
    f.first_direction(r, &cz, p);
    let mut rz = sums.rd + sums.s.dot(&cz);
    for it in 1..=sys.max_iter {
        let pq = f.product_and_pq(p, q, &mut st, &mut refresh, &mut sc.pq);
        let alpha = rz / pq;
        let parts = f.update(alpha, &mut x[..n], r, p, q, &sc);
        let sums = f.reduce(&parts, r, &mut sc);
        cz.copy_from(&sums.s);
        coarse.solve(&mut cz);
        let rz_new = sums.rd + sums.s.dot(&cz);
        if st.record(it, sums.rr, bnorm, sys.tol) {
            return st;
        }
        let beta = rz_new / rz;
        rz = rz_new;
        f.next_direction(beta, r, &cz, p);
    }
    st
}

/// What the fused loops read besides the work vectors: the system, 1 / diag(A), the coarse
/// space (empty for Jacobi's CG) and the bits of the fixed-point sums.
struct Fused<'a, R> {
    sys: &'a System<'a, R>,
    inv_d: &'a [f64],
    coarse: &'a GlobalCoarse,
    bits: i32,
}

/// The predicted scales of the fixed-point sums (`reproducible` only): of p.q, of
/// (r.r, r.D^-1 r) and of the restriction s = P^T r.
#[derive(Debug, Clone, Copy, Default)]
struct Scales {
    pq: f64,
    r: [f64; 2],
    s: f64,
}

/// The global sums of a residual r: |r|^2, r.D^-1 r and s = P^T r.
struct Sums {
    rr: f64,
    rd: f64,
    s: DVector<f64>,
}

/// One chunk's part of `Sums` after the update of r: with `reproducible` the bounds and
/// fixed-point sums of (|r|^2, r.D^-1 r) and the fixed-point restriction; otherwise the f64
/// partials of the norms and of the restriction.
type UpdatePart = ([f64; 2], [i128; 2], [f64; 2], Vec<Acc>, Vec<f64>);

/// The bound of |r_i| from that of r_i^2 (rounded down at most by an ulp or two).
fn root(m: f64) -> f64 {
    m.sqrt() * (1.0 + 4.0 * f64::EPSILON)
}

impl<R: Reduce> Fused<'_, R> {
    /// s = P^T r as exact sums in a pass of its own, at the scale of the bound `mr` of |r|.
    fn restrict_exact(&self, r: &[f64], mr: f64) -> DVector<f64> {
        let coarse = self.coarse;
        if coarse.is_empty() {
            return DVector::zeros(0);
        }
        let scale = fixed::scale_for(mr, self.bits, 0);
        let parts: Vec<Vec<Acc>> = r
            .par_chunks(CH)
            .enumerate()
            .map(|(c, rc)| coarse.restrict_chunk_fixed(c * CH, rc, scale))
            .collect();
        let local = coarse.combine_fixed(parts.iter());
        DVector::from_vec(fixed::reduce_vec(&local, |_| (scale, mr), self.sys.comm))
    }

    /// r = b - A x; returns |b|^2 and the `Sums` of r, and sets the scales predicted for the
    /// first iteration in `sc`.
    fn residual(&self, x: &[f64], r: &mut [f64], sc: &mut Scales) -> (f64, Sums) {
        let System {
            a,
            b,
            comm,
            n_bound,
            reproducible,
            ..
        } = *self.sys;
        let (n, bits, inv_d, coarse) = (a.nrows(), self.bits, self.inv_d, self.coarse);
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
        let (bb, rr0, rd0, s, mr) = if reproducible {
            let m = comm.max_n(parts.iter().fold([0.0; 3], |a, b| fixed::max(a, b.0)));
            sc.r = [m[1], m[2]].map(|v| fixed::scale_for(v, bits, HEADROOM));
            let rs: &[f64] = r;
            let [bb, rr0, rd0] = fixed::exact_sums(n, n_bound, m, comm, |i| {
                [b[i] * b[i], rs[i] * rs[i], rs[i] * (inv_d[i] * rs[i])]
            });
            let mr = root(m[1]);
            (bb, rr0, rd0, self.restrict_exact(rs, mr), mr)
        } else {
            let f = comm.sum_n(parts.iter().fold([0.0; 3], |a, b| {
                [a[0] + b.1[0], a[1] + b.1[1], a[2] + b.1[2]]
            }));
            let s = coarse.reduce_f64(parts.iter().map(|p| &p.2), comm);
            (f[0], f[1], f[2], s, 0.0)
        };
        sc.s = fixed::scale_for(mr, bits, HEADROOM);
        let sums = Sums {
            rr: rr0,
            rd: rd0,
            s,
        };
        (bb, sums)
    }

    /// The first search direction p = z = D^-1 r + P A_c^-1 s, from `cz` = A_c^-1 s.
    fn first_direction(&self, r: &[f64], cz: &DVector<f64>, p: &mut [f64]) {
        let (inv_d, coarse) = (self.inv_d, self.coarse);
        p[..r.len()]
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, pi)| *pi = coarse.plus(cz, i, inv_d[i] * r[i]));
    }

    /// q = A p (`timed_product`) and p.q: with `reproducible` an exact sum at the predicted
    /// scale `s_pq`, made chunk by chunk in the product's loop (`fixed::dot_chunk`, in L1,
    /// which vectorises) and redone in a pass of its own where the global bound shows the
    /// prediction unfit; `s_pq` becomes the next iteration's prediction. Otherwise f64 chunk
    /// partials in chunk order. Collective.
    fn product_and_pq(
        &self,
        p: &mut [f64],
        q: &mut [f64],
        st: &mut CgStats,
        refresh: &mut impl FnMut(&mut [f64]),
        s_pq: &mut f64,
    ) -> f64 {
        let System {
            a,
            comm,
            n_bound,
            reproducible,
            ..
        } = *self.sys;
        let (n, bits, scale) = (a.nrows(), self.bits, *s_pq);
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

    /// x += alpha p, r -= alpha q (`x` its rows only), chunk by chunk, each chunk's parts of
    /// |r|^2, r.D^-1 r and s = P^T r made while it is in L1 (at the scales `sc` with
    /// `reproducible`). Returns the parts in chunk order.
    fn update(
        &self,
        alpha: f64,
        x: &mut [f64],
        r: &mut [f64],
        p: &[f64],
        q: &[f64],
        sc: &Scales,
    ) -> Vec<UpdatePart> {
        let (inv_d, coarse, reproducible) = (self.inv_d, self.coarse, self.sys.reproducible);
        let (s_r, s_s) = (sc.r, sc.s);
        x.par_chunks_mut(CH)
            .zip(r.par_chunks_mut(CH))
            .enumerate()
            .map(|(c, (xc, rc))| {
                let i0 = c * CH;
                let (pc, qc) = (&p[i0..i0 + xc.len()], &q[i0..i0 + xc.len()]);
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
            .collect()
    }

    /// The global `Sums` of the updated r from the chunks' `parts` (`update`). Collective.
    fn reduce(&self, parts: &[UpdatePart], r: &[f64], sc: &mut Scales) -> Sums {
        if self.sys.reproducible {
            return self.reduce_fixed(parts, r, sc);
        }
        let comm = self.sys.comm;
        let [rr, rd] = comm.sum_n(
            parts
                .iter()
                .fold([0.0; 2], |a, b| [a[0] + b.2[0], a[1] + b.2[1]]),
        );
        let s = self.coarse.reduce_f64(parts.iter().map(|p| &p.4), comm);
        Sums { rr, rd, s }
    }

    /// `reduce` with `reproducible`: the norms and the restriction in one reduction where
    /// the global bounds show the predicted scales `sc` fit, each unfit one redone in a pass
    /// of its own at the right scale otherwise; `sc` becomes the next iteration's prediction.
    fn reduce_fixed(&self, parts: &[UpdatePart], rs: &[f64], sc: &mut Scales) -> Sums {
        let System { comm, n_bound, .. } = *self.sys;
        let (n, bits, inv_d, coarse) = (rs.len(), self.bits, self.inv_d, self.coarse);
        let (s_r, s_s) = (sc.r, sc.s);
        let (m, acc) = parts.iter().fold(([0.0; 2], [0i128; 2]), |a, b| {
            (fixed::max(a.0, b.0), fixed::add(a.1, b.1))
        });
        let m = comm.max_n(m);
        let mr = root(m[0]);
        let fits_r = fixed::scale_fits(s_r[0], m[0], bits) && fixed::scale_fits(s_r[1], m[1], bits);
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
                self.restrict_exact(rs, mr).as_slice().to_vec()
            };
            let mut out = vec![rr, rd];
            out.extend(s);
            out
        };
        sc.r = m.map(|v| fixed::scale_for(v, bits, HEADROOM));
        sc.s = fixed::scale_for(mr, bits, HEADROOM);
        Sums {
            rr: out[0],
            rd: out[1],
            s: DVector::from_column_slice(&out[2..]),
        }
    }

    /// The next search direction p = z + beta p, z = D^-1 r + P A_c^-1 s from `cz` =
    /// A_c^-1 s (Jacobi's z = D^-1 r without a coarse space).
    fn next_direction(&self, beta: f64, rs: &[f64], cz: &DVector<f64>, p: &mut [f64]) {
        let (inv_d, coarse) = (self.inv_d, self.coarse);
        p[..rs.len()]
            .par_chunks_mut(CH)
            .enumerate()
            .for_each(|(c, pc)| {
                let i0 = c * CH;
                let (dc, rc) = (&inv_d[i0..i0 + pc.len()], &rs[i0..i0 + pc.len()]);
                if coarse.is_empty() {
                    // Jacobi: a loop over slices, which vectorises.
                    for ((pk, di), ri) in pc.iter_mut().zip(dc).zip(rc) {
                        *pk = di * ri + beta * *pk;
                    }
                } else {
                    for (k, pk) in pc.iter_mut().enumerate() {
                        *pk = coarse.plus(cz, i0 + k, dc[k] * rc[k]) + beta * *pk;
                    }
                }
            });
    }
}
