//! Preconditioned conjugate gradient on the assembled PPE, warm-started from the previous
//! pressure. Dot products are sums of fixed-size chunk partials combined in chunk order
//! (deterministic for any thread count), then reduced over ranks.

use std::time::Instant;

use rayon::prelude::*;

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
}

/// Work vectors kept between solves.
#[derive(Debug, Clone, Default)]
pub struct CgWork {
    r: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
    inv_d: Vec<f64>,
}

fn ordered_sum(parts: Vec<f64>) -> f64 {
    parts.iter().sum()
}

/// Solves A x = b to the relative residual `tol`; x holds the initial guess on entry.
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
) -> CgStats {
    let n = a.nrows();
    let mut st = CgStats::default();
    ws.r.resize(n, 0.0);
    ws.p.resize(n, 0.0);
    ws.q.resize(n, 0.0);
    match pre {
        Preconditioner::Jacobi => {
            ws.inv_d.clear();
            ws.inv_d.extend(a.diag.iter().map(|d| 1.0 / d));
        }
    }
    let CgWork { r, p, q, inv_d } = ws;
    let inv_d: &[f64] = inv_d;

    // r = b - A x, p = M^-1 r; partials of |b|^2, |r|^2, r.z.
    let xs: &[f64] = x;
    let parts: Vec<[f64; 3]> = r
        .par_chunks_mut(CH)
        .zip(p.par_chunks_mut(CH))
        .enumerate()
        .map(|(c, (rc, pc))| {
            let mut s = [0.0; 3];
            for k in 0..rc.len() {
                let i = c * CH + k;
                let ri = b[i] - a.row_times(i, xs);
                rc[k] = ri;
                pc[k] = inv_d[i] * ri;
                s[0] += b[i] * b[i];
                s[1] += ri * ri;
                s[2] += ri * pc[k];
            }
            s
        })
        .collect();
    let mut s = [0.0; 3];
    for q in &parts {
        for k in 0..3 {
            s[k] += q[k];
        }
    }
    let [bb, rr0, rz0] = comm.sum_n(s);
    if bb == 0.0 {
        x.iter_mut().for_each(|v| *v = 0.0);
        st.converged = true;
        return st;
    }
    let bnorm = bb.sqrt();
    st.residual = rr0.sqrt() / bnorm;
    if st.residual < tol {
        st.converged = true;
        return st;
    }
    let mut rz = rz0;
    let bytes = a.matvec_bytes() as f64;
    for it in 1..=max_iter {
        // q = A p, p.q
        let t0 = Instant::now();
        let ps: &[f64] = p;
        let pq = ordered_sum(
            q.par_chunks_mut(CH)
                .enumerate()
                .map(|(c, qc)| {
                    let mut s = 0.0;
                    for (k, qk) in qc.iter_mut().enumerate() {
                        let i = c * CH + k;
                        *qk = a.row_times(i, ps);
                        s += ps[i] * *qk;
                    }
                    s
                })
                .collect(),
        );
        st.matvec_seconds += t0.elapsed().as_secs_f64();
        st.matvec_bytes += bytes;
        let pq = comm.sum(pq);
        let alpha = rz / pq;
        // x += alpha p, r -= alpha q; partials of |r|^2 and r.z
        let qs: &[f64] = q;
        let parts: Vec<[f64; 2]> = x
            .par_chunks_mut(CH)
            .zip(r.par_chunks_mut(CH))
            .enumerate()
            .map(|(c, (xc, rc))| {
                let mut s = [0.0; 2];
                for k in 0..xc.len() {
                    let i = c * CH + k;
                    xc[k] += alpha * ps[i];
                    let ri = rc[k] - alpha * qs[i];
                    rc[k] = ri;
                    s[0] += ri * ri;
                    s[1] += ri * ri * inv_d[i];
                }
                s
            })
            .collect();
        let mut s = [0.0; 2];
        for q in &parts {
            s[0] += q[0];
            s[1] += q[1];
        }
        let [rr, rz_new] = comm.sum_n(s);
        st.iterations = it;
        st.residual = rr.sqrt() / bnorm;
        if st.residual < tol {
            st.converged = true;
            return st;
        }
        if !st.residual.is_finite() {
            return st;
        }
        let beta = rz_new / rz;
        rz = rz_new;
        let rs: &[f64] = r;
        p.par_chunks_mut(CH).enumerate().for_each(|(c, pc)| {
            for (k, pk) in pc.iter_mut().enumerate() {
                let i = c * CH + k;
                *pk = inv_d[i] * rs[i] + beta * *pk;
            }
        });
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
        );
        assert_eq!(st2.iterations, 0);
    }
}
