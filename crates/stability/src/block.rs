use mason_model::{PartLibrary, PartType, Plan, Quaternion, compas};
use rapier3d::math::{Pose, Vector};
use serde::Deserialize;
use serde_json::Value;

use crate::StabilityError;

/// One box of a structure: its size, material and pose. Architects' structures use any sizes,
/// not only the part library's.
#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    /// Geometry, mass and friction.
    pub part: PartType,
    /// Pose of the box centre.
    pub pose: Pose,
}

impl Block {
    /// A box of the given edge lengths (m) with the default part's density and friction.
    pub fn new(size_m: [f32; 3], pose: Pose) -> Self {
        Self { part: PartType { size_m, ..PartType::default() }, pose }
    }

    pub(crate) fn check(&self, index: usize) -> Result<(), StabilityError> {
        use mason_model::limits::MAX_COORDINATE_M;
        let bad =
            |field: &str, problem: String| StabilityError::Invalid { what: format!("block {index}: {field}"), problem };
        if let Some((field, problem)) = self.part.problem() {
            return Err(bad(field, problem));
        }
        if !(self.pose.translation.is_finite() && self.pose.translation.abs().max_element() <= MAX_COORDINATE_M) {
            return Err(bad(
                "position_m",
                format!("{}: expected finite metres within {MAX_COORDINATE_M} m", self.pose.translation),
            ));
        }
        if !self.pose.rotation.is_finite() || (self.pose.rotation.length() - 1.0).abs() > 1e-3 {
            return Err(bad("orientation", "expected a unit quaternion".into()));
        }
        Ok(())
    }
}

/// The blocks of a plan, sized by the part library.
pub fn blocks_from_plan(plan: &Plan, library: &PartLibrary) -> Result<Vec<Block>, StabilityError> {
    plan.steps()
        .enumerate()
        .map(|(i, step)| {
            let part = library.get(step.part).ok_or_else(|| StabilityError::Invalid {
                what: format!("step {i}: part"),
                problem: format!("unknown part type `{}`", step.part),
            })?;
            Ok(Block { part: part.clone(), pose: Pose::from_parts(step.position_m, step.orientation) })
        })
        .collect()
}

/// The plan that places `blocks` in their order, with the library naming their sizes
/// ([`Plan::from_parts`]): the inverse of [`blocks_from_plan`], for building boxes with the robot.
pub fn plan_from_blocks<'a>(name: &str, blocks: impl IntoIterator<Item = &'a Block>) -> (PartLibrary, Plan) {
    let parts: Vec<_> = blocks.into_iter().map(|b| (b.part.clone(), b.pose.translation, b.pose.rotation)).collect();
    Plan::from_parts(name, &parts)
}

/// A box with a pose, as in a JSON list of blocks.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BlockSpec {
    size_m: [f32; 3],
    position_m: [f64; 3],
    #[serde(default)]
    orientation: Quaternion,
    #[serde(default)]
    density_kg_m3: Option<f32>,
    #[serde(default)]
    friction: Option<f32>,
}

/// Reads a structure from JSON: COMPAS boxes or frames (one, or a list; a frame stands for a
/// default part centred on it), a list of blocks
/// `[{"size_m": [...], "position_m": [...], "orientation": {...}}]` (or `{"blocks": [...]}`), or
/// a Mason plan of library parts.
pub fn blocks_from_json(text: &str, origin: &str, library: &PartLibrary) -> Result<Vec<Block>, StabilityError> {
    let parse = |e: &dyn std::fmt::Display| mason_model::ModelError::Parse {
        origin: origin.to_owned(),
        format: "JSON",
        message: e.to_string(),
    };
    let text = mason_model::without_bom(text);
    let value: Value = serde_json::from_str(text).map_err(|e| parse(&e))?;
    if compas::is_compas(&value) {
        let items = match &value {
            Value::Array(items) => items.as_slice(),
            single => std::slice::from_ref(single),
        };
        return items
            .iter()
            .enumerate()
            .map(|(i, item)| {
                let origin = format!("{origin}: item {i}");
                // A bare frame places a default part (0.30 × 0.20 × 0.10 m) centred on it.
                if item.get("dtype").and_then(Value::as_str).is_some_and(|d| d.starts_with("compas.geometry/Frame")) {
                    let f = compas::Frame::from_compas(item, &origin)?;
                    return Ok(Block { part: PartType::default(), pose: Pose::from_parts(f.point, f.orientation()) });
                }
                let b = compas::CompasBox::from_compas(item, &origin)?;
                Ok(Block::new(b.size_m, Pose::from_parts(b.frame.point, b.frame.orientation())))
            })
            .collect();
    }
    let list = match &value {
        Value::Array(_) => Some(&value),
        Value::Object(map) if map.contains_key("blocks") => map.get("blocks"),
        _ => None,
    };
    let Some(list) = list else {
        let plan = Plan::from_json_str(text, origin)?;
        return blocks_from_plan(&plan, library);
    };
    let specs: Vec<BlockSpec> = serde_json::from_value(list.clone()).map_err(|e| parse(&e))?;
    specs
        .into_iter()
        .enumerate()
        .map(|(i, s)| {
            let norm = s.orientation.norm();
            if !norm.is_finite() || (norm - 1.0).abs() > mason_model::UNIT_QUATERNION_TOLERANCE {
                return Err(StabilityError::Invalid {
                    what: format!("{origin}: block {i}: orientation"),
                    problem: format!("norm {norm:.4}: expected a unit quaternion"),
                });
            }
            let default = PartType::default();
            let part = PartType {
                size_m: s.size_m,
                density_kg_m3: s.density_kg_m3.unwrap_or(default.density_kg_m3),
                friction: s.friction.unwrap_or(default.friction),
            };
            let p = s.position_m;
            let pose = Pose::from_parts(Vector::new(p[0] as f32, p[1] as f32, p[2] as f32), s.orientation.to_quat());
            Ok(Block { part, pose })
        })
        .collect()
}
