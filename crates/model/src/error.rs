use std::path::PathBuf;

/// What can go wrong reading or checking robots, parts and plans.
///
/// Every variant names where the problem is (file, step, field) so a user can fix the input.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A file could not be read or written.
    #[error("cannot access {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A file is not valid JSON, TOML or URDF, or does not have the expected shape.
    #[error("{origin}: malformed {format}: {message}")]
    Parse {
        /// The file, or `<string>` for in-memory input.
        origin: String,
        /// `JSON`, `TOML`, `COMPAS JSON` or `URDF`.
        format: &'static str,
        /// The parser's message, with line and column where the parser gives them.
        message: String,
    },
    /// A file's extension does not say which format it is in.
    #[error("{path}: unknown file format (expected .json or .toml)")]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
    /// One step of a construction plan is invalid.
    #[error("{origin}: step {step}: {field}: {problem}")]
    InvalidStep {
        /// The file, or `<string>`.
        origin: String,
        /// Index of the step, counting from 0.
        step: usize,
        /// The offending field (`part`, `position_m`, `orientation`).
        field: &'static str,
        /// What is wrong and what was expected.
        problem: String,
    },
    /// A plan with no steps: it builds nothing, and its COMPAS form (`[]`) reads back as no plan.
    #[error("{origin}: the plan has no steps: expected at least one")]
    EmptyPlan {
        /// The file, or `<string>`.
        origin: String,
    },
    /// Two parts of a plan overlap at their targets.
    #[error("{origin}: step {second}: part overlaps step {first} by {depth_mm:.1} mm at its target")]
    Overlap {
        /// The file, or `<string>`.
        origin: String,
        /// The earlier step.
        first: usize,
        /// The later step.
        second: usize,
        /// How far the two boxes interpenetrate.
        depth_mm: f32,
    },
    /// A part type in the library is unusable.
    #[error("{origin}: part `{id}`: {field} {problem}")]
    InvalidPart {
        /// The library file, or `<string>`.
        origin: String,
        /// The part type id.
        id: String,
        /// The offending field (`size_m`, `density_kg_m3`, `friction`).
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// A robot description lacks something Mason needs, or has an invalid value.
    #[error("robot `{robot}`: {problem}")]
    InvalidRobot {
        /// The robot's name in its URDF.
        robot: String,
        /// What is missing or wrong.
        problem: String,
    },
}

impl ModelError {
    pub(crate) fn parse(origin: &str, format: &'static str, message: impl ToString) -> Self {
        Self::Parse { origin: origin.to_owned(), format, message: message.to_string() }
    }
}
