//! Build-order search: given a structure's parts in any order, find an order in which the robot
//! can place each one and every partial structure stands, or name the parts that cannot be placed
//! and why. The source paper leaves the placement order out of scope; an architect would otherwise
//! find one by hand.
//!
//! The search starts from cheap geometry and confirms with the physics:
//! 1. [`below`]: which parts lie under which (a part's shadow straight down). A part waits for
//!    every part under it, so nothing is ever slid in below a placed part and every part's
//!    supports come first.
//! 2. Of the parts whose supports stand, in order of height and then of the given order, the first
//!    whose partial structure stands under `mason stability`'s check is placed next.
//! 3. The order found is built by the robot (mason-construct, the scripted placer). A step that
//!    fails for a reason the order can change (a collision, no path, a part knocked) moves its
//!    part before the neighbours placed ahead of it, and the search runs again; one that no order
//!    can change (out of reach, no joint solution, not graspable) is reported.
//!
//! - [`find_order`], [`OrderConfig`]: the search and its settings.
//! - [`OrderReport`], [`Unplaceable`]: what it found, and the work it took.
//! - [`OrderError`]: bad input, or a search stopped at its deadline.

mod geometry;
mod search;

pub use geometry::{below, neighbours};
pub use search::{OrderConfig, OrderError, OrderReport, Unplaceable, find_order};
