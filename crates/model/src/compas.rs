//! COMPAS JSON exchange (<https://compas.dev>): `compas.geometry/Frame`, `Quaternion` and `Box`.
//!
//! COMPAS 2 wraps every object as `{"dtype": "compas.geometry/Box", "data": {...}, "guid": "..."}`;
//! COMPAS 1 wrote `"value"` where COMPAS 2 writes `"data"`. Both are read; COMPAS 2 is written.
//! A COMPAS box is centred on its frame's origin, with `xsize`, `ysize`, `zsize` along the frame axes.

use glam::{Mat3, Quat, Vec3};
use serde_json::{Map, Value, json};

use crate::{ModelError, PartLibrary, Plan, PlanStep, Quaternion};

/// Tolerance when matching a COMPAS box to a part type by its size, metres.
pub const SIZE_MATCH_TOLERANCE_M: f32 = 1e-3;

/// A COMPAS frame: an origin and two orthogonal axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// Origin, metres.
    pub point: Vec3,
    /// Unit x axis.
    pub xaxis: Vec3,
    /// Unit y axis.
    pub yaxis: Vec3,
}

impl Frame {
    /// The frame of a pose.
    pub fn from_pose(position: Vec3, orientation: Quat) -> Self {
        Self { point: position, xaxis: orientation * Vec3::X, yaxis: orientation * Vec3::Y }
    }

    /// The rotation taking world axes to the frame's axes (Gram–Schmidt on the given axes).
    pub fn orientation(&self) -> Quat {
        let x = self.xaxis.normalize();
        let y = (self.yaxis - x * x.dot(self.yaxis)).normalize();
        Quat::from_mat3(&Mat3::from_cols(x, y, x.cross(y))).normalize()
    }

    fn from_data(data: &Value, origin: &str) -> Result<Self, ModelError> {
        let point = vec3(data, "point", origin)?;
        let xaxis = vec3(data, "xaxis", origin)?;
        let yaxis = vec3(data, "yaxis", origin)?;
        let x = xaxis.normalize_or_zero();
        if x == Vec3::ZERO || (yaxis - x * x.dot(yaxis)).length() < 1e-6 {
            return Err(ModelError::parse(origin, "COMPAS JSON", "frame axes are zero or parallel"));
        }
        Ok(Self { point, xaxis, yaxis })
    }

    fn data(&self) -> Value {
        let v = |v: Vec3| v.to_array().map(decimal);
        json!({"point": v(self.point), "xaxis": v(self.xaxis), "yaxis": v(self.yaxis)})
    }

    /// As a COMPAS 2 envelope.
    pub fn to_compas(&self, guid: &str) -> Value {
        envelope("compas.geometry/Frame", self.data(), guid)
    }

    /// Reads a `compas.geometry/Frame` envelope (COMPAS 1 or 2).
    pub fn from_compas(value: &Value, origin: &str) -> Result<Self, ModelError> {
        Self::from_data(payload(value, "compas.geometry/Frame", origin)?, origin)
    }
}

impl Quaternion {
    /// As a COMPAS 2 `compas.geometry/Quaternion` envelope.
    pub fn to_compas(&self, guid: &str) -> Value {
        envelope("compas.geometry/Quaternion", json!({"w": self.w, "x": self.x, "y": self.y, "z": self.z}), guid)
    }

    /// Reads a `compas.geometry/Quaternion` envelope (COMPAS 1 or 2).
    pub fn from_compas(value: &Value, origin: &str) -> Result<Self, ModelError> {
        let data = payload(value, "compas.geometry/Quaternion", origin)?;
        Ok(Self {
            w: number(data, "w", origin)?,
            x: number(data, "x", origin)?,
            y: number(data, "y", origin)?,
            z: number(data, "z", origin)?,
        })
    }
}

/// A COMPAS box: a frame at its centre and its edge lengths along the frame axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompasBox {
    /// The box's frame (centre and axes).
    pub frame: Frame,
    /// Edge lengths along the frame's x, y, z axes, metres.
    pub size_m: [f32; 3],
}

impl CompasBox {
    /// As a COMPAS 2 `compas.geometry/Box` envelope.
    pub fn to_compas(&self, guid: &str) -> Value {
        let [x, y, z] = self.size_m;
        let (x, y, z) = (decimal(x), decimal(y), decimal(z));
        envelope("compas.geometry/Box", json!({"frame": self.frame.data(), "xsize": x, "ysize": y, "zsize": z}), guid)
    }

    /// Reads a `compas.geometry/Box` envelope (COMPAS 1 or 2).
    pub fn from_compas(value: &Value, origin: &str) -> Result<Self, ModelError> {
        let data = payload(value, "compas.geometry/Box", origin)?;
        let frame = data.get("frame").ok_or_else(|| missing("frame", origin))?;
        // A nested frame may itself be an envelope or bare data.
        let frame = Frame::from_data(frame.get("data").or_else(|| frame.get("value")).unwrap_or(frame), origin)?;
        let size = |k| number(data, k, origin).map(|v| v as f32);
        let size_m = [size("xsize")?, size("ysize")?, size("zsize")?];
        if size_m.iter().any(|s| !s.is_finite() || *s <= 0.0) {
            return Err(ModelError::parse(
                origin,
                "COMPAS JSON",
                format!("box size {size_m:?}: expected positive lengths"),
            ));
        }
        Ok(Self { frame, size_m })
    }
}

/// Whether a JSON value looks like COMPAS data (an envelope or a list of them).
pub fn is_compas(value: &Value) -> bool {
    let is_envelope = |v: &Value| v.get("dtype").and_then(Value::as_str).is_some_and(|d| d.starts_with("compas"));
    match value {
        Value::Array(items) => items.first().is_some_and(is_envelope),
        other => is_envelope(other),
    }
}

/// A plan from one COMPAS box or a list of them, in list order, each matched to a part type by size.
pub fn plan_from_value(value: &Value, library: &PartLibrary, origin: &str) -> Result<Plan, ModelError> {
    let items = match value {
        Value::Array(items) => items.as_slice(),
        single => std::slice::from_ref(single),
    };
    let steps = items
        .iter()
        .enumerate()
        .map(|(i, item)| {
            let b = CompasBox::from_compas(item, &format!("{origin}: item {i}"))?;
            let part =
                library.find_by_size(b.size_m, SIZE_MATCH_TOLERANCE_M).ok_or_else(|| ModelError::InvalidStep {
                    origin: origin.to_owned(),
                    step: i,
                    field: "part",
                    problem: format!("no part type of size {:?} m in the library", b.size_m),
                })?;
            // The file's own decimals: 0.152, not the 0.15199999511241913 of its f32 widened.
            let q = b.frame.orientation();
            Ok(PlanStep {
                part: part.to_owned(),
                position_m: b.frame.point.to_array().map(decimal),
                orientation: Quaternion { w: decimal(q.w), x: decimal(q.x), y: decimal(q.y), z: decimal(q.z) },
            })
        })
        .collect::<Result<_, ModelError>>()?;
    Ok(Plan { name: String::new(), steps })
}

/// What identifies a COMPAS object besides its geometry: its envelope's other keys.
pub type Identity = Map<String, Value>;

/// What identifies each object of a COMPAS list (or of a single object) besides its geometry: its
/// envelope less `dtype` and `data`, so its `guid`, its `name` and any other keys a writer added.
/// Empty for JSON that is not COMPAS.
pub fn identities(value: &Value) -> Vec<Identity> {
    let identity = |v: &Value| {
        let mut keys = v.as_object().cloned().unwrap_or_default();
        for key in ["dtype", "data", "value"] {
            keys.remove(key);
        }
        keys
    };
    match value {
        _ if !is_compas(value) => Vec::new(),
        Value::Array(items) => items.iter().map(identity).collect(),
        single => vec![identity(single)],
    }
}

/// A plan as a list of COMPAS 2 boxes (unknown part types are an error naming the step), box `i`
/// keeping `identities[i]` (its guid and name: the user's Rhino objects map back) where given.
pub fn plan_to_value(plan: &Plan, library: &PartLibrary, identities: &[Identity]) -> Result<Value, ModelError> {
    let boxes = plan
        .steps()
        .enumerate()
        .map(|(i, s)| {
            let part = library.get(s.part).ok_or_else(|| ModelError::InvalidStep {
                origin: "<plan>".into(),
                step: i,
                field: "part",
                problem: format!("unknown part type `{}`", s.part),
            })?;
            Ok(CompasBox { frame: Frame::from_pose(s.position_m, s.orientation), size_m: part.size_m })
        })
        .collect::<Result<Vec<_>, ModelError>>()?;
    Ok(boxes_to_value(&boxes, identities))
}

/// Boxes as a JSON list of COMPAS 2 envelopes: box `i` with the keys of `identities[i]` (its guid,
/// name and anything else the input carried), or a reproducible guid of its own.
pub fn boxes_to_value(boxes: &[CompasBox], identities: &[Identity]) -> Value {
    let boxes = boxes.iter().enumerate().map(|(i, b)| {
        let mut envelope = b.to_compas(&guid(i));
        if let (Some(keys), Some(object)) = (identities.get(i), envelope.as_object_mut()) {
            object.extend(keys.iter().map(|(k, v)| (k.clone(), v.clone())));
        }
        envelope
    });
    Value::Array(boxes.collect())
}

/// A deterministic, syntactically valid UUID for the `i`-th object, so output is reproducible.
fn guid(i: usize) -> String {
    format!("6d61736f-6e00-4000-8000-{i:012x}")
}

fn envelope(dtype: &str, data: Value, guid: &str) -> Value {
    json!({"dtype": dtype, "data": data, "guid": guid})
}

/// A single-precision number as the shortest decimal that reads back as it (0.152, not the
/// 0.15199999511241913 its widening to f64 prints): the user's own numbers, in the JSON.
fn decimal(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(f64::from(x))
}

fn payload<'v>(value: &'v Value, dtype: &str, origin: &str) -> Result<&'v Value, ModelError> {
    let found = value.get("dtype").and_then(Value::as_str).ok_or_else(|| missing("dtype", origin))?;
    // COMPAS 1 wrote e.g. "compas.geometry/Box"; some writers add a version suffix after a slash.
    if !found.starts_with(dtype) {
        return Err(ModelError::parse(origin, "COMPAS JSON", format!("dtype `{found}`: expected `{dtype}`")));
    }
    value.get("data").or_else(|| value.get("value")).ok_or_else(|| missing("data", origin))
}

fn missing(field: &str, origin: &str) -> ModelError {
    ModelError::parse(origin, "COMPAS JSON", format!("missing field `{field}`"))
}

fn number(data: &Value, key: &str, origin: &str) -> Result<f64, ModelError> {
    data.get(key)
        .and_then(Value::as_f64)
        .ok_or_else(|| ModelError::parse(origin, "COMPAS JSON", format!("field `{key}`: expected a number")))
}

fn vec3(data: &Value, key: &str, origin: &str) -> Result<Vec3, ModelError> {
    let bad = || ModelError::parse(origin, "COMPAS JSON", format!("field `{key}`: expected [x, y, z] numbers"));
    let items = data.get(key).and_then(Value::as_array).filter(|a| a.len() == 3).ok_or_else(bad)?;
    let v: Vec<f32> = items.iter().map(|x| x.as_f64().map(|x| x as f32)).collect::<Option<_>>().ok_or_else(bad)?;
    Ok(Vec3::new(v[0], v[1], v[2]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_round_trips_orientation() {
        let q = Quat::from_euler(glam::EulerRot::ZYX, 0.3, -0.2, 1.1);
        let f = Frame::from_pose(Vec3::new(1.0, 2.0, 3.0), q);
        let back = Frame::from_compas(&f.to_compas("g"), "t").unwrap();
        assert!(back.orientation().angle_between(q) < 1e-5);
    }

    #[test]
    fn reads_compas1_value_key() {
        let v = json!({"dtype": "compas.geometry/Quaternion", "value": {"w": 1.0, "x": 0.0, "y": 0.0, "z": 0.0}});
        assert_eq!(Quaternion::from_compas(&v, "t").unwrap(), Quaternion::default());
    }

    #[test]
    fn exported_boxes_carry_the_plans_own_decimals() {
        let plan = crate::Plan::from_toml_str(
            "[[steps]]\npart = \"box\"\nposition_m = [0.75, -0.152, 0.1]\n\
             orientation = { w = 0.5, x = 0.5, y = 0.5, z = 0.5 }\n",
            "t.toml",
        )
        .unwrap();
        let text = plan_to_value(&plan, &PartLibrary::default(), &[]).unwrap().to_string();
        for written in ["0.75", "-0.152", "0.1", "\"xsize\":0.3", "\"ysize\":0.2"] {
            assert!(text.contains(written), "{written} not in {text}");
        }
        assert!(!text.contains("0.15199") && !text.contains("0.30000001"), "float32 noise in {text}");
    }

    /// Issue 41: every box came back with a new guid and the name `Box`, so the result could not
    /// be mapped to the user's Rhino objects, and 0.152 came back as 0.15199999511241913.
    #[test]
    fn boxes_keep_their_guid_name_and_other_keys_and_their_decimals() {
        let input = json!([
            {"dtype": "compas.geometry/Box", "guid": "baa13d49-0000-4000-8000-000000000001", "name": "north-0",
             "attributes": {"course": 1},
             "data": {"frame": {"point": [0.75, -0.152, 0.1], "xaxis": [1, 0, 0], "yaxis": [0, 1, 0]},
                      "xsize": 0.3, "ysize": 0.2, "zsize": 0.1}},
            {"dtype": "compas.geometry/Box",
             "data": {"frame": {"point": [0.75, 0.152, 0.1], "xaxis": [1, 0, 0], "yaxis": [0, 1, 0]},
                      "xsize": 0.3, "ysize": 0.2, "zsize": 0.1}}
        ]);
        let plan = plan_from_value(&input, &PartLibrary::default(), "in.json").unwrap();
        assert_eq!(plan.steps[0].position_m, [0.75, -0.152, 0.1]);
        let keys = identities(&input);
        assert_eq!(keys.len(), 2);
        let out = plan_to_value(&plan, &PartLibrary::default(), &keys).unwrap();
        assert_eq!(out[0]["guid"], "baa13d49-0000-4000-8000-000000000001");
        assert_eq!((&out[0]["name"], &out[0]["attributes"]["course"]), (&json!("north-0"), &json!(1)));
        assert_eq!(out[1]["guid"], "6d61736f-6e00-4000-8000-000000000001", "a box without one gets its own");
        assert!(out[1].get("name").is_none());
        assert!(identities(&json!({"steps": []})).is_empty());
    }

    #[test]
    fn wrong_dtype_is_named() {
        let v = json!({"dtype": "compas.geometry/Frame", "data": {}});
        let err = CompasBox::from_compas(&v, "t").unwrap_err();
        assert!(err.to_string().contains("compas.geometry/Box"), "{err}");
    }
}
