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

/// Largest input file Mason reads (plans, part libraries, settings), bytes: a plan of the
/// 1,000 parts [`MAX_PARTS`] allows takes about 200 KB. Read with this cap, `/dev/zero` or a
/// 100 MB plan is refused after 16 MiB instead of filling the memory.
pub const MAX_INPUT_FILE_BYTES: u64 = 16 << 20;

/// A text file read whole, refused past [`MAX_INPUT_FILE_BYTES`] (before more is read) or when it
/// is not UTF-8.
pub fn read_input_file(path: &std::path::Path) -> std::io::Result<String> {
    use std::io::Read;
    let mut bytes = Vec::new();
    std::fs::File::open(path)?.take(MAX_INPUT_FILE_BYTES + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > MAX_INPUT_FILE_BYTES {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("over {} MiB: input files are read up to that size", MAX_INPUT_FILE_BYTES >> 20),
        ));
    }
    String::from_utf8(bytes)
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, format!("not UTF-8 text: {e}")))
}

/// How far a value lies outside a range, as an error's wording: `None` when inside.
pub fn out_of_range(value: f32, range: &RangeInclusive<f32>, unit: &str) -> Option<String> {
    (!range.contains(&value)).then(|| format!("{value}: expected {} to {} {unit}", range.start(), range.end()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn input_files_are_read_up_to_the_cap_and_refused_past_it() {
        let dir = tempfile::tempdir().unwrap();
        let small = dir.path().join("small.toml");
        std::fs::write(&small, "a = 1\n").unwrap();
        assert_eq!(read_input_file(&small).unwrap(), "a = 1\n");
        let big = dir.path().join("big.json");
        std::fs::write(&big, vec![b' '; MAX_INPUT_FILE_BYTES as usize + 1]).unwrap();
        assert!(read_input_file(&big).unwrap_err().to_string().contains("over 16 MiB"));
        // An endless file stops at the cap.
        assert!(read_input_file(std::path::Path::new("/dev/zero")).unwrap_err().to_string().contains("over 16 MiB"));
        std::fs::write(&small, [0xff, 0xfe]).unwrap();
        assert!(read_input_file(&small).unwrap_err().to_string().contains("not UTF-8"));
    }

    #[test]
    fn out_of_range_names_the_range_and_rejects_nan() {
        assert_eq!(out_of_range(500.0, &DENSITY_KG_M3, "kg/m³"), None);
        let problem = out_of_range(1e30, &DENSITY_KG_M3, "kg/m³").unwrap();
        assert!(problem.ends_with(": expected 10 to 25000 kg/m³"), "{problem}");
        assert!(out_of_range(f32::NAN, &FRICTION, "").is_some());
    }
}
