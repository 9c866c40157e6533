//! Running a component on a parsed request.

use mason_model::PartLibrary;
use mason_stability::{Block, Cancel, StabilityConfig, blocks_from_json};
use serde_json::{Value, json};

use crate::ServerConfig;
use crate::hops::{HopsError, SolveRequest, output, plane_json, report_data};

fn input_error(param: &str, problem: String) -> HopsError {
    HopsError::Input { param: param.into(), problem }
}

/// The structure of a request: `Plan` text, or `Planes` with `SizeX/Y/Z` in model units.
fn blocks(request: &SolveRequest, config: &ServerConfig) -> Result<Vec<Block>, HopsError> {
    let blocks = if let Some(text) = request.text("Plan")? {
        blocks_from_json(&text, "input `Plan`", &PartLibrary::default())?
    } else {
        let planes = request.planes("Planes")?;
        let n = planes.len();
        let mut sizes = Vec::new();
        for param in ["SizeX", "SizeY", "SizeZ"] {
            let values = request.numbers(param)?;
            if values.len() != n && values.len() != 1 {
                return Err(input_error(
                    param,
                    format!("{} items for {n} planes: expected {n} or one for all", values.len()),
                ));
            }
            if let Some(bad) = values.iter().find(|v| **v <= 0.0) {
                return Err(input_error(param, format!("size {bad}: expected a positive length")));
            }
            sizes.push(values);
        }
        planes
            .into_iter()
            .enumerate()
            .map(|(i, pose)| {
                let size = |s: &Vec<f64>| (s[if s.len() == 1 { 0 } else { i }] as f32) * request.metres_per_unit;
                Block::new([size(&sizes[0]), size(&sizes[1]), size(&sizes[2])], pose)
            })
            .collect()
    };
    if blocks.is_empty() {
        return Err(input_error("Planes", "no parts: give Planes with sizes, or a Plan".into()));
    }
    if blocks.len() > config.max_parts {
        return Err(input_error("Planes", format!("{} parts: at most {} per request", blocks.len(), config.max_parts)));
    }
    Ok(blocks)
}

fn stability_config(request: &SolveRequest, config: &ServerConfig) -> Result<StabilityConfig, HopsError> {
    let defaults = StabilityConfig::default();
    let seconds = request.number("Seconds", defaults.seconds.into())? as f32;
    if !(seconds > 0.0 && seconds <= config.max_seconds) {
        return Err(input_error(
            "Seconds",
            format!("{seconds}: expected more than 0 and at most {}", config.max_seconds),
        ));
    }
    let positive = |param: &str, default: f64| -> Result<f32, HopsError> {
        let v = request.number(param, default)?;
        if v > 0.0 { Ok(v as f32) } else { Err(input_error(param, format!("{v}: expected a positive number"))) }
    };
    Ok(StabilityConfig {
        seconds,
        max_displacement_mm: positive("MaxDisplacement", defaults.max_displacement_mm.into())?,
        max_rotation_deg: positive("MaxRotation", defaults.max_rotation_deg.into())?,
        ..defaults
    })
}

/// A request read and checked, ready to simulate.
pub(crate) struct Prepared {
    metres_per_unit: f32,
    work: Work,
}

/// What a component does with the structure.
enum Work {
    Settle(Vec<Block>, StabilityConfig),
    Sequence(Vec<Block>, StabilityConfig),
    Build(Box<crate::build::BuildWork>),
    Order(Box<crate::order::OrderWork>),
}

impl Prepared {
    /// The work it asks for, in part-seconds simulated: what admission weighs, since a small body
    /// may ask for much (192 frictionless blocks for 60 s fit in 14 KB).
    pub(crate) fn part_seconds(&self) -> f64 {
        match &self.work {
            Work::Settle(blocks, settings) | Work::Sequence(blocks, settings) => {
                blocks.len() as f64 * f64::from(settings.seconds)
            }
            Work::Build(build) => build.part_seconds(),
            Work::Order(order) => order.part_seconds(),
        }
    }

    /// Runs the component and builds the Hops answer.
    pub(crate) fn run(&self, cancel: &Cancel) -> Result<Value, HopsError> {
        let unit = self.metres_per_unit;
        let values = match &self.work {
            Work::Settle(blocks, settings) => {
                let report = mason_stability::settle_within(blocks, settings, cancel)?;
                vec![
                    output(
                        "Planes",
                        "Rhino.Geometry.Plane",
                        report.parts.iter().map(|p| plane_json(&p.final_pose(), unit)),
                    ),
                    output(
                        "Displacements",
                        "System.Double",
                        report.parts.iter().map(|p| (p.displacement_mm * 1e-3 / unit).to_string()),
                    ),
                    output("Rotations", "System.Double", report.parts.iter().map(|p| p.rotation_deg.to_string())),
                    output("Stable", "System.Boolean", [report.stable.to_string()]),
                    output("FirstMovers", "System.Int32", report.first_movers.iter().map(usize::to_string)),
                    output("Report", "System.String", [report_data(&report)]),
                ]
            }
            Work::Sequence(blocks, settings) => {
                let report = mason_stability::sequence_within(blocks, settings, cancel)?;
                let first = report.first_failure.map_or(-1, |s| s as i64);
                vec![
                    output("Stable", "System.Boolean", [report.stable.to_string()]),
                    output("FirstFailure", "System.Int32", [first.to_string()]),
                    output("Report", "System.String", [report_data(&report)]),
                ]
            }
            Work::Build(build) => build.run(cancel, unit)?,
            Work::Order(order) => order.run(cancel, unit)?,
        };
        Ok(json!({ "values": values }))
    }
}

/// Reads the structure and settings of the component the request points at.
pub(crate) fn prepare(request: &SolveRequest, config: &ServerConfig) -> Result<Prepared, HopsError> {
    let Some(component) = crate::component(&request.pointer) else {
        let offered: Vec<String> =
            crate::components().iter().map(|c| c.uri.trim_start_matches('/').to_owned()).collect();
        return Err(HopsError::UnknownComponent { name: request.pointer.clone(), offered: offered.join(", ") });
    };
    let names: Vec<&str> = component.inputs.iter().map(|p| p.name.as_str()).collect();
    if let Some(unknown) = request.inputs.keys().find(|k| !names.contains(&k.as_str())) {
        return Err(HopsError::StaleDefinition {
            param: unknown.clone(),
            component: request.pointer.clone(),
            inputs: names.join(", "),
        });
    }
    let blocks = blocks(request, config)?;
    let work = match request.pointer.as_str() {
        "build" => Work::Build(Box::new(crate::build::prepare(request, blocks, &config.policies)?)),
        "order" => Work::Order(Box::new(crate::order::prepare(request, blocks)?)),
        "sequence" => Work::Sequence(blocks, stability_config(request, config)?),
        _ => Work::Settle(blocks, stability_config(request, config)?),
    };
    Ok(Prepared { metres_per_unit: request.metres_per_unit, work })
}
