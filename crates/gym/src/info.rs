//! The names of the values the tasks report in a step's info, one constant each: the tasks write
//! them, the goal rewards read them back (and name those they read in
//! [`crate::GoalLayout::info_keys`]), the trainer's and the CLI's evaluations read the final error
//! and the disturbance, and the Python package maps them to and from dicts.

/// Distance from the part (or TCP) to its target, m, every step.
pub const DISTANCE_M: &str = "distance_m";
/// `φ_acc`, the end effector's acceleration cost of the step.
pub const PHI_ACC: &str = "phi_acc";
/// `φ_vel` of the structure's parts at the episode's end.
pub const PHI_VEL: &str = "phi_vel";
/// The placed parts' `δlog` pose errors, summed, at the episode's end.
pub const PLACED_DELTA_LOG_SUM: &str = "placed_delta_log_sum";
/// Parts in the structure (the placed one and those before it), at the episode's end.
pub const PARTS: &str = "parts";
/// The part's final distance from its target, m.
pub const FINAL_ERROR_M: &str = "final_error_m";
/// `φ_f`, the final cost.
pub const FINAL_COST: &str = "final_cost";
/// How far the most disturbed placed part moved, m (structures with placed parts).
pub const DISTURBANCE_M: &str = "disturbance_m";

/// The angle between the part's final orientation and its target's, degrees.
pub const ROTATION_ERROR_DEG: &str = "rotation_error_deg";
/// `place-structure`, at the episode's end: parts placed before it standing beside it.
pub const BESIDE: &str = "beside";
/// … parts placed before it that it stands on.
pub const ON: &str = "on";
/// … its course, 1 on the ground.
pub const COURSE: &str = "course";
/// … 1 when it stands upright, 0 on edge.
pub const UPRIGHT: &str = "upright";
/// … its course's direction, degrees in [0, 180).
pub const HEADING_DEG: &str = "heading_deg";
/// With sensed state, at the episode's end: how far the camera's estimates of the part in the
/// fingers were from the truth at worst, each when it was made, mm …
pub const IN_HAND_ERROR_MM: &str = "in_hand_error_mm";
/// … and degrees.
pub const IN_HAND_ERROR_DEG: &str = "in_hand_error_deg";
/// … and the largest error of the placed parts' poses the policy was given, mm.
pub const PLACED_ESTIMATE_ERROR_MM: &str = "placed_estimate_error_mm";

/// Every key a task reports.
pub const ALL: &[&str] = &[
    DISTANCE_M,
    PHI_ACC,
    PHI_VEL,
    PLACED_DELTA_LOG_SUM,
    PARTS,
    FINAL_ERROR_M,
    FINAL_COST,
    DISTURBANCE_M,
    ROTATION_ERROR_DEG,
    BESIDE,
    ON,
    COURSE,
    UPRIGHT,
    HEADING_DEG,
    IN_HAND_ERROR_MM,
    IN_HAND_ERROR_DEG,
    PLACED_ESTIMATE_ERROR_MM,
];
