//! The one median every report takes.

/// The upper median (the upper middle of an even count, NaNs sorted last), as `mason eval`,
/// `mason env baseline` and `mason bench` report it; NaN for no values.
pub fn upper_median(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_upper_middle_of_even_counts_and_nan_for_none() {
        assert_eq!(upper_median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(upper_median(&[4.0, 1.0, 3.0, 2.0]), 3.0);
        assert_eq!(upper_median(&[f64::NAN, 1.0, 2.0]), 2.0, "NaN sorts last");
        assert!(upper_median(&[]).is_nan());
    }
}
