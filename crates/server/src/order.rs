//! The `order` component: an order in which the robot can build the boxes and every partial
//! structure stands, or the parts that cannot be placed and why (mason-order).

use mason_order::{OrderConfig, OrderReport};
use mason_stability::{Block, Cancel};
use rapier3d::math::Pose;
use serde_json::Value;

use crate::hops::{HopsError, SolveRequest, output, plane_json, report_data, string_data};

/// Partial structures an order search may simulate, per part: admission counts each a few
/// seconds of a growing structure.
const SECONDS_PER_PART: f64 = 20.0;

/// An order request read and checked.
pub(crate) struct OrderWork {
    /// The boxes in the robot's frame, as given.
    blocks: Vec<Block>,
    /// The boxes in the document, metres.
    targets: Vec<Pose>,
    config: OrderConfig,
}

/// Reads an order request: the boxes in any order, whether to confirm with the robot, its base and
/// its station.
pub(crate) fn prepare(request: &SolveRequest, blocks: Vec<Block>) -> Result<OrderWork, HopsError> {
    let robot = match request.text("Robot")?.as_deref().map(str::trim) {
        None | Some("true" | "True") => true,
        Some("false" | "False") => false,
        Some(other) => {
            return Err(HopsError::Input {
                param: "Robot".into(),
                problem: format!("`{}`: expected true or false", other.chars().take(20).collect::<String>()),
            });
        }
    };
    let (base, build) = crate::build::robot_frame(request)?;
    let to_robot = base.inverse();
    let targets = blocks.iter().map(|b| b.pose).collect();
    let blocks = blocks.into_iter().map(|b| Block { pose: to_robot * b.pose, ..b }).collect();
    Ok(OrderWork { blocks, targets, config: OrderConfig { robot, build, ..OrderConfig::default() } })
}

impl OrderWork {
    /// The work it asks for, in part-seconds, as the stability components count it.
    pub(crate) fn part_seconds(&self) -> f64 {
        self.blocks.len() as f64 * SECONDS_PER_PART
    }

    /// Searches and gives the outputs.
    pub(crate) fn run(&self, cancel: &Cancel, metres_per_unit: f32) -> Result<Vec<Value>, HopsError> {
        let report = mason_order::find_order(&self.blocks, &self.config, cancel).map_err(|e| match e {
            mason_order::OrderError::Stability(e) => HopsError::Stability(e),
            mason_order::OrderError::Build(e) => HopsError::Build(e),
            other => HopsError::Input { param: "Planes".into(), problem: other.to_string() },
        })?;
        Ok(self.outputs(&report, metres_per_unit))
    }

    fn outputs(&self, report: &OrderReport, unit: f32) -> Vec<Value> {
        vec![
            output("Found", "System.Boolean", [report.found.to_string()]),
            output("Order", "System.Int32", report.order.iter().map(usize::to_string)),
            output("Planes", "Rhino.Geometry.Plane", report.order.iter().map(|&i| plane_json(&self.targets[i], unit))),
            output("Unplaceable", "System.Int32", report.unplaceable.iter().map(|u| u.part.to_string())),
            output(
                "Reasons",
                "System.String",
                report.unplaceable.iter().map(|u| string_data(&format!("{}: {}", u.reason, u.detail))),
            ),
            output(
                "UnplaceablePlanes",
                "Rhino.Geometry.Plane",
                report.unplaceable.iter().map(|u| plane_json(&self.targets[u.part], unit)),
            ),
            output("Report", "System.String", [report_data(report)]),
        ]
    }
}
