//! Reproducible sums: the same bits on any number of ranks and threads.
//!
//! Each term is multiplied by a power of two (the scale), split exactly into an integer part
//! and a fraction, the fraction rounded to 48 bits, and the parts are added as integers (two i64 per chunk of at most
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

/// The bound of a run of terms' magnitudes, without branches: the maximum of the terms'
/// absolute values compared as bit patterns (for non-negative floats the integer order is the
/// numeric order, and every NaN pattern lies above infinity's), so a NaN or infinite term
/// makes the bound infinite and the sum NaN. An integer maximum is a one-cycle chain where a
/// floating-point one is four, and it needs no separate NaN test.
#[derive(Debug, Clone, Copy, Default)]
pub struct Bound {
    bits: u64,
}

impl Bound {
    #[inline(always)]
    pub fn add(&mut self, t: f64) {
        self.bits = self.bits.max(t.to_bits() & !(1u64 << 63));
    }

    #[inline]
    pub fn get(self) -> f64 {
        let m = f64::from_bits(self.bits);
        if m.is_nan() {
            f64::INFINITY
        } else {
            m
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
/// (FRAC_BITS bits, rounded to nearest) in two i64. Both are rounded to integers without a
/// conversion instruction: for |a| < 2^51, s = a + 1.5 2^52 lies in [2^52, 2^53), where the
/// spacing of doubles is 1, so s is a rounded to the nearest integer plus 1.5 2^52, and its
/// bit pattern is that integer plus the pattern of 1.5 2^52. `a - (s - 1.5 2^52)` is exact,
/// and so is its product with 2^FRAC_BITS (|.| <= 2^47), which is rounded the same way.
#[derive(Debug, Clone, Copy, Default)]
pub struct Acc {
    hi: i64,
    lo: i64,
}

/// 1.5 2^52 and its bit pattern.
const ROUND: f64 = 6_755_399_441_055_744.0;
const ROUND_BITS: i64 = 0x4338_0000_0000_0000;

impl Acc {
    /// Adds a (|a| < 2^50).
    #[inline(always)]
    pub fn add(&mut self, a: f64) {
        let s = a + ROUND;
        self.hi += s.to_bits() as i64 - ROUND_BITS;
        let f = (a - (s - ROUND)) * FRAC + ROUND;
        self.lo += f.to_bits() as i64 - ROUND_BITS;
    }

    /// The sum as a fixed-point i128 with FRAC_BITS fraction bits.
    #[inline]
    pub fn value(self) -> i128 {
        ((self.hi as i128) << FRAC_BITS) + self.lo as i128
    }
}

/// The bound and fixed-point sum of x[i] y[i] over one chunk (at most SUM_CHUNK terms), at
/// `scale`. A loop of streaming loads with no gathers, written so that the compiler
/// vectorises it; the result is the same as `Bound::add` and `Acc::add` term by term.
#[inline]
pub fn dot_chunk(x: &[f64], y: &[f64], scale: f64) -> (Bound, Acc) {
    let mut m = Bound::default();
    let mut acc = Acc::default();
    for (a, b) in x.iter().zip(y) {
        let t = a * b;
        m.add(t);
        acc.add(t * scale);
    }
    (m, acc)
}

/// The bounds and fixed-point sums of r[i]^2 and r[i]^2 w[i] over one chunk, at `scale`
/// (vectorised like `dot_chunk`).
#[inline]
pub fn norm_chunk(r: &[f64], w: &[f64], scale: [f64; 2]) -> ([Bound; 2], [Acc; 2]) {
    let (mut m0, mut m1) = (Bound::default(), Bound::default());
    let (mut a0, mut a1) = (Acc::default(), Acc::default());
    for (ri, wi) in r.iter().zip(w) {
        let r2 = ri * ri;
        let t1 = r2 * wi;
        m0.add(r2);
        m1.add(t1);
        a0.add(r2 * scale[0]);
        a1.add(t1 * scale[1]);
    }
    ([m0, m1], [a0, a1])
}

/// Sums the rank partials exactly and converts back: sum / scale, NaN for a zero scale
/// with a non-finite bound, 0 for a zero bound. Collective.
pub fn reduce<const K: usize, R: Reduce>(
    local: [i128; K],
    scale: [f64; K],
    max_abs: [f64; K],
    comm: &R,
) -> [f64; K] {
    let v = reduce_vec(&local, |k| (scale[k], max_abs[k]), comm);
    let mut out = [0.0; K];
    out.copy_from_slice(&v);
    out
}

/// One term's fixed-point value at its scale (`t` already multiplied by the scale,
/// |t| < 2^50): the value `Acc::add` would accumulate for it.
#[inline]
pub fn to_fixed(t: f64) -> i128 {
    let mut a = Acc::default();
    a.add(t);
    a.value()
}

/// A fixed-point sum back in floating point: v / 2^FRAC_BITS / scale.
#[inline]
pub fn from_fixed(v: i128, scale: f64) -> f64 {
    v as f64 / FRAC / scale
}

/// `reduce` for a vector of sums of any length: entry k at the scale and with the global
/// bound `scale_of(k)` returns (0 for a zero scale, NaN where the bound is not finite).
/// Collective (one reduction of three words per entry).
pub fn reduce_vec<R: Reduce>(
    local: &[i128],
    scale_of: impl Fn(usize) -> (f64, f64),
    comm: &R,
) -> Vec<f64> {
    let mask = (1i128 << WORD) - 1;
    let mut buf = Vec::with_capacity(3 * local.len());
    for &v in local {
        buf.push((v & mask) as i64);
        buf.push(((v >> WORD) & mask) as i64);
        buf.push((v >> (2 * WORD)) as i64);
    }
    let red = comm.sum_i64_vec(&buf);
    (0..local.len())
        .map(|k| {
            let (scale, max_abs) = scale_of(k);
            if scale == 0.0 {
                return if max_abs.is_finite() { 0.0 } else { f64::NAN };
            }
            let total = red[3 * k] as i128
                + ((red[3 * k + 1] as i128) << WORD)
                + ((red[3 * k + 2] as i128) << (2 * WORD));
            from_fixed(total, scale)
        })
        .collect()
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
    fn terms_on_the_fixed_point_grid_are_summed_exactly() {
        // a = v 2^-48 with |v| < 2^49 and at most 42 significant bits is exact in f64; the
        // accumulator must return sum v exactly, for either sign.
        let mut acc = Acc::default();
        let mut want: i128 = 0;
        let mut k: i64 = 0x1234_5678_9abc;
        for i in 0..SUM_CHUNK {
            k = k
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let v = (k >> 14) & !0x7f; // |v| < 2^49, low 7 bits clear: 42 significant bits
            let v = if i % 3 == 0 { -v } else { v };
            want += v as i128;
            acc.add(v as f64 / FRAC);
        }
        assert_eq!(acc.value(), want);
        // Below the grid, a term is rounded to the nearest 2^-48 (0.25 -> 0, 0.75 -> 1).
        let mut acc = Acc::default();
        acc.add(0.25 / FRAC);
        acc.add(0.75 / FRAC);
        acc.add(-3.75 / FRAC);
        assert_eq!(acc.value(), -3);
    }

    #[test]
    fn the_bound_is_the_largest_magnitude_and_infinite_for_an_infinite_term() {
        let mut b = Bound::default();
        [0.5, -3.0, 2.0, -0.0].iter().for_each(|&x| b.add(x));
        assert_eq!(b.get(), 3.0);
        b.add(f64::NEG_INFINITY);
        assert_eq!(b.get(), f64::INFINITY);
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
    fn chunk_sums_match_the_term_by_term_accumulators() {
        let n = 3001;
        let x: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.71).sin() * 1e3).collect();
        let y: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.13).cos() - 0.2).collect();
        let w: Vec<f64> = (0..n).map(|i| 1.0 / (1.0 + i as f64)).collect();
        let bits = bits_for(n as u64);
        let (s0, s1) = (scale_for(1e3, bits, 4), scale_for(1e6, bits, 4));
        let (mut m, mut acc) = (Bound::default(), Acc::default());
        let (mut mr, mut ar) = ([Bound::default(); 2], [Acc::default(); 2]);
        for i in 0..n {
            let t = x[i] * y[i];
            m.add(t);
            acc.add(t * s0);
            let r2 = x[i] * x[i];
            mr[0].add(r2);
            mr[1].add(r2 * w[i]);
            ar[0].add(r2 * s1);
            ar[1].add(r2 * w[i] * s1);
        }
        let (m2, acc2) = dot_chunk(&x, &y, s0);
        assert_eq!((m2.get(), acc2.value()), (m.get(), acc.value()));
        let (mr2, ar2) = norm_chunk(&x, &w, [s1, s1]);
        assert_eq!(mr2.map(Bound::get), mr.map(Bound::get));
        assert_eq!(ar2.map(Acc::value), ar.map(Acc::value));
        assert_ne!(acc.value(), 0);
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
