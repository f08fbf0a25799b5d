//! Tests of the CG solvers: a tridiagonal system and a variable-density Poisson matrix.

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
    let sys = |tol| System {
        a: &m,
        b: &b,
        tol,
        max_iter: 5000,
        comm: &comm,
        n_bound: n as u64,
        reproducible: true,
    };
    let st = solve(
        &sys(1e-10),
        &mut x,
        Preconditioner::Jacobi,
        &mut ws,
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
        &sys(1e-8),
        &mut x,
        Preconditioner::Jacobi,
        &mut ws,
        &Boxes::default(),
        |_| {},
    );
    assert_eq!(st2.iterations, 0);
    // Block SSOR: the same solution in fewer iterations.
    let mut y = vec![0.0; n];
    let st3 = solve(
        &sys(1e-10),
        &mut y,
        Preconditioner::Ssor,
        &mut ws,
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
                &System {
                    a: &a,
                    b: &b,
                    tol: 1e-10,
                    max_iter: 20_000,
                    comm: &comm,
                    n_bound: n as u64,
                    reproducible: true,
                },
                &mut x,
                pre,
                &mut ws,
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
