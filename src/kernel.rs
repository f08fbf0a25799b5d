//! The MPS weight function (seed eq. 3).

/// w(r) = r_e / r - 1 for r < r_e, 0 otherwise.
#[inline(always)]
pub fn weight(r: f64, re: f64) -> f64 {
    if r < re && r > 0.0 {
        re / r - 1.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn weight_is_zero_at_and_beyond_support() {
        assert_eq!(weight(2.1, 2.1), 0.0);
        assert_eq!(weight(3.0, 2.1), 0.0);
        assert!((weight(1.0, 2.1) - 1.1).abs() < 1e-15);
    }
}
