use serde::Serialize;

/// Hops' "list" access: any number of items.
pub const LIST: i32 = 2_147_483_647;

/// One input or output of a component, as Hops describes it.
#[derive(Clone, Debug, Serialize)]
#[serde(rename_all = "PascalCase")]
pub struct Param {
    /// Name, as in `ParamName` of requests.
    pub name: String,
    /// Short name shown on the component.
    pub nickname: String,
    /// Tooltip.
    pub description: String,
    /// Grasshopper type: `Number`, `Boolean`, `Text`, `Plane`, `Integer`.
    pub param_type: String,
    /// Fewest items.
    pub at_least: i32,
    /// Most items: 1 for item access, [`LIST`] for lists.
    pub at_most: i32,
    /// Default value, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub default: Option<serde_json::Value>,
}

fn param(name: &str, nickname: &str, description: &str, param_type: &str, at_least: i32, at_most: i32) -> Param {
    Param {
        name: name.into(),
        nickname: nickname.into(),
        description: description.into(),
        param_type: param_type.into(),
        at_least,
        at_most,
        default: None,
    }
}

/// A component's metadata, as served at `GET /<name>`.
#[derive(Clone, Debug, Serialize)]
#[serde(rename_all = "PascalCase")]
pub struct Component {
    /// Path of the component, e.g. `/settle`.
    pub uri: String,
    /// Name.
    pub name: String,
    /// Short name.
    pub nickname: String,
    /// What it does.
    pub description: String,
    /// Grasshopper tab.
    pub category: String,
    /// Grasshopper panel.
    pub subcategory: String,
    /// Inputs.
    pub inputs: Vec<Param>,
    /// Outputs.
    pub outputs: Vec<Param>,
}

fn with_default(mut p: Param, v: serde_json::Value) -> Param {
    p.default = Some(v);
    p
}

/// The structure: boxes as planes and sizes, in their order, or a plan.
fn boxes_inputs() -> Vec<Param> {
    vec![
        param("Planes", "P", "Box centre planes (model units); with SizeX/SizeY/SizeZ", "Plane", 0, LIST),
        param(
            "SizeX",
            "X",
            "Box sizes along each plane's X axis (model units); one value serves all",
            "Number",
            0,
            LIST,
        ),
        param("SizeY", "Y", "Box sizes along each plane's Y axis (model units)", "Number", 0, LIST),
        param("SizeZ", "Z", "Box sizes along each plane's Z axis (model units)", "Number", 0, LIST),
        // Hops gives item access to `AtLeast 1, AtMost 1` only (and then runs one solve per item
        // of a list or branch), and marks an input optional only at `AtLeast 0`: an item input
        // without a default would be required, and Grasshopper would refuse to solve the Planes
        // route ("failed to collect data") unless Plan were connected too. So Plan is a list of at
        // most one; the item inputs of each component carry their default, which Grasshopper
        // supplies when they are left unconnected.
        param("Plan", "J", "Instead of boxes: a Mason plan, block list or COMPAS JSON, in metres", "Text", 0, 1),
    ]
}

fn structure_inputs() -> Vec<Param> {
    // The defaults a solve applies to inputs left out, as the CLI's.
    let defaults = mason_stability::StabilityConfig::default();
    let mut inputs = boxes_inputs();
    inputs.extend([
        with_default(param("Seconds", "S", "Seconds to simulate", "Number", 1, 1), defaults.seconds.into()),
        with_default(
            param("MaxDisplacement", "D", "Largest displacement that still stands, mm", "Number", 1, 1),
            defaults.max_displacement_mm.into(),
        ),
        with_default(
            param("MaxRotation", "R", "Largest rotation that still stands, degrees", "Number", 1, 1),
            defaults.max_rotation_deg.into(),
        ),
    ]);
    inputs
}

/// Where the robot stands and where it picks parts up.
fn robot_inputs() -> [Param; 2] {
    [
        param(
            "Base",
            "B",
            "The robot base's plane (model units): where the arm stands on the ground and which way it faces; default the world's",
            "Plane",
            0,
            1,
        ),
        param(
            "Station",
            "T",
            "Where parts are picked up: the pickup table's top centre (its origin; the table stays square to the base)",
            "Plane",
            0,
            1,
        ),
    ]
}

fn order_inputs() -> Vec<Param> {
    let mut inputs = boxes_inputs();
    inputs.push(with_default(
        param("Robot", "R", "Confirm the order with the robot (a build); false: the physics only", "Boolean", 1, 1),
        true.into(),
    ));
    inputs.extend(robot_inputs());
    inputs
}

fn build_inputs() -> Vec<Param> {
    let mut inputs = boxes_inputs();
    inputs.push(with_default(
        param(
            "Placer",
            "L",
            "Who sets each part down: scripted, or a shipped policy by name (e.g. place-structure)",
            "Text",
            1,
            1,
        ),
        crate::build::SCRIPTED.into(),
    ));
    inputs.extend(robot_inputs());
    inputs
}

/// The component at `/<name>`, if the server offers one.
pub fn component(name: &str) -> Option<Component> {
    components().into_iter().find(|c| c.uri.trim_start_matches('/') == name)
}

/// The components this server offers.
pub fn components() -> Vec<Component> {
    vec![
        Component {
            uri: "/settle".into(),
            name: "Mason Settle".into(),
            nickname: "Settle".into(),
            description: "Simulate the structure for some seconds; where does every part end up, and does it stand?"
                .into(),
            category: "Mason".into(),
            subcategory: "Stability".into(),
            inputs: structure_inputs(),
            outputs: vec![
                param("Planes", "P", "Settled box planes (model units)", "Plane", 0, LIST),
                param("Displacements", "D", "How far each part moved (model units)", "Number", 0, LIST),
                param("Rotations", "R", "How far each part turned, degrees", "Number", 0, LIST),
                param("Stable", "S", "Whether every part stayed within the thresholds", "Boolean", 1, 1),
                param(
                    "FirstMovers",
                    "F",
                    "Indices of the parts that moved first: where a failure starts",
                    "Integer",
                    0,
                    LIST,
                ),
                param("Report", "J", "The full report as JSON", "Text", 1, 1),
            ],
        },
        Component {
            uri: "/sequence".into(),
            name: "Mason Sequence".into(),
            nickname: "Sequence".into(),
            description: "Build the structure part by part in order; does every partial structure stand?".into(),
            category: "Mason".into(),
            subcategory: "Stability".into(),
            inputs: structure_inputs(),
            outputs: vec![
                param("Stable", "S", "Whether every partial structure stands", "Boolean", 1, 1),
                param(
                    "FirstFailure",
                    "F",
                    "Index of the first part whose placement fails; -1 if none",
                    "Integer",
                    1,
                    1,
                ),
                param("Report", "J", "The full report as JSON", "Text", 1, 1),
            ],
        },
        Component {
            uri: "/build".into(),
            name: "Mason Build".into(),
            nickname: "Build".into(),
            description:
                "Can the UR10 build it? Grasp each box at the pickup station, carry it and place it, in order; \
                          per step: success, errors, disturbance and why a step failed"
                    .into(),
            category: "Mason".into(),
            subcategory: "Construction".into(),
            inputs: build_inputs(),
            outputs: vec![
                param(
                    "Success",
                    "S",
                    "Per step: whether its part ended within tolerance, nothing knocked",
                    "Boolean",
                    0,
                    LIST,
                ),
                param("StepsBuilt", "N", "Steps that succeeded", "Integer", 1, 1),
                param("FirstFailure", "F", "Index of the first step that failed; -1 if none", "Integer", 1, 1),
                param("Failed", "I", "Indices of the steps that failed", "Integer", 0, LIST),
                param(
                    "Failures",
                    "W",
                    "Per step: why it failed (unreachable, no_ik_solution, collision, no_path, slipped, dropped, …), empty if it succeeded",
                    "Text",
                    0,
                    LIST,
                ),
                param(
                    "PositionErrors",
                    "E",
                    "Per step: its part's distance from the target (model units); -1 if never placed",
                    "Number",
                    0,
                    LIST,
                ),
                param(
                    "RotationErrors",
                    "A",
                    "Per step: its part's angle from the target, degrees; -1 if never placed",
                    "Number",
                    0,
                    LIST,
                ),
                param(
                    "Disturbances",
                    "D",
                    "Per step: the largest movement of an earlier part (model units)",
                    "Number",
                    0,
                    LIST,
                ),
                param(
                    "Planes",
                    "P",
                    "Per step: where its part stands when the build is over (its target if it is not in the structure)",
                    "Plane",
                    0,
                    LIST,
                ),
                param(
                    "FailedPlanes",
                    "X",
                    "The target planes of the steps that failed, to colour them",
                    "Plane",
                    0,
                    LIST,
                ),
                param("Report", "J", "The constructability report as JSON", "Text", 1, 1),
            ],
        },
        Component {
            uri: "/order".into(),
            name: "Mason Order".into(),
            nickname: "Order".into(),
            description: "Find a build order: every partial structure stands and the robot places every part; \
                          or the parts that cannot be placed, and why"
                .into(),
            category: "Mason".into(),
            subcategory: "Construction".into(),
            inputs: order_inputs(),
            outputs: vec![
                param("Found", "F", "Whether every part can be placed in Order", "Boolean", 1, 1),
                param(
                    "Order",
                    "O",
                    "The build order as indices into the boxes (those placed, when not found)",
                    "Integer",
                    0,
                    LIST,
                ),
                param("Planes", "P", "The boxes' planes in that order", "Plane", 0, LIST),
                param("Unplaceable", "U", "Indices of the boxes that cannot be placed", "Integer", 0, LIST),
                param(
                    "Reasons",
                    "W",
                    "Why each cannot (floating, unstable, waits_for, unreachable, …)",
                    "Text",
                    0,
                    LIST,
                ),
                param("UnplaceablePlanes", "X", "Their planes, to colour them", "Plane", 0, LIST),
                param("Report", "J", "The search's report as JSON: checks simulated, builds, time", "Text", 1, 1),
            ],
        },
    ]
}
