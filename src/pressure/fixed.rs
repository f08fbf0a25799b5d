//! Reproducible sums: the same bits on any number of ranks and threads.
//!
//! Each term is multiplied by a power of two (the scale), cut exactly into an integer part
//! and a 48-bit fraction, and the parts are added as integers (two i64 per chunk of at most
//! SUM_CHUNK terms, then i128); integer addition does not depend on order. The rank partials travel as three 40-bit words each, so their sum over ranks is
//! exact too (up to 2^23 ranks). The scale comes from a global bound of the terms'
//! magnitude, so that even `n_bound` terms of that size fit: the largest term maps below
//! 2^(50 - bits), bits = log2(n_bound). The rounding error is then at most about
//! n_bound^2 2^-98 of the largest term, below that of an ordinary f64 sum for up to 2^30
//! terms (2^-38 of the largest term at 10^9 terms). A non-finite term makes the sum NaN (its magnitude counts as infinite).

use rayon::prelude::*;

use super::SUM_CHUNK;
use crate::comm::Reduce;

/// Fraction bits kept below the integer part of a scaled term, and 2^FRAC_BITS. With 48
/// bits, the fractions of SUM_CHUNK = 4096 terms add up below 2^60 in one i64.
const FRAC_BITS: i32 = 48;
const FRAC: f64 = (1u64 << FRAC_BITS) as f64;
/// Scaled terms stay below 2^(TOP - bits): below 2^50, so that rounding to an integer by
/// adding and subtracting 1.5 2^52 is exact, and n_bound of them sum below 2^50.
const TOP: i32 = 50;
/// Word size of the cross-rank reduction.
const WORD: i32 = 40;

/// The bound of a run of terms' magnitudes, without branches: a NaN or infinite term makes
/// it infinite (kept apart in `bad`, since `f64::max` ignores NaN), so the sum becomes NaN.
#[derive(Debug, Clone, Copy, Default)]
pub struct Bound {
    m: f64,
    bad: f64,
}

impl Bound {
    #[inline(always)]
    pub fn add(&mut self, t: f64) {
        self.m = self.m.max(t.abs());
        self.bad += t * 0.0;
    }

    #[inline]
    pub fn get(self) -> f64 {
        if self.bad.is_nan() {
            f64::INFINITY
        } else {
            self.m
        }
    }
}

/// ceil(log2(n_bound + 1)).
pub fn bits_for(n_bound: u64) -> i32 {
    64 - n_bound.max(1).leading_zeros() as i32
}

/// The scale for terms bounded by `max_abs`, with `headroom` spare bits (the bound may grow
/// by 2^headroom before the sum overflows); 0 for a zero or non-finite bound.
pub fn scale_for(max_abs: f64, bits: i32, headroom: i32) -> f64 {
    if max_abs > 0.0 && max_abs.is_finite() {
        let e = max_abs.log2().floor() as i32 + 1;
        2f64.powi((TOP - bits - headroom - e).clamp(-1000, 1000))
    } else {
        0.0
    }
}

/// Whether `scale` (chosen earlier, from another bound) still suits terms bounded by
/// `max_abs`: no overflow, and at most 16 bits of precision given away.
pub fn scale_fits(scale: f64, max_abs: f64, bits: i32) -> bool {
    if scale == 0.0 || !max_abs.is_finite() {
        return false;
    }
    let top = 2f64.powi(TOP - bits);
    let a = max_abs * scale;
    a < top && (max_abs == 0.0 || a >= top * 2f64.powi(-16))
}

/// A fixed-point accumulator for at most SUM_CHUNK terms: integer parts and fractions
/// (FRAC_BITS bits, cut toward zero) in two i64. The integer part is split off in floating
/// point ((a + 1.5 2^52) - 1.5 2^52 rounds |a| < 2^51 to the nearest integer, exactly), so
/// the two conversions to integers do not wait on each other, and `a - h` is exact.
#[derive(Debug, Clone, Copy, Default)]
pub struct Acc {
    hi: i64,
    lo: i64,
}

impl Acc {
    /// Adds a (|a| < 2^50).
    #[inline(always)]
    pub fn add(&mut self, a: f64) {
        const ROUND: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52
        let h = (a + ROUND) - ROUND;
        self.hi += h as i64;
        self.lo += ((a - h) * FRAC) as i64;
    }

    /// The sum as a fixed-point i128 with FRAC_BITS fraction bits.
    #[inline]
    pub fn value(self) -> i128 {
        ((self.hi as i128) << FRAC_BITS) + self.lo as i128
    }
}

/// Sums the rank partials exactly and converts back: sum / scale, NaN for a zero scale
/// with a non-finite bound, 0 for a zero bound. Collective.
pub fn reduce<const K: usize, R: Reduce>(
    local: [i128; K],
    scale: [f64; K],
    max_abs: [f64; K],
    comm: &R,
) -> [f64; K] {
    let mask = (1i128 << WORD) - 1;
    let mut buf = [0i64; 12];
    for k in 0..K {
        let v = local[k];
        buf[3 * k] = (v & mask) as i64;
        buf[3 * k + 1] = ((v >> WORD) & mask) as i64;
        buf[3 * k + 2] = (v >> (2 * WORD)) as i64;
    }
    let red = comm.sum_i64_n(buf);
    let mut out = [0.0; K];
    for k in 0..K {
        if scale[k] == 0.0 {
            out[k] = if max_abs[k].is_finite() {
                0.0
            } else {
                f64::NAN
            };
            continue;
        }
        let total = red[3 * k] as i128
            + ((red[3 * k + 1] as i128) << WORD)
            + ((red[3 * k + 2] as i128) << (2 * WORD));
        out[k] = total as f64 / FRAC / scale[k];
    }
    out
}

/// Reproducible global sums of K quantities (K <= 4) over i in 0..n, given the global
/// bounds `max_abs` of the terms' magnitudes: one pass over the terms. Collective.
pub fn exact_sums<const K: usize, R: Reduce>(
    n: usize,
    n_bound: u64,
    max_abs: [f64; K],
    comm: &R,
    term: impl Fn(usize) -> [f64; K] + Sync,
) -> [f64; K] {
    let bits = bits_for(n_bound);
    let scale = max_abs.map(|m| scale_for(m, bits, 0));
    let local = (0..n.div_ceil(SUM_CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut acc = [Acc::default(); K];
            for i in c * SUM_CHUNK..((c + 1) * SUM_CHUNK).min(n) {
                let t = term(i);
                for k in 0..K {
                    acc[k].add(t[k] * scale[k]);
                }
            }
            acc.map(Acc::value)
        })
        .reduce(|| [0i128; K], add);
    reduce(local, scale, max_abs, comm)
}

/// Element-wise sum of fixed-point partials.
#[inline]
pub fn add<const K: usize>(a: [i128; K], b: [i128; K]) -> [i128; K] {
    let mut o = a;
    for k in 0..K {
        o[k] += b[k];
    }
    o
}

/// Element-wise maximum of magnitude bounds.
#[inline]
pub fn max<const K: usize>(a: [f64; K], b: [f64; K]) -> [f64; K] {
    let mut o = a;
    for k in 0..K {
        o[k] = o[k].max(b[k]);
    }
    o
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

    #[test]
    fn a_nan_term_makes_the_sum_nan() {
        let t = [1.0, f64::NAN, 2.0];
        let mut b = Bound::default();
        t.iter().for_each(|&x| b.add(x));
        let m = b.get();
        assert_eq!(m, f64::INFINITY);
        let comm = Comm::serial();
        let s = exact_sums(3, 3, [m], &comm, |i| [t[i]]);
        assert!(s[0].is_nan());
    }

    #[test]
    fn negative_sums_and_words_round_trip() {
        let t: Vec<f64> = (0..5000).map(|i| -1.5e-3 * (i as f64 + 0.25)).collect();
        let m = t.iter().fold(0.0f64, |m, &x| m.max(x.abs()));
        let comm = Comm::serial();
        let s = exact_sums(t.len(), 1 << 20, [m], &comm, |i| [t[i]]);
        let naive: f64 = t.iter().sum();
        assert!(
            (s[0] - naive).abs() <= 1e-12 * naive.abs(),
            "{} {}",
            s[0],
            naive
        );
    }
}
