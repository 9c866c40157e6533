//! Integration tests of the motion crate: kinematics, collisions, planning, timing.

mod kinematics;
mod planning;
