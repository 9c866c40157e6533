//! Hostile JSON for the parsers' property tests: documents shaped like the real ones (their field
//! names, nesting and value kinds), with every value free to be wrong. Shared with the server's
//! tests (`#[path]`), so there is one generator.

use proptest::prelude::*;
use serde_json::{Map, Value};

/// Field names of Mason's plans, part libraries, block lists, COMPAS JSON and Hops requests.
const KEYS: &[&str] = &[
    "name",
    "steps",
    "part",
    "position_m",
    "orientation",
    "w",
    "x",
    "y",
    "z",
    "blocks",
    "size_m",
    "density_kg_m3",
    "friction",
    "parts",
    "dtype",
    "data",
    "guid",
    "frame",
    "point",
    "xaxis",
    "yaxis",
    "xsize",
    "ysize",
    "zsize",
    "pointer",
    "values",
    "ParamName",
    "InnerTree",
    "{0}",
    "0",
    "type",
    "modelunits",
    "absolutetolerance",
    "Origin",
    "XAxis",
    "YAxis",
    "ZAxis",
    "X",
    "Y",
    "Z",
    "Planes",
    "SizeX",
    "SizeY",
    "SizeZ",
    "Seconds",
    "Plan",
];

/// Strings a parser may be handed where it expects something else.
const TEXTS: &[&str] = &[
    "",
    "box",
    "compas.geometry/Box",
    "compas.geometry/Frame",
    "Rhino.Geometry.Plane",
    "System.Double",
    "System.String",
    "Millimeters",
    "Meters",
    "settle",
    "sequence",
    "NaN",
    "1e39",
    "-0",
    "{",
    "[1,2",
    "\"five\"",
    "{\"X\": 1}",
];

fn leaf() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i64>().prop_map(Value::from),
        prop_oneof![any::<f64>(), -2.0f64..2.0, Just(1e308), Just(-1e-320), Just(0.0)]
            .prop_map(|v| serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number)),
        prop::sample::select(TEXTS).prop_map(Value::from),
        "[ -~]{0,12}".prop_map(Value::from),
    ]
}

/// A JSON value of up to a few levels, objects keyed mostly by the real field names.
pub fn hostile_json() -> impl Strategy<Value = Value> {
    leaf().prop_recursive(4, 48, 6, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..6).prop_map(Value::Array),
            prop::collection::vec((prop::sample::select(KEYS), inner), 0..6).prop_map(|fields| Value::Object(
                fields.into_iter().map(|(k, v)| (k.to_owned(), v)).collect::<Map<_, _>>()
            )),
        ]
    })
}

/// Cases per parser: 10,000 (CI), or `MASON_HOSTILE_CASES` (the benchmark runs 10⁵ in all).
pub fn cases() -> u32 {
    std::env::var("MASON_HOSTILE_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(10_000)
}
