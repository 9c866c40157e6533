//! Structure stability for architects: simulate a structure of parts (no robot) for a fixed time
//! and report where every part ends up, whether it stands, where a failure starts, and whether
//! it can be built in plan order (design §7).
//!
//! - [`Block`], [`blocks_from_plan`], [`plan_from_blocks`], [`blocks_from_json`]: a structure of boxes.
//! - [`settle`], [`StabilityConfig`], [`StabilityReport`]: will it stand, per part, and where a
//!   failure starts; [`sequence`]: can it be built in plan order; [`Cancel`]: a deadline.
//! - [`StabilityError`]: what can go wrong.
//!
//! ```
//! use mason_stability::{Block, StabilityConfig, settle};
//! use rapier3d::math::{Pose, Vector};
//! let blocks = vec![Block::new([0.3, 0.2, 0.1], Pose::from_translation(Vector::new(0.0, 0.0, 0.05)))];
//! let report = settle(&blocks, &StabilityConfig::default()).unwrap();
//! assert!(report.stable);
//! ```

mod block;
mod error;
mod settle;

pub use block::{Block, blocks_from_json, blocks_from_plan, plan_from_blocks};
pub use error::StabilityError;
pub use settle::{
    Cancel, MAX_INTERPENETRATION_M, PartOutcome, SequenceReport, SequenceStep, StabilityConfig, StabilityReport,
    check_structure, sequence, sequence_with_progress, sequence_within, settle, settle_within,
};
