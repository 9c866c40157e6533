use std::path::Path;

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

use crate::{ModelError, PartLibrary, compas};

/// Tolerance on a quaternion's norm: `|q|` must lie within `1 ± UNIT_QUATERNION_TOLERANCE`.
pub const UNIT_QUATERNION_TOLERANCE: f64 = 1e-3;

/// One step of a construction plan: which part goes where, in placement order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step<'a> {
    /// Part type id in the [`PartLibrary`].
    pub part: &'a str,
    /// Target position of the part's centre, metres, world frame (z up).
    pub position_m: Vec3,
    /// Target orientation of the part (a unit quaternion).
    pub orientation: Quat,
}

/// An ordered construction plan. Read from JSON, TOML or COMPAS JSON; checked with [`Plan::check`].
///
/// ```
/// let plan = mason_model::Plan::from_json_str(
///     r#"{"steps": [{"part": "box", "position_m": [0.8, 0.0, 0.05]}]}"#, "<doc>").unwrap();
/// assert_eq!(plan.len(), 1);
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    /// A name for reports; optional.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub name: String,
    /// The steps in placement order.
    pub steps: Vec<PlanStep>,
}

/// The serialised form of a [`Step`]: plain numbers as they appear in files.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanStep {
    /// Part type id.
    pub part: String,
    /// Target position of the part's centre in metres, `[x, y, z]`, world frame, z up.
    #[serde(deserialize_with = "crate::exact::array")]
    pub position_m: [f64; 3],
    /// Target orientation as a unit quaternion; default identity.
    #[serde(default)]
    pub orientation: Quaternion,
}

/// A quaternion with named components (the order COMPAS uses: w, x, y, z). Files give it as
/// `{w, x, y, z}` or as the list `[w, x, y, z]` of exactly four numbers.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Quaternion {
    /// Scalar part.
    pub w: f64,
    /// Vector part, x.
    pub x: f64,
    /// Vector part, y.
    pub y: f64,
    /// Vector part, z.
    pub z: f64,
}

impl<'de> Deserialize<'de> for Quaternion {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(QuaternionVisitor)
    }
}

/// Reads either form of a [`Quaternion`]; a list must have exactly four numbers (serde's default
/// for a struct read from a list ignores a fifth in TOML).
struct QuaternionVisitor;

impl<'de> serde::de::Visitor<'de> for QuaternionVisitor {
    type Value = Quaternion;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a quaternion {w, x, y, z} or a list [w, x, y, z] of four numbers")
    }

    fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<Quaternion, A::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Named {
            w: f64,
            x: f64,
            y: f64,
            z: f64,
        }
        let Named { w, x, y, z } = Named::deserialize(serde::de::value::MapAccessDeserializer::new(map))?;
        Ok(Quaternion { w, x, y, z })
    }

    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Quaternion, A::Error> {
        use serde::de::Error;
        let mut c = [0.0; 4];
        for (i, v) in c.iter_mut().enumerate() {
            *v = seq.next_element()?.ok_or_else(|| A::Error::invalid_length(i, &self))?;
        }
        if seq.next_element::<serde::de::IgnoredAny>()?.is_some() {
            return Err(A::Error::invalid_length(5, &self));
        }
        Ok(Quaternion { w: c[0], x: c[1], y: c[2], z: c[3] })
    }
}

impl Default for Quaternion {
    fn default() -> Self {
        Self { w: 1.0, x: 0.0, y: 0.0, z: 0.0 }
    }
}

impl From<Quat> for Quaternion {
    fn from(q: Quat) -> Self {
        Self { w: q.w.into(), x: q.x.into(), y: q.y.into(), z: q.z.into() }
    }
}

impl Quaternion {
    /// The norm `|q|`.
    pub fn norm(&self) -> f64 {
        (self.w * self.w + self.x * self.x + self.y * self.y + self.z * self.z).sqrt()
    }

    /// As a glam quaternion, normalised (call after checking the norm).
    pub fn to_quat(self) -> Quat {
        Quat::from_xyzw(self.x as f32, self.y as f32, self.z as f32, self.w as f32).normalize()
    }
}

/// Limits that a plan's targets must respect. Distances in metres.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanLimits {
    /// Centre of the reachable sphere: the arm's shoulder, world frame. Default the bundled UR10's,
    /// `[0, 0, 0.1273]` ([`crate::RobotDescription::bundled_shoulder_m`]).
    pub reach_centre_m: [f32; 3],
    /// A part centre farther than this from `reach_centre_m` is out of reach. Default 1.3 (UR10).
    pub max_reach_m: f32,
    /// Parts may interpenetrate by at most this much at their targets (touching is fine). Default 0.001.
    pub overlap_tolerance_m: f32,
    /// A part may reach below the ground (z = 0) by at most this much. Default 0.001.
    pub ground_tolerance_m: f32,
}

impl Default for PlanLimits {
    fn default() -> Self {
        Self {
            reach_centre_m: crate::RobotDescription::bundled_shoulder_m().to_array(),
            max_reach_m: crate::RobotDescription::BUNDLED_REACH_M,
            overlap_tolerance_m: 0.001,
            ground_tolerance_m: 0.001,
        }
    }
}

impl Plan {
    /// Reads a plan from a `.json` (Mason or COMPAS JSON) or `.toml` file; the file name is part of
    /// every error.
    pub fn from_path(path: &Path) -> Result<Self, ModelError> {
        let text =
            crate::limits::read_input_file(path).map_err(|source| ModelError::Io { path: path.to_owned(), source })?;
        let origin = path.display().to_string();
        match path.extension().and_then(|e| e.to_str()) {
            Some("json") => Self::from_json_str(&text, &origin),
            Some("toml") => Self::from_toml_str(&text, &origin),
            _ => Err(ModelError::UnknownFormat { path: path.to_owned() }),
        }
    }

    /// Parses Mason's JSON plan format, or COMPAS JSON (a list of `compas.geometry/Box`, matched to
    /// part types of the default library by size).
    pub fn from_json_str(text: &str, origin: &str) -> Result<Self, ModelError> {
        let text = without_bom(text);
        let value: serde_json::Value = serde_json::from_str(text).map_err(|e| ModelError::parse(origin, "JSON", e))?;
        if compas::is_compas(&value) {
            return compas::plan_from_value(&value, &PartLibrary::default(), origin);
        }
        if !value.is_object() {
            let hint = if value.as_array().is_some_and(|a| a.iter().any(|b| b.get("size_m").is_some())) {
                "; a list of blocks with sizes is a structure for `mason stability`, not a plan"
            } else {
                ""
            };
            return Err(ModelError::parse(
                origin,
                "JSON",
                format!("expected a plan object {{\"steps\": [...]}} or COMPAS JSON{hint}"),
            ));
        }
        // From the text, not the value: errors then carry the field's path and the line.
        let plan: Self = serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(text))
            .map_err(|e| ModelError::parse(origin, "JSON", format!("{}: {}", e.path(), e.inner())))?;
        plan.check_numbers(origin)?;
        Ok(plan)
    }

    /// Parses Mason's TOML plan format (`[[steps]]` tables).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ModelError> {
        let plan: Self = toml::from_str(without_bom(text)).map_err(|e| ModelError::parse(origin, "TOML", e))?;
        plan.check_numbers(origin)?;
        Ok(plan)
    }

    /// The plan as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a plan of finite numbers always serialises")
    }

    /// The plan as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a plan of finite numbers always serialises")
    }

    /// Number of steps.
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    /// Whether the plan has no steps.
    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }

    /// A plan placing `parts` in their order, each a part type at a pose (centre, m; rotation),
    /// with the library that names their types: identical types share an id, the default box
    /// keeps [`crate::DEFAULT_PART`], the others are `box-1`, `box-2`, … in order of appearance.
    /// For structures given as boxes (Grasshopper's planes and sizes) rather than as a plan.
    pub fn from_parts(name: &str, parts: &[(crate::PartType, Vec3, Quat)]) -> (PartLibrary, Self) {
        let mut library = PartLibrary::default();
        let mut ids: Vec<(crate::PartType, String)> =
            vec![(crate::PartType::default(), crate::DEFAULT_PART.to_owned())];
        let steps = parts
            .iter()
            .map(|(part, position, rotation)| {
                let id = match ids.iter().find(|(p, _)| p == part) {
                    Some((_, id)) => id.clone(),
                    None => {
                        let id = format!("box-{}", ids.len());
                        ids.push((part.clone(), id.clone()));
                        library.parts.insert(id.clone(), part.clone());
                        id
                    }
                };
                let q = rotation.normalize();
                PlanStep {
                    part: id,
                    position_m: position.to_array().map(f64::from),
                    orientation: Quaternion { w: q.w.into(), x: q.x.into(), y: q.y.into(), z: q.z.into() },
                }
            })
            .collect();
        (library, Self { name: name.to_owned(), steps })
    }

    /// The steps with typed positions and normalised orientations.
    pub fn steps(&self) -> impl ExactSizeIterator<Item = Step<'_>> {
        self.steps.iter().map(|s| Step {
            part: &s.part,
            position_m: Vec3::new(s.position_m[0] as f32, s.position_m[1] as f32, s.position_m[2] as f32),
            orientation: s.orientation.to_quat(),
        })
    }

    /// Positions finite, quaternions unit: checks that need no part library.
    fn check_numbers(&self, origin: &str) -> Result<(), ModelError> {
        let bad = |step, field, problem| ModelError::InvalidStep { origin: origin.to_owned(), step, field, problem };
        if self.steps.len() > crate::limits::MAX_PARTS {
            return Err(bad(
                crate::limits::MAX_PARTS,
                "steps",
                format!("{} steps: at most {}", self.steps.len(), crate::limits::MAX_PARTS),
            ));
        }
        for (i, s) in self.steps.iter().enumerate() {
            if s.position_m.iter().any(|v| !v.is_finite() || v.abs() > f64::from(crate::limits::MAX_COORDINATE_M)) {
                return Err(bad(i, "position_m", format!("{:?}: expected finite metres", s.position_m)));
            }
            let q = s.orientation;
            let norm = q.norm();
            if !norm.is_finite() {
                return Err(bad(i, "orientation", format!("{q:?}: expected finite components")));
            }
            if (norm - 1.0).abs() > UNIT_QUATERNION_TOLERANCE {
                return Err(bad(
                    i,
                    "orientation",
                    format!("norm {norm:.4}: expected a unit quaternion (|q| = 1 ± {UNIT_QUATERNION_TOLERANCE})"),
                ));
            }
        }
        Ok(())
    }

    /// Checks the plan against a part library and workspace limits (design §1): known part types,
    /// targets within reach and above ground, no two parts overlapping at their targets.
    pub fn check(&self, library: &PartLibrary, limits: &PlanLimits, origin: &str) -> Result<(), ModelError> {
        self.check_numbers(origin)?;
        if self.is_empty() {
            return Err(ModelError::EmptyPlan { origin: origin.to_owned() });
        }
        let bad = |step, field, problem| ModelError::InvalidStep { origin: origin.to_owned(), step, field, problem };
        let mut placed: Vec<(parry3d::math::Pose, parry3d::shape::Cuboid, f32)> = Vec::with_capacity(self.len());
        for (i, step) in self.steps().enumerate() {
            let Some(part) = library.get(step.part) else {
                let known: Vec<_> = library.parts.keys().map(String::as_str).collect();
                return Err(bad(i, "part", format!("unknown part type `{}` (known: {})", step.part, known.join(", "))));
            };
            let reach = step.position_m.distance(Vec3::from(limits.reach_centre_m));
            if reach > limits.max_reach_m {
                return Err(bad(
                    i,
                    "position_m",
                    format!("target {reach:.3} m from the arm, out of reach (at most {} m)", limits.max_reach_m),
                ));
            }
            let lowest = step.position_m.z + part.vertical_extent(step.orientation).0;
            if lowest < -limits.ground_tolerance_m {
                return Err(bad(i, "position_m", format!("part reaches {:.1} mm below the ground", -lowest * 1e3)));
            }
            let pose = parry3d::math::Pose::from_parts(step.position_m, step.orientation);
            let cuboid = parry3d::shape::Cuboid::new(part.half_extents_m());
            let radius = part.half_extents_m().length();
            for (j, (other_pose, other, other_radius)) in placed.iter().enumerate() {
                if pose.translation.distance(other_pose.translation) > radius + other_radius {
                    continue;
                }
                let contact = parry3d::query::contact(&pose, &cuboid, other_pose, other, 0.0)
                    .expect("parry supports cuboid-cuboid contacts");
                if let Some(c) = contact
                    && c.dist < -limits.overlap_tolerance_m
                {
                    return Err(ModelError::Overlap {
                        origin: origin.to_owned(),
                        first: j,
                        second: i,
                        depth_mm: -c.dist * 1e3,
                    });
                }
            }
            placed.push((pose, cuboid, radius));
        }
        Ok(())
    }
}

/// The text without the byte-order mark some Windows editors (and Rhino's) put first: JSON and
/// TOML parsers take it for a character that cannot start a document.
pub fn without_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_become_a_plan_whose_identical_types_share_an_id() {
        let tall = crate::PartType { size_m: [0.1, 0.2, 0.3], ..Default::default() };
        let turn = Quat::from_rotation_z(0.5);
        let parts = [
            (crate::PartType::default(), Vec3::new(0.6, 0.0, 0.05), Quat::IDENTITY),
            (tall.clone(), Vec3::new(0.6, 0.4, 0.15), turn),
            (tall.clone(), Vec3::new(0.6, -0.4, 0.15), Quat::IDENTITY),
        ];
        let (library, plan) = Plan::from_parts("boxes", &parts);
        let ids: Vec<&str> = plan.steps.iter().map(|s| s.part.as_str()).collect();
        assert_eq!(ids, ["box", "box-1", "box-1"]);
        assert_eq!(library.get("box-1"), Some(&tall));
        assert_eq!(library.parts.len(), 2);
        let second = plan.steps().nth(1).unwrap();
        assert!(second.position_m.distance(Vec3::new(0.6, 0.4, 0.15)) < 1e-6);
        assert!(second.orientation.angle_between(turn) < 1e-5);
        plan.check(&library, &PlanLimits::default(), "boxes").unwrap();
    }

    /// Issue 40: a plan saved with a byte-order mark got "expected value at line 1 column 1".
    #[test]
    fn plans_with_a_byte_order_mark_parse_as_without() {
        let plan = Plan::from_toml_str(include_str!("../../../assets/plans/default_wall.toml"), "t").unwrap();
        let json = plan.to_json();
        assert_eq!(Plan::from_json_str(&format!("\u{feff}{json}"), "j").unwrap(), plan);
        assert_eq!(Plan::from_toml_str(&format!("\u{feff}{}", plan.to_toml()), "t").unwrap(), plan);
    }

    /// Issue 40: TOML arrays longer than their field were accepted (`position_m` of 4,
    /// `orientation` of 5) where JSON refused them, and the list form of a quaternion was not
    /// documented. Both formats take exactly three coordinates and four components.
    #[test]
    fn lists_of_the_wrong_length_are_refused_in_toml_as_in_json() {
        let toml = |position: &str, orientation: &str| {
            Plan::from_toml_str(
                &format!("[[steps]]\npart = \"box\"\nposition_m = {position}\norientation = {orientation}\n"),
                "p.toml",
            )
        };
        let json = |position: &str, orientation: &str| {
            Plan::from_json_str(
                &format!(r#"{{"steps": [{{"part": "box", "position_m": {position}, "orientation": {orientation}}}]}}"#),
                "p.json",
            )
        };
        let (good_p, good_q) = ("[0.8, 0.0, 0.1]", "[0.6, 0.8, 0.0, 0.0]");
        for parse in [toml, json] {
            let plan = parse(good_p, good_q).unwrap();
            assert_eq!(plan.steps[0].orientation, Quaternion { w: 0.6, x: 0.8, y: 0.0, z: 0.0 });
            for (position, orientation, field) in [
                ("[0.8, 0.0, 0.1, 7.0]", good_q, "position_m"),
                ("[0.8, 0.0]", good_q, "position_m"),
                (good_p, "[1.0, 0.0, 0.0, 0.0, 0.0]", "orientation"),
                (good_p, "[1.0, 0.0, 0.0]", "orientation"),
            ] {
                let err = parse(position, orientation).unwrap_err().to_string();
                assert!(err.contains(field) && err.contains("invalid length"), "{position} {orientation}: {err}");
            }
        }
        let err = PartLibrary::from_toml_str(
            "[parts.slab]\nsize_m = [0.3, 0.2, 0.1, 0.4]\ndensity_kg_m3 = 500.0\n",
            "lib.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("size_m") && err.contains("exactly 3"), "{err}");
    }

    fn step(x: f64, y: f64, z: f64) -> PlanStep {
        PlanStep { part: "box".into(), position_m: [x, y, z], orientation: Quaternion::default() }
    }

    #[test]
    fn touching_parts_are_not_overlapping() {
        let plan = Plan { name: String::new(), steps: vec![step(0.8, 0.0, 0.05), step(0.8, 0.0, 0.15)] };
        plan.check(&PartLibrary::default(), &PlanLimits::default(), "t").unwrap();
    }

    #[test]
    fn overlap_names_both_steps() {
        let plan = Plan { name: String::new(), steps: vec![step(0.8, 0.0, 0.05), step(0.85, 0.0, 0.05)] };
        let err = plan.check(&PartLibrary::default(), &PlanLimits::default(), "t").unwrap_err();
        assert!(matches!(err, ModelError::Overlap { first: 0, second: 1, .. }), "{err}");
    }

    #[test]
    fn json_and_toml_round_trip() {
        let plan = Plan { name: "pair".into(), steps: vec![step(0.8, 0.0, 0.05), step(0.8, 0.3, 0.05)] };
        assert_eq!(Plan::from_json_str(&plan.to_json(), "j").unwrap(), plan);
        assert_eq!(Plan::from_toml_str(&plan.to_toml(), "t").unwrap(), plan);
    }
}
