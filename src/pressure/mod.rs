//! The pressure step: the Poisson equation's matrix (`ppe`), its solver (`cg`), the
//! preconditioner (`precond`) and the pressure gradient that corrects the velocity
//! (`gradient`). Each sits behind a small enum selected from the case file.

pub mod cg;
pub mod gradient;
pub mod ppe;
pub mod precond;

pub use cg::{solve, CgStats};
pub use gradient::GradientScheme;
pub use ppe::{CsrMatrix, PpeParams};
pub use precond::Preconditioner;

use rayon::prelude::*;

use crate::error::CaseError;

/// Source term of the pressure Poisson equation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SourceScheme {
    /// Tanaka & Masunaga (2010): (1 - gamma) div(u*) / dt - gamma / dt^2 (n* / n0 - 1).
    Mixed,
    /// Koshizuka & Oka (1996) number density only, relaxed: -gamma / dt^2 (n* / n0 - 1).
    Pnd,
}

impl SourceScheme {
    pub fn from_name(name: &str) -> Result<SourceScheme, CaseError> {
        match name {
            "mixed" => Ok(SourceScheme::Mixed),
            "pnd" => Ok(SourceScheme::Pnd),
            other => Err(CaseError::Invalid {
                key: "pressure.source".into(),
                msg: format!("unknown PPE source \"{other}\"; available: \"mixed\", \"pnd\""),
            }),
        }
    }

    /// (divergence weight, number-density weight) for the given gamma.
    pub fn weights(self, gamma: f64) -> (f64, f64) {
        match self {
            SourceScheme::Mixed => (1.0 - gamma, gamma),
            SourceScheme::Pnd => (0.0, gamma),
        }
    }
}

/// Fixed-size chunks for deterministic parallel sums: the partial sums are combined in chunk
/// order, so the result does not depend on the number of threads.
pub const SUM_CHUNK: usize = 4096;

/// Deterministic parallel sum of f(i) over 0..n.
pub fn det_sum(n: usize, f: impl Fn(usize) -> f64 + Sync) -> f64 {
    let nchunk = n.div_ceil(SUM_CHUNK);
    if nchunk <= 1 {
        return (0..n).map(f).sum();
    }
    let parts: Vec<f64> = (0..nchunk)
        .into_par_iter()
        .map(|c| {
            let lo = c * SUM_CHUNK;
            let hi = (lo + SUM_CHUNK).min(n);
            (lo..hi).map(&f).sum::<f64>()
        })
        .collect();
    parts.iter().sum()
}

/// Fraction bits kept below the integer part of a scaled term.
const FRAC_BITS: i32 = 52;

/// a (|a| < 2^61) as a fixed-point integer with FRAC_BITS fraction bits, cut toward zero.
/// Casts instead of `f64::trunc`, which is a libm call on baseline x86-64: the cast is one
/// instruction, `hi as f64` is exact (the value came from an f64) and so is `a - hi`.
#[inline(always)]
fn to_fixed(a: f64, frac: f64) -> i128 {
    let hi = a as i64;
    let lo = ((a - hi as f64) * frac) as i64;
    ((hi as i128) << FRAC_BITS) + lo as i128
}

/// Reproducible global sums of K quantities: the same value on any number of ranks and
/// threads, bit for bit. Each term is scaled by a power of two chosen from the global
/// maximum `max_abs[k]` of its magnitude (so that even `n_bound` terms of that size fit in
/// 61 + 52 bits), cut into an integer and a 52-bit fraction part exactly, and summed as
/// integers, whose addition does not depend on order. The rounding error is at most
/// n_bound^2 2^-113 max_abs, below that of an ordinary f64 sum for up to 2^30 terms.
pub fn exact_sums<const K: usize, R: crate::comm::Reduce>(
    n: usize,
    n_bound: u64,
    max_abs: [f64; K],
    comm: &R,
    term: impl Fn(usize) -> [f64; K] + Sync,
) -> [f64; K] {
    let bits = 64 - (n_bound.max(1)).leading_zeros() as i32; // ceil(log2(n_bound + 1))
    let mut scale = [0.0f64; K];
    for k in 0..K {
        if max_abs[k] > 0.0 && max_abs[k].is_finite() {
            // max_abs * scale < 2^(61 - bits)
            let e = max_abs[k].log2().floor() as i32 + 1;
            scale[k] = 2f64.powi((61 - bits - e).clamp(-1000, 1000));
        }
    }
    let frac = 2f64.powi(FRAC_BITS);
    let nchunk = n.div_ceil(SUM_CHUNK);
    let parts: Vec<[i128; K]> = (0..nchunk)
        .into_par_iter()
        .map(|c| {
            let mut acc = [0i128; K];
            for i in c * SUM_CHUNK..((c + 1) * SUM_CHUNK).min(n) {
                let t = term(i);
                for k in 0..K {
                    acc[k] += to_fixed(t[k] * scale[k], frac);
                }
            }
            acc
        })
        .collect();
    let mut local = [0i128; K];
    for p in &parts {
        for k in 0..K {
            local[k] += p[k];
        }
    }
    // Two i64 words per quantity: the high part and a non-negative 52-bit low part.
    let mut words = [[0i64; 2]; K];
    let m = 1i128 << FRAC_BITS;
    for k in 0..K {
        words[k] = [local[k].div_euclid(m) as i64, local[k].rem_euclid(m) as i64];
    }
    let flat: Vec<i64> = words.iter().flatten().copied().collect();
    let mut out = [0.0; K];
    // K <= 4 here: reduce through a fixed-size array.
    let mut buf = [0i64; 8];
    buf[..2 * K].copy_from_slice(&flat);
    let red = comm.sum_i64_n(buf);
    for k in 0..K {
        if scale[k] == 0.0 {
            out[k] = if max_abs[k].is_finite() {
                0.0
            } else {
                f64::NAN
            };
            continue;
        }
        let total = ((red[2 * k] as i128) << FRAC_BITS) + red[2 * k + 1] as i128;
        out[k] = total as f64 / frac / scale[k];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::comm::Comm;

    #[test]
    fn exact_sums_do_not_depend_on_order() {
        let n = 20_000;
        let t: Vec<f64> = (0..n)
            .map(|i| ((i as f64) * 0.37).sin() * 10f64.powi((i % 7) as i32 - 3))
            .collect();
        let mut rev = t.clone();
        rev.reverse();
        let max = t.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let comm = Comm::serial();
        let a = exact_sums(n, n as u64, [max], &comm, |i| [t[i]]);
        let b = exact_sums(n, n as u64, [max], &comm, |i| [rev[i]]);
        assert_eq!(a[0].to_bits(), b[0].to_bits());
        let naive: f64 = t.iter().sum();
        assert!((a[0] - naive).abs() <= 1e-12 * t.iter().map(|x| x.abs()).sum::<f64>());
    }
}
