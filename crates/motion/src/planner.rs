//! Collision-free joint-space paths: RRT-Connect (Kuffner & LaValle 2000) with shortcut smoothing.
//!
//! Written on our collision checker rather than taken from a crate: the maintained Rust planners
//! (`rrt`, `pathfinding`) carry neither seeded sampling nor a time budget, and the algorithm is
//! a hundred lines.

use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::{CollisionChecker, Contact, Kinematics, Scene};

/// Planner settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerConfig {
    /// Longest tree edge, rad (largest joint change). Default 0.3.
    pub step_rad: f32,
    /// Collision-check resolution along edges, rad. Default 0.02 (≈ 2 cm at the UR10's reach).
    pub resolution_rad: f32,
    /// Samples are drawn within the joint limits intersected with ± this around the midpoint of
    /// start and goal, rad (the UR's ±2π wrists would otherwise spread the search thin). Default π.
    pub sampling_half_width_rad: f32,
    /// Tree-growing iterations before giving up. Default 5000.
    pub max_iterations: usize,
    /// Wall-clock budget, s. Default 2.
    pub time_budget_s: f32,
    /// Shortcut attempts on the found path. Default 100.
    pub shortcut_attempts: usize,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            step_rad: 0.3,
            resolution_rad: 0.02,
            sampling_half_width_rad: std::f32::consts::PI,
            max_iterations: 5000,
            time_budget_s: 2.0,
            shortcut_attempts: 100,
        }
    }
}

/// Why no path was found.
#[derive(Clone, Debug, PartialEq, Serialize, thiserror::Error)]
#[serde(tag = "kind", rename_all = "snake_case")]
#[non_exhaustive]
pub enum PlanError {
    /// The start configuration is in collision.
    #[error("the start configuration collides: {contact}")]
    StartInCollision {
        /// What it hits.
        contact: Contact,
    },
    /// The goal configuration is in collision.
    #[error("the goal configuration collides: {contact}")]
    GoalInCollision {
        /// What it hits.
        contact: Contact,
    },
    /// The search ran out of iterations or time.
    #[error("no collision-free path found in {iterations} iterations ({elapsed_ms:.0} ms)")]
    NotFound {
        /// Iterations run.
        iterations: usize,
        /// Time spent, ms.
        elapsed_ms: f64,
    },
}

/// A planned path and how it was found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlannedPath {
    /// Waypoints from start to goal (joint angles, rad).
    pub waypoints: Vec<Vec<f32>>,
    /// Tree-growing iterations (0 when the straight segment was free).
    pub iterations: usize,
    /// Planning time, ms.
    pub planning_ms: f64,
}

struct Tree {
    nodes: Vec<Vec<f32>>,
    parents: Vec<usize>,
}

impl Tree {
    fn new(root: &[f32]) -> Self {
        Self { nodes: vec![root.to_vec()], parents: vec![usize::MAX] }
    }

    fn nearest(&self, q: &[f32]) -> usize {
        let d = |n: &[f32]| n.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum::<f32>();
        (0..self.nodes.len())
            .min_by(|&a, &b| d(&self.nodes[a]).total_cmp(&d(&self.nodes[b])))
            .expect("trees have a root")
    }

    fn path_to_root(&self, mut i: usize) -> Vec<Vec<f32>> {
        let mut path = vec![];
        while i != usize::MAX {
            path.push(self.nodes[i].clone());
            i = self.parents[i];
        }
        path
    }
}

enum Extend {
    Reached(usize),
    Advanced(usize),
    Trapped,
}

/// Plans collision-free paths for one arm.
pub struct Planner<'a> {
    checker: &'a CollisionChecker,
    config: PlannerConfig,
    /// Kinematics and crossing heights for up-across-down paths, tried before the search.
    over: Option<(&'a Kinematics, &'a [f32])>,
}

impl<'a> Planner<'a> {
    /// A planner on `checker`.
    pub fn new(checker: &'a CollisionChecker, config: PlannerConfig) -> Self {
        Self { checker, config, over: None }
    }

    /// Where the straight segment is blocked, first try the pick-and-place path most moves want:
    /// straight up from the start, across, straight down to the goal, crossing at each of
    /// `heights` (m) above the higher of the two TCPs in turn; search only if none is free.
    pub fn with_paths_over(mut self, kinematics: &'a Kinematics, heights: &'a [f32]) -> Self {
        self.over = Some((kinematics, heights));
        self
    }

    /// The settings.
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// A collision-free path from `start` to `goal` in `scene` (obstacles in `ignore` skipped),
    /// shortcut-smoothed; randomness from `seed` only.
    pub fn plan(
        &self,
        start: &[f32],
        goal: &[f32],
        scene: &Scene,
        ignore: &[usize],
        seed: u64,
    ) -> Result<PlannedPath, PlanError> {
        let started = Instant::now();
        let elapsed_ms = || started.elapsed().as_secs_f64() * 1e3;
        if let Some(contact) = self.checker.check(start, scene, ignore) {
            return Err(PlanError::StartInCollision { contact });
        }
        if let Some(contact) = self.checker.check(goal, scene, ignore) {
            return Err(PlanError::GoalInCollision { contact });
        }
        let free = |a: &[f32], b: &[f32]| {
            self.checker.check_segment(a, b, self.config.resolution_rad, scene, ignore).is_none()
        };
        if free(start, goal) {
            return Ok(PlannedPath {
                waypoints: vec![start.to_vec(), goal.to_vec()],
                iterations: 0,
                planning_ms: elapsed_ms(),
            });
        }
        if let Some((kinematics, heights)) = self.over
            && let Some(waypoints) = self.path_over(kinematics, heights, start, goal, &free)
        {
            return Ok(PlannedPath { waypoints, iterations: 0, planning_ms: elapsed_ms() });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let bounds: Vec<(f32, f32)> = self
            .checker
            .chain()
            .joints
            .iter()
            .zip(start.iter().zip(goal))
            .map(|(j, (s, g))| {
                let mid = 0.5 * (s + g);
                let half = self.config.sampling_half_width_rad.max(0.5 * (s - g).abs());
                (j.lower.max(mid - half), j.upper.min(mid + half))
            })
            .collect();
        let budget = Duration::from_secs_f32(self.config.time_budget_s.max(0.0));
        let mut trees = [Tree::new(start), Tree::new(goal)];
        for iteration in 1..=self.config.max_iterations {
            if started.elapsed() > budget {
                return Err(PlanError::NotFound { iterations: iteration, elapsed_ms: elapsed_ms() });
            }
            let sample: Vec<f32> = bounds.iter().map(|(lo, hi)| rng.random_range(*lo..=*hi)).collect();
            let (grow, other) = if iteration % 2 == 1 { (0, 1) } else { (1, 0) };
            let new = match self.extend(&mut trees[grow], &sample, &free) {
                Extend::Trapped => continue,
                Extend::Reached(i) | Extend::Advanced(i) => i,
            };
            let target = trees[grow].nodes[new].clone();
            // Connect: extend the other tree towards the new node until it reaches it or is stuck.
            loop {
                match self.extend(&mut trees[other], &target, &free) {
                    Extend::Advanced(_) => continue,
                    Extend::Trapped => break,
                    Extend::Reached(j) => {
                        let mut from_grow = trees[grow].path_to_root(new);
                        let mut from_other = trees[other].path_to_root(j);
                        from_grow.reverse();
                        from_grow.extend(from_other.drain(1..));
                        if grow == 1 {
                            from_grow.reverse();
                        }
                        let waypoints = self.shortcut(from_grow, &free, &mut rng);
                        return Ok(PlannedPath { waypoints, iterations: iteration, planning_ms: elapsed_ms() });
                    }
                }
            }
        }
        Err(PlanError::NotFound { iterations: self.config.max_iterations, elapsed_ms: elapsed_ms() })
    }

    /// The first collision-free up-across-down path (see [`Planner::with_paths_over`]).
    fn path_over(
        &self,
        kinematics: &Kinematics,
        heights: &[f32],
        start: &[f32],
        goal: &[f32],
        free: &impl Fn(&[f32], &[f32]) -> bool,
    ) -> Option<Vec<Vec<f32>>> {
        let (from, to) = (kinematics.forward(start), kinematics.forward(goal));
        for h in heights {
            let z = from.translation.z.max(to.translation.z) + h;
            let lifted = |pose: glamx::Pose3| {
                glamx::Pose3::from_parts(glam::Vec3::new(pose.translation.x, pose.translation.y, z), pose.rotation)
            };
            let Some(up) = kinematics.nearest(&lifted(from), start) else { continue };
            let Some(over) = kinematics.nearest(&lifted(to), &up) else { continue };
            // The goal's own configuration must be reached from above it without a wrist flip.
            if crate::joint_distance(&over, goal) > 1.5 {
                continue;
            }
            let waypoints = vec![start.to_vec(), up, over, goal.to_vec()];
            if waypoints.windows(2).all(|w| free(&w[0], &w[1])) {
                return Some(waypoints);
            }
        }
        None
    }

    fn extend(&self, tree: &mut Tree, target: &[f32], free: &impl Fn(&[f32], &[f32]) -> bool) -> Extend {
        let near = tree.nearest(target);
        let from = &tree.nodes[near];
        let longest = from.iter().zip(target).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
        let (to, reached) = if longest <= self.config.step_rad {
            (target.to_vec(), true)
        } else {
            let t = self.config.step_rad / longest;
            (from.iter().zip(target).map(|(a, b)| a + (b - a) * t).collect(), false)
        };
        if !free(from, &to) {
            return Extend::Trapped;
        }
        tree.nodes.push(to);
        tree.parents.push(near);
        let i = tree.nodes.len() - 1;
        if reached { Extend::Reached(i) } else { Extend::Advanced(i) }
    }

    /// Random shortcuts: join two waypoints directly where the segment between them is free.
    fn shortcut(
        &self,
        mut path: Vec<Vec<f32>>,
        free: &impl Fn(&[f32], &[f32]) -> bool,
        rng: &mut ChaCha8Rng,
    ) -> Vec<Vec<f32>> {
        for _ in 0..self.config.shortcut_attempts {
            if path.len() <= 2 {
                break;
            }
            let i = rng.random_range(0..path.len() - 2);
            let j = rng.random_range(i + 2..path.len());
            if free(&path[i], &path[j]) {
                path.drain(i + 1..j);
            }
        }
        path
    }
}
