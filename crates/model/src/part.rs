use std::collections::BTreeMap;

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::ModelError;

/// The id of the default part type: a 0.30 × 0.20 × 0.10 m box.
pub const DEFAULT_PART: &str = "box";

/// One type of building part: its geometry, mass and surface.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartType {
    /// Box edge lengths, x (length) × y (width) × z (height), in metres. Default 0.30 × 0.20 × 0.10.
    #[serde(deserialize_with = "crate::exact::array")]
    pub size_m: [f32; 3],
    /// Density in kg/m³; the mass follows from the volume. Default 500 (a 3 kg default box).
    pub density_kg_m3: f32,
    /// Coulomb friction coefficient of the part's surface. Default 0.8.
    #[serde(default = "default_friction")]
    pub friction: f32,
}

fn default_friction() -> f32 {
    0.8
}

impl Default for PartType {
    fn default() -> Self {
        Self { size_m: [0.30, 0.20, 0.10], density_kg_m3: 500.0, friction: default_friction() }
    }
}

impl PartType {
    /// Half edge lengths in metres.
    pub fn half_extents_m(&self) -> Vec3 {
        Vec3::from(self.size_m) * 0.5
    }

    /// Mass in kg.
    pub fn mass_kg(&self) -> f32 {
        self.size_m.iter().product::<f32>() * self.density_kg_m3
    }

    /// The 8 vertices of the box in the part's own frame (centre at the origin).
    pub fn local_vertices(&self) -> [Vec3; 8] {
        let h = self.half_extents_m();
        std::array::from_fn(|i| {
            let s = |bit: usize| if i & (1 << bit) == 0 { -1.0 } else { 1.0 };
            Vec3::new(s(0) * h.x, s(1) * h.y, s(2) * h.z)
        })
    }

    /// How far the box reaches below and above its centre when turned by `rotation`: the lowest and
    /// the highest vertex's height in the centre's frame (`(-h, h)` for a box of height `2h` upright).
    pub fn vertical_extent(&self, rotation: glam::Quat) -> (f32, f32) {
        self.local_vertices()
            .iter()
            .map(|v| (rotation * *v).z)
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), z| (lo.min(z), hi.max(z)))
    }

    /// The first field out of [`crate::limits`]' ranges, and what is wrong with it.
    pub fn problem(&self) -> Option<(&'static str, String)> {
        use crate::limits::{DENSITY_KG_M3, FRICTION, SIZE_M, out_of_range};
        if let Some(s) = self.size_m.iter().find(|s| !SIZE_M.contains(s)) {
            let (lo, hi) = (SIZE_M.start(), SIZE_M.end());
            return Some(("size_m", format!("{:?}: an edge of {s} m, expected {lo} to {hi} m each", self.size_m)));
        }
        out_of_range(self.density_kg_m3, &DENSITY_KG_M3, "kg/m³")
            .map(|p| ("density_kg_m3", p))
            .or_else(|| out_of_range(self.friction, &FRICTION, "").map(|p| ("friction", p.trim_end().to_owned())))
    }
}

/// Maps part type ids to their geometry and mass.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartLibrary {
    /// Part types by id.
    pub parts: BTreeMap<String, PartType>,
}

impl Default for PartLibrary {
    /// A library holding only the default box.
    fn default() -> Self {
        Self { parts: BTreeMap::from([(DEFAULT_PART.to_owned(), PartType::default())]) }
    }
}

impl PartLibrary {
    /// Parses a library from TOML (`[parts.<id>]` tables) and checks every part. The file adds
    /// its types to the default library: `box` stays unless the file defines a `box` of its own.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ModelError> {
        let mut library: Self =
            toml::from_str(crate::without_bom(text)).map_err(|e| ModelError::parse(origin, "TOML", e))?;
        library.parts.entry(DEFAULT_PART.to_owned()).or_default();
        for (id, part) in &library.parts {
            if let Some((field, problem)) = part.problem() {
                return Err(ModelError::InvalidPart { origin: origin.to_owned(), id: id.clone(), field, problem });
            }
        }
        Ok(library)
    }

    /// The part type with this id.
    pub fn get(&self, id: &str) -> Option<&PartType> {
        self.parts.get(id)
    }

    /// The id of the part type whose box has these edge lengths (within `tolerance_m`, in any order
    /// of the three edges is not accepted: orientation carries that).
    pub fn find_by_size(&self, size_m: [f32; 3], tolerance_m: f32) -> Option<&str> {
        self.parts
            .iter()
            .find(|(_, p)| p.size_m.iter().zip(size_m).all(|(a, b)| (a - b).abs() <= tolerance_m))
            .map(|(id, _)| id.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_box_weighs_three_kilograms() {
        assert!((PartType::default().mass_kg() - 3.0).abs() < 1e-5);
    }

    #[test]
    fn vertices_are_the_corners() {
        let v = PartType::default().local_vertices();
        assert!(v.contains(&Vec3::new(-0.15, -0.1, -0.05)));
        assert!(v.contains(&Vec3::new(0.15, 0.1, 0.05)));
        let mean = v.iter().copied().sum::<Vec3>() / 8.0;
        assert!(mean.length() < 1e-7);
    }

    /// Issue 40: `--parts` replaced the default `box`, where the README says a library file adds
    /// types; a file may still redefine `box`.
    #[test]
    fn a_library_file_adds_to_the_default_box() {
        let slab = "[parts.slab]\nsize_m = [0.4, 0.2, 0.05]\ndensity_kg_m3 = 2400.0\n";
        let library = PartLibrary::from_toml_str(slab, "lib.toml").unwrap();
        assert_eq!(library.parts.keys().collect::<Vec<_>>(), ["box", "slab"]);
        assert_eq!(library.get("box"), Some(&PartType::default()));
        let heavy = "[parts.box]\nsize_m = [0.3, 0.2, 0.1]\ndensity_kg_m3 = 2400.0\n";
        assert_eq!(PartLibrary::from_toml_str(heavy, "lib.toml").unwrap().get("box").unwrap().density_kg_m3, 2400.0);
    }

    #[test]
    fn library_rejects_negative_size() {
        let err =
            PartLibrary::from_toml_str("[parts.slab]\nsize_m = [0.3, -0.2, 0.1]\ndensity_kg_m3 = 500.0\n", "lib.toml")
                .unwrap_err();
        assert!(err.to_string().contains("slab") && err.to_string().contains("size_m"), "{err}");
    }

    /// Issue 16, defect 4: a density of 1e30 made a floating slab report "stable".
    #[test]
    fn absurd_density_and_size_are_refused_naming_the_file_and_part() {
        for (field, line) in [
            ("density_kg_m3", "size_m = [0.3, 0.2, 0.1]\ndensity_kg_m3 = 1e30"),
            ("size_m", "size_m = [1e30, 0.2, 0.1]\ndensity_kg_m3 = 500.0"),
            ("friction", "size_m = [0.3, 0.2, 0.1]\ndensity_kg_m3 = 500.0\nfriction = 1e9"),
        ] {
            let err =
                PartLibrary::from_toml_str(&format!("[parts.slab]\n{line}\n"), "lib.toml").unwrap_err().to_string();
            assert!(err.starts_with("lib.toml: part `slab`: ") && err.contains(field), "{err}");
        }
        let fine = "[parts.slab]\nsize_m = [0.3, 0.2, 0.1]\ndensity_kg_m3 = 2400.0\nfriction = 0.6\n";
        assert!(PartLibrary::from_toml_str(fine, "lib.toml").is_ok());
    }
}
