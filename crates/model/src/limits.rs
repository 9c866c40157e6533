//! What Mason accepts, stated once. Every entry point (the CLI, the Hops server, Python) checks
//! these, so a structure one of them takes is one all of them take, and none of them can be asked
//! for unbounded work.

use std::ops::RangeInclusive;

/// Parts in one structure or plan: twice the 500-block wall of the stability benchmark. Beyond it,
/// the simulation's contact pairs (and its memory) grow past what one request should hold.
pub const MAX_PARTS: usize = 1000;

/// Simulated seconds of one stability check or `mason sim` (a wall settles in well under 10).
pub const MAX_SIMULATED_S: f32 = 600.0;

/// Worker threads a command may ask for.
pub const MAX_THREADS: usize = 256;

/// Box edge lengths, metres: a 1 mm shim to a 20 m beam.
pub const SIZE_M: RangeInclusive<f32> = 0.001..=20.0;

/// Densities, kg/m³: from foam (10) to past lead and tungsten (25,000). A value far outside leaves
/// rapier's solver with mass ratios it cannot resolve and a silently wrong verdict.
pub const DENSITY_KG_M3: RangeInclusive<f32> = 10.0..=25_000.0;

/// Coulomb friction coefficients: ice (0) to rubber on rubber (about 1.2), with margin.
pub const FRICTION: RangeInclusive<f32> = 0.0..=3.0;

/// Coordinates of a part centre, metres from the origin in any axis.
pub const MAX_COORDINATE_M: f32 = 1e4;

/// How far a value lies outside a range, as an error's wording: `None` when inside.
pub fn out_of_range(value: f32, range: &RangeInclusive<f32>, unit: &str) -> Option<String> {
    (!range.contains(&value)).then(|| format!("{value}: expected {} to {} {unit}", range.start(), range.end()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_names_the_range_and_rejects_nan() {
        assert_eq!(out_of_range(500.0, &DENSITY_KG_M3, "kg/m³"), None);
        let problem = out_of_range(1e30, &DENSITY_KG_M3, "kg/m³").unwrap();
        assert!(problem.ends_with(": expected 10 to 25000 kg/m³"), "{problem}");
        assert!(out_of_range(f32::NAN, &FRICTION, "").is_some());
    }
}
