//! Where a step's part goes among the parts placed before it: what an evaluation breaks its
//! figures down by.

use glam::{Mat3, Quat, Vec2, Vec3};
use mason_model::PartType;
use serde::Serialize;

/// Two parts' vertical ranges overlapping by more than this stand beside each other, m.
const BESIDE_OVERLAP_M: f32 = 0.01;
/// … when their footprints come within this of each other, m (a course's joints are 4 mm, a
/// pier's finger gap 25 mm).
const BESIDE_GAP_M: f32 = 0.03;
/// A part whose top is within this of another's bottom, footprints overlapping, carries it, m.
const ON_GAP_M: f32 = 0.005;

/// A step's situation in its structure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Situation {
    /// Parts placed before it standing beside it in its course.
    pub beside: usize,
    /// Parts placed before it that it stands on.
    pub on: usize,
    /// Its course: 1 on the ground, counted in its own height.
    pub course: usize,
    /// Whether it stands upright (its longest side vertical).
    pub upright: bool,
    /// Its course's direction, degrees in [0, 180).
    pub heading_deg: u32,
}

/// The situation of a part of type `part` at `target` among `placed` (poses of parts of the same
/// type placed before it).
pub fn situation(part: &PartType, target: (Vec3, Quat), placed: &[(Vec3, Quat)]) -> Situation {
    let (bottom, top) = vertical_range(part, target);
    let mut beside = 0;
    let mut on = 0;
    for other in placed {
        let (other_bottom, other_top) = vertical_range(part, *other);
        let gap = footprint_gap(part, target, *other);
        if (other_top - bottom).abs() <= ON_GAP_M && gap < 0.0 {
            on += 1;
        } else if top.min(other_top) - bottom.max(other_bottom) > BESIDE_OVERLAP_M && gap <= BESIDE_GAP_M {
            beside += 1;
        }
    }
    let height = top - bottom;
    let axes = Mat3::from_quat(target.1);
    let size = part.size_m;
    // The longest side's axis vertical: upright.
    let longest = (0..3).max_by(|&a, &b| size[a].total_cmp(&size[b])).unwrap_or(0);
    let upright = axes.col(longest).z.abs() > 0.9;
    // The course runs along the longest horizontal side.
    let horizontal: Vec<usize> = (0..3).filter(|&a| axes.col(a).z.abs() < 0.5).collect();
    let along = horizontal.iter().copied().max_by(|&a, &b| size[a].total_cmp(&size[b])).unwrap_or(0);
    let dir = axes.col(along);
    let heading_deg = (dir.y.atan2(dir.x).to_degrees().rem_euclid(180.0).round() as u32) % 180;
    Situation { beside, on, course: 1 + (bottom / height.max(1e-6)).round().max(0.0) as usize, upright, heading_deg }
}

impl Situation {
    /// The groups this situation counts in: `alone`, `beside 1`, `beside 2`, `on 1`, `on 2`
    /// (two or more), `course 3+`, the heading's quarter (`heading 0-45`, …) and the stance.
    pub fn groups(&self) -> Vec<String> {
        let mut groups = Vec::new();
        if self.beside == 0 && self.on == 0 {
            groups.push("alone".to_owned());
        }
        if self.beside > 0 {
            groups.push(format!("beside {}", self.beside.min(2)));
        }
        if self.on > 0 {
            groups.push(format!("on {}", self.on.min(2)));
        }
        if self.course >= 3 {
            groups.push("course 3+".to_owned());
        }
        let quarter = self.heading_deg / 45;
        groups.push(format!("heading {}-{}", quarter * 45, quarter * 45 + 45));
        groups.push(if self.upright { "upright" } else { "on edge" }.to_owned());
        groups
    }
}

fn vertical_range(part: &PartType, pose: (Vec3, Quat)) -> (f32, f32) {
    let (lo, hi) = part.vertical_extent(pose.1);
    (pose.0.z + lo, pose.0.z + hi)
}

/// The separation of two parts' footprints (rectangles in the ground plane), m: negative when
/// they overlap (by the separating axis theorem on the rectangles' four edge directions).
fn footprint_gap(part: &PartType, a: (Vec3, Quat), b: (Vec3, Quat)) -> f32 {
    let corners = |pose: (Vec3, Quat)| -> Vec<Vec2> {
        part.local_vertices().iter().map(|v| (pose.0 + pose.1 * *v).truncate()).collect()
    };
    let (ca, cb) = (corners(a), corners(b));
    let edges = |pose: (Vec3, Quat)| {
        let m = Mat3::from_quat(pose.1);
        (0..3).map(move |i| m.col(i).truncate()).filter(|d| d.length() > 0.5).map(|d| d.normalize())
    };
    edges(a)
        .chain(edges(b))
        .map(|axis| {
            let span = |c: &[Vec2]| {
                c.iter().map(|p| p.dot(axis)).fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), x| (l.min(x), h.max(x)))
            };
            let ((la, ha), (lb, hb)) = (span(&ca), span(&cb));
            (lb - ha).max(la - hb)
        })
        .fold(f32::NEG_INFINITY, f32::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Stance;

    fn at(x: f32, y: f32, z: f32, stance: Stance) -> (Vec3, Quat) {
        (Vec3::new(x, y, z), stance.rotation())
    }

    #[test]
    fn a_running_bond_walls_steps_are_alone_beside_and_on_two() {
        let part = PartType::default();
        let e = Stance::OnEdge;
        let first = at(0.8, 0.0, 0.1, e);
        let second = at(0.8 + 0.304, 0.0, 0.1, e);
        let alone = situation(&part, first, &[]);
        assert_eq!(alone, Situation { beside: 0, on: 0, course: 1, upright: false, heading_deg: 0 });
        assert_eq!(alone.groups(), ["alone", "heading 0-45", "on edge"]);
        assert_eq!(situation(&part, second, &[first]).beside, 1);
        let upper = situation(&part, at(0.8 + 0.152, 0.0, 0.3, e), &[first, second]);
        assert_eq!((upper.beside, upper.on, upper.course), (0, 2, 2));
        // A part a course up but off to the side is neither.
        let away = situation(&part, at(0.8, 0.5, 0.3, e), &[first, second]);
        assert_eq!((away.beside, away.on, away.course), (0, 0, 2));
    }

    #[test]
    fn stance_heading_and_course_are_read_from_the_pose() {
        let part = PartType::default();
        let upright = (Vec3::new(0.7, 0.0, 0.75), Quat::from_rotation_z(1.0) * Stance::Upright.rotation());
        let s = situation(&part, upright, &[]);
        assert!(s.upright);
        assert_eq!(s.course, 3);
        assert_eq!(s.heading_deg, 57);
        let turned = (Vec3::new(0.7, 0.0, 0.1), Quat::from_rotation_z(3.0) * Stance::OnEdge.rotation());
        assert_eq!(situation(&part, turned, &[]).heading_deg, 172, "a course has no direction: modulo 180°");
    }
}
