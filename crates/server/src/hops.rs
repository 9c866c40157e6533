//! The Hops wire format: solve requests with data trees of typed items whose `data` is JSON
//! inside a string, and the answers in the same shape.

use std::collections::BTreeMap;

use rapier3d::math::{Mat3, Pose, Rotation, Vector};
use serde_json::{Value, json};

/// Most items a request may carry in all its trees (hostile counts are refused early).
pub const MAX_ITEMS: usize = 200_000;

/// A malformed or unsupported request, naming what was wrong.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum HopsError {
    /// The request lacks a field or has it with the wrong type.
    #[error("request field `{field}`: {problem}")]
    Request {
        /// The field.
        field: String,
        /// What was expected.
        problem: String,
    },
    /// An input item could not be read.
    #[error("input `{param}` item {index}: {problem}")]
    Item {
        /// The input's `ParamName`.
        param: String,
        /// Index of the item, counting over all branches in path order.
        index: usize,
        /// What was expected.
        problem: String,
    },
    /// An input has the wrong number of items or an out-of-range value.
    #[error("input `{param}`: {problem}")]
    Input {
        /// The input's `ParamName`.
        param: String,
        /// What is wrong.
        problem: String,
    },
    /// An input the component does not have: the client's definition is stale (the component
    /// changed since Hops read its metadata).
    #[error("input `{param}`: not an input of {component}; its inputs are {inputs}")]
    StaleDefinition {
        /// The input's `ParamName`.
        param: String,
        /// The component.
        component: String,
        /// The component's inputs, comma-separated.
        inputs: String,
    },
    /// The request names a component the server does not offer.
    #[error("no component `{name}`: expected one of {offered}")]
    UnknownComponent {
        /// The name asked for.
        name: String,
        /// The components offered, comma-separated.
        offered: String,
    },
    /// The structure or the simulation failed.
    #[error(transparent)]
    Stability(#[from] mason_stability::StabilityError),
    /// A build could not be set up or was stopped (a step that fails is an answer, not this).
    #[error(transparent)]
    Build(mason_construct::ConstructError),
}

/// Metres per model unit for a Rhino unit system name (`Millimeters`, `Meters`, ... as Rhino's
/// `UnitSystem` names them: every length unit Hops can send; `None`, `CustomUnits` and `Unset`
/// carry no length), or a common abbreviation.
pub fn units_to_metres(units: &str) -> Option<f32> {
    let inch = 0.0254;
    Some(match units.to_ascii_lowercase().as_str() {
        "angstroms" | "angstrom" => 1e-10,
        "nanometers" | "nanometres" | "nm" => 1e-9,
        "microns" | "micrometers" | "micrometres" | "µm" | "um" => 1e-6,
        "millimeters" | "millimetres" | "mm" => 0.001,
        "centimeters" | "centimetres" | "cm" => 0.01,
        "decimeters" | "decimetres" | "dm" => 0.1,
        "meters" | "metres" | "m" => 1.0,
        "dekameters" | "dekametres" | "decameters" | "decametres" | "dam" => 10.0,
        "hectometers" | "hectometres" | "hm" => 100.0,
        "kilometers" | "kilometres" | "km" => 1000.0,
        "megameters" | "megametres" => 1e6,
        "gigameters" | "gigametres" => 1e9,
        "microinches" => inch * 1e-6,
        "mils" | "mil" => inch * 1e-3,
        "inches" | "in" => inch,
        "feet" | "ft" => 12.0 * inch,
        "yards" | "yd" => 36.0 * inch,
        "miles" | "mi" => 63_360.0 * inch,
        "printerpoints" | "pt" => inch / 72.0,
        "printerpicas" | "pc" => inch / 6.0,
        "nauticalmiles" => 1852.0,
        "astronomicalunits" | "au" => 1.495_978_7e11,
        "lightyears" => 9.460_73e15,
        "parsecs" => 3.085_677_6e16,
        _ => return None,
    })
}

/// A parsed `/solve` request.
#[derive(Clone, Debug)]
pub struct SolveRequest {
    /// The component, e.g. `settle`.
    pub pointer: String,
    /// Metres per model unit.
    pub metres_per_unit: f32,
    /// Input items by `ParamName`, branches flattened in path order: `(type, data)`.
    pub inputs: BTreeMap<String, Vec<(String, String)>>,
}

/// A tree path such as `{0;1}` or `0`, as numbers for ordering.
fn path_key(path: &str) -> Vec<u64> {
    path.trim_matches(|c| c == '{' || c == '}').split(';').map(|p| p.trim().parse().unwrap_or(u64::MAX)).collect()
}

impl SolveRequest {
    /// Reads a solve request leniently (Hops adds fields over time; unknown ones are ignored).
    pub fn parse(request: &Value) -> Result<Self, HopsError> {
        let field = |f: &str, problem: &str| HopsError::Request { field: f.into(), problem: problem.into() };
        let pointer = request
            .get("pointer")
            .and_then(Value::as_str)
            .ok_or_else(|| field("pointer", "expected the component's name"))?;
        // Hops sends the component's path, sometimes as a full URL, and with the trailing slash the
        // user gave it (`settle/`).
        let trimmed = pointer.trim_end_matches('/');
        let pointer = trimmed.rsplit('/').next().unwrap_or(trimmed).to_owned();
        let units = request
            .get("modelunits")
            .map_or(Some("Meters"), Value::as_str)
            .ok_or_else(|| field("modelunits", "expected a string"))?;
        let metres_per_unit = units_to_metres(units).ok_or_else(|| {
            field(
                "modelunits",
                &format!(
                    "`{}`: not a length unit; expected one of Rhino's, such as Millimeters, Meters or Feet",
                    clip(units)
                ),
            )
        })?;
        let values = request
            .get("values")
            .map_or(Some(&[][..]), |v| v.as_array().map(Vec::as_slice))
            .ok_or_else(|| field("values", "expected a list of data trees"))?;
        let mut inputs = BTreeMap::new();
        let mut count = 0;
        for (i, tree) in values.iter().enumerate() {
            let name = tree
                .get("ParamName")
                .and_then(Value::as_str)
                .ok_or_else(|| field(&format!("values[{i}].ParamName"), "expected a string"))?;
            let inner = tree
                .get("InnerTree")
                .and_then(Value::as_object)
                .ok_or_else(|| field(&format!("values[{i}].InnerTree"), "expected an object of branches"))?;
            let mut branches: Vec<(&String, &Value)> = inner.iter().collect();
            branches.sort_by_key(|(path, _)| path_key(path));
            let mut items = Vec::new();
            for (path, branch) in branches {
                let list = branch
                    .as_array()
                    .ok_or_else(|| field(&format!("{name} branch {path}"), "expected a list of items"))?;
                count += list.len();
                if count > MAX_ITEMS {
                    return Err(field("values", &format!("more than {MAX_ITEMS} items")));
                }
                for item in list {
                    let kind = item.get("type").and_then(Value::as_str).unwrap_or_default().to_owned();
                    let data = match item.get("data") {
                        Some(Value::String(s)) => s.clone(),
                        Some(other) => other.to_string(),
                        None => return Err(field(&format!("{name} branch {path}"), "item without `data`")),
                    };
                    items.push((kind, data));
                }
            }
            inputs.insert(name.to_owned(), items);
        }
        Ok(Self { pointer, metres_per_unit, inputs })
    }

    fn items(&self, param: &str) -> &[(String, String)] {
        self.inputs.get(param).map_or(&[], Vec::as_slice)
    }

    fn item_error(param: &str, index: usize, problem: String) -> HopsError {
        HopsError::Item { param: param.into(), index, problem }
    }

    /// All items of an input as numbers; each must be finite.
    pub fn numbers(&self, param: &str) -> Result<Vec<f64>, HopsError> {
        self.items(param)
            .iter()
            .enumerate()
            .map(|(i, (_, data))| {
                let text = decode_string(data);
                match text.trim().parse::<f64>() {
                    Ok(v) if v.is_finite() => Ok(v),
                    _ => Err(Self::item_error(param, i, format!("`{}`: expected a finite number", clip(&text)))),
                }
            })
            .collect()
    }

    /// An item input as a number, or `default` when absent.
    pub fn number(&self, param: &str, default: f64) -> Result<f64, HopsError> {
        let values = self.numbers(param)?;
        match values.as_slice() {
            [] => Ok(default),
            [v] => Ok(*v),
            many => {
                Err(HopsError::Input { param: param.into(), problem: format!("{} items: expected one", many.len()) })
            }
        }
    }

    /// An item input as text (the data is a JSON string), if given.
    pub fn text(&self, param: &str) -> Result<Option<String>, HopsError> {
        match self.items(param) {
            [] => Ok(None),
            [(_, data)] => Ok(Some(decode_string(data))),
            many => {
                Err(HopsError::Input { param: param.into(), problem: format!("{} items: expected one", many.len()) })
            }
        }
    }

    /// All items of an input as planes, origins scaled to metres.
    pub fn planes(&self, param: &str) -> Result<Vec<Pose>, HopsError> {
        self.items(param)
            .iter()
            .enumerate()
            .map(|(i, (_, data))| {
                let bad = |problem: String| Self::item_error(param, i, problem);
                let value: Value =
                    serde_json::from_str(&decode_string(data)).map_err(|e| bad(format!("not a plane: {e}")))?;
                let vector = |key: &str| -> Result<Vector, HopsError> {
                    let v = value.get(key).ok_or_else(|| bad(format!("missing `{key}`")))?;
                    let c = |k: &str| v.get(k).and_then(Value::as_f64).filter(|x| x.is_finite()).map(|x| x as f32);
                    match (c("X"), c("Y"), c("Z")) {
                        (Some(x), Some(y), Some(z)) => Ok(Vector::new(x, y, z)),
                        _ => Err(bad(format!("`{key}`: expected finite X, Y, Z"))),
                    }
                };
                let origin = vector("Origin")? * self.metres_per_unit;
                let (x, y) = (vector("XAxis")?, vector("YAxis")?);
                let x = x.try_normalize().ok_or_else(|| bad("XAxis is zero".into()))?;
                let y = (y - x * x.dot(y))
                    .try_normalize()
                    .ok_or_else(|| bad("YAxis is zero or parallel to XAxis".into()))?;
                Ok(Pose::from_parts(origin, Rotation::from_mat3(&Mat3::from_cols(x, y, x.cross(y))).normalize()))
            })
            .collect()
    }
}

/// Item `data` holds JSON inside a string; text is double-quoted inside it. Numbers and
/// booleans sometimes come bare. Returns the decoded string, or the raw data.
fn decode_string(data: &str) -> String {
    serde_json::from_str::<String>(data).unwrap_or_else(|_| data.to_owned())
}

fn clip(text: &str) -> String {
    text.chars().take(40).collect()
}

/// One output: a single branch `0` of typed items.
pub(crate) fn output(name: &str, kind: &str, data: impl IntoIterator<Item = String>) -> Value {
    let items: Vec<Value> = data.into_iter().map(|d| json!({"type": kind, "data": d})).collect();
    json!({"ParamName": name, "InnerTree": {"0": items}})
}

/// A `System.String` item's data: the text as a JSON string.
pub(crate) fn string_data(text: &str) -> String {
    serde_json::to_string(text).expect("strings serialise")
}

/// A report as a `System.String` item: its JSON, as a JSON string.
pub(crate) fn report_data(report: &impl serde::Serialize) -> String {
    string_data(&serde_json::to_string(report).expect("reports serialise"))
}

/// A plane in the Hops JSON shape, origin in model units.
pub(crate) fn plane_json(pose: &Pose, metres_per_unit: f32) -> String {
    let v = |v: Vector| json!({"X": v.x, "Y": v.y, "Z": v.z});
    let o = pose.translation / metres_per_unit;
    let r = pose.rotation;
    json!({"Origin": v(o), "XAxis": v(r * Vector::X), "YAxis": v(r * Vector::Y), "ZAxis": v(r * Vector::Z)}).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn branches_flatten_in_path_order() {
        let request = json!({"pointer": "/settle", "values": [{"ParamName": "SizeX", "InnerTree": {
            "{1}": [{"type": "System.Double", "data": "3"}],
            "{0;1}": [{"type": "System.Double", "data": "2"}],
            "{0}": [{"type": "System.Double", "data": "1"}]}}]});
        let r = SolveRequest::parse(&request).unwrap();
        assert_eq!(r.pointer, "settle");
        assert_eq!(r.numbers("SizeX").unwrap(), [1.0, 2.0, 3.0]);
    }

    #[test]
    fn text_is_json_inside_a_string() {
        let request = json!({"pointer": "settle", "values": [{"ParamName": "Plan", "InnerTree": {"0": [{"type": "System.String", "data": "\"{\\\"steps\\\": []}\""}]}}]});
        assert_eq!(SolveRequest::parse(&request).unwrap().text("Plan").unwrap().unwrap(), "{\"steps\": []}");
    }

    #[test]
    fn every_rhino_length_unit_converts_and_others_are_named() {
        for (units, metres) in [
            ("Angstroms", 1e-10),
            ("Nanometers", 1e-9),
            ("Microns", 1e-6),
            ("Millimeters", 1e-3),
            ("Centimeters", 1e-2),
            ("Decimeters", 0.1),
            ("Meters", 1.0),
            ("Dekameters", 10.0),
            ("Hectometers", 100.0),
            ("Kilometers", 1000.0),
            ("Megameters", 1e6),
            ("Gigameters", 1e9),
            ("Microinches", 2.54e-8),
            ("Mils", 2.54e-5),
            ("Inches", 0.0254),
            ("Feet", 0.3048),
            ("Yards", 0.9144),
            ("Miles", 1609.344),
            ("PrinterPoints", 0.0254 / 72.0),
            ("PrinterPicas", 0.0254 / 6.0),
            ("NauticalMiles", 1852.0),
            ("AstronomicalUnits", 1.495_978_707e11),
            ("LightYears", 9.460_730_472_580_8e15),
            ("Parsecs", 3.085_677_581e16),
        ] {
            let got = f64::from(units_to_metres(units).unwrap_or_else(|| panic!("{units} is not converted")));
            assert!((got / metres - 1.0).abs() < 1e-6, "{units}: {got} m, expected {metres}");
        }
        for unitless in ["None", "CustomUnits", "Unset", "Furlongs"] {
            let request = json!({"pointer": "settle", "modelunits": unitless, "values": []});
            let err = SolveRequest::parse(&request).unwrap_err().to_string();
            assert!(err.contains("modelunits") && err.contains(unitless), "{err}");
        }
    }

    #[test]
    fn millimetre_planes_become_metres() {
        let plane = r#"{"Origin":{"X":1000.0,"Y":0.0,"Z":50.0},"XAxis":{"X":1,"Y":0,"Z":0},"YAxis":{"X":0,"Y":1,"Z":0},"ZAxis":{"X":0,"Y":0,"Z":1},"Normal":{"X":0,"Y":0,"Z":1}}"#;
        let request = json!({"pointer": "settle", "modelunits": "Millimeters", "values": [{"ParamName": "Planes", "InnerTree": {"{0}": [{"type": "Rhino.Geometry.Plane", "data": plane}]}}]});
        let poses = SolveRequest::parse(&request).unwrap().planes("Planes").unwrap();
        assert!((poses[0].translation - Vector::new(1.0, 0.0, 0.05)).length() < 1e-6);
    }
}
