//! The few order and moment statistics the stages share, each written once.
//!
//! The quantile rule is the one `docs/architecture.md` §1 documents for the database's
//! normalisation: linear interpolation between order statistics at position (n − 1)·q (numpy's
//! default), NaN for no data. (The GeMAPS percentile functionals keep openSMILE's own arithmetic,
//! `gemaps::functionals::percentile`, whose last bits differ.)

/// The `q`-quantile (q in 0–1) of ascending, finite `sorted` values; NaN when there are none.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let h = (n - 1) as f64 * q.clamp(0.0, 1.0);
            let lo = h.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
        }
    }
}

/// Mean and population standard deviation; (0, 0) for no values.
pub fn mean_std(values: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let (sum, n) = values
        .clone()
        .fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    let count = n.max(1) as f64;
    let mean = sum / count;
    let squares = values.fold(0.0, |s, x| s + (x - mean).powi(2));
    (mean, (squares / count).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert!((quantile(&v, 0.01) - 1.04).abs() < 1e-12);
        assert!((quantile(&v, 0.99) - 4.96).abs() < 1e-12);
        assert_eq!(quantile(&v, 1.0), 5.0);
        assert_eq!(quantile(&[7.0], 0.3), 7.0);
        assert!(quantile(&[], 0.5).is_nan());
    }

    #[test]
    fn mean_and_population_spread() {
        let (m, s) = mean_std([2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0].into_iter());
        assert_eq!((m, s), (5.0, 2.0));
        assert_eq!(mean_std(std::iter::empty()), (0.0, 0.0));
    }
}
