//! Order statistics of measured values (times, errors): the one median and percentile every
//! benchmark and summary uses, nearest rank with the rank rounded, `v[round((n − 1)·q)]` (the
//! median of an even count is the upper middle value, `v[n / 2]`).

use serde::Serialize;

/// The `q`-quantile (0 ≤ q ≤ 1) of values sorted ascending, nearest rank; `None` when empty.
pub fn quantile_sorted(sorted: &[f64], q: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    let rank = ((last as f64 * q.clamp(0.0, 1.0)).round() as usize).min(last);
    Some(sorted[rank])
}

/// The median of `v` (sorted here, NaN last); NaN when empty.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    quantile_sorted(&v, 0.5).unwrap_or(f64::NAN)
}

/// Median and 95th percentile of values, and how many there were.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Percentiles {
    /// How many values.
    pub count: usize,
    /// Median.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
}

impl Percentiles {
    /// Of the values `v` (nearest rank; 0 for both when empty).
    pub fn of(mut v: Vec<f64>) -> Self {
        v.sort_by(f64::total_cmp);
        let at = |q: f64| quantile_sorted(&v, q).unwrap_or(0.0);
        Self {
            count: v.len(),
            median: at(0.5),
            p95: at(0.95),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_against_a_plain_reading() {
        // Odd and even counts: the median is v[n / 2], as the benches read it before.
        for n in 1..40usize {
            let v: Vec<f64> = (0..n).map(|i| i as f64).collect();
            assert_eq!(quantile_sorted(&v, 0.5), Some(v[n / 2]));
            assert_eq!(quantile_sorted(&v, 0.0), Some(0.0));
            assert_eq!(quantile_sorted(&v, 1.0), Some((n - 1) as f64));
            let p95 = ((n - 1) as f64 * 0.95).round() as usize;
            assert_eq!(quantile_sorted(&v, 0.95), Some(v[p95]));
        }
        assert_eq!(quantile_sorted(&[], 0.5), None);
        assert!(median(Vec::new()).is_nan());
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
    }

    #[test]
    fn percentiles_of_unsorted_values() {
        let p = Percentiles::of((0..100).rev().map(f64::from).collect());
        assert_eq!((p.count, p.median, p.p95), (100, 50.0, 94.0));
        assert_eq!(Percentiles::of(Vec::new()), Percentiles::default());
    }
}
