//! What lowers a carried part onto its target and lets go: a scripted controller, or a policy
//! learned on the placement task, each acting on what it is told of the parts ([`PlacerScene`]):
//! the simulator's poses, or what the cell's camera estimated.

use glamx::Pose3 as Pose;
use mason_env::neighbours;
use mason_env::observation::{PlacementLayout, placement};
use mason_env::scripted::place_among;
use mason_model::PartType;
use mason_motion::Kinematics;
use mason_sim::{PartId, World};

use crate::ConstructError;

/// One control step of a placer.
#[derive(Clone, Debug, PartialEq)]
pub struct PlacerAction {
    /// Arm joint velocities, rad/s.
    pub arm_rad_s: Vec<f32>,
    /// Open the gripper now (ends the placement).
    pub release: bool,
}

/// What a placer is told of the parts at a control step.
#[derive(Clone, Debug)]
pub struct PlacerScene {
    /// The held part's type.
    pub part_type: PartType,
    /// The held part's pose.
    pub held: Pose,
    /// The other parts on the site (their world ids) and their poses.
    pub placed: Vec<(PartId, Pose)>,
}

impl PlacerScene {
    /// The simulator's poses: the held part and every other part in `world`.
    pub fn truth(world: &World, part: PartId) -> Result<Self, ConstructError> {
        let part_type = world.parts().get(part).ok_or(mason_sim::SimError::NoPart(part))?.part_type.clone();
        let placed = (0..world.parts().len())
            .filter(|&i| i != part)
            .filter_map(|i| world.part_state(i).ok().map(|s| (i, s.pose)))
            .collect();
        Ok(Self { part_type, held: world.part_state(part)?.pose, placed })
    }
}

/// A controller that places the held part.
pub trait Placer {
    /// For reports.
    fn name(&self) -> String;
    /// Called when the part reaches the approach pose.
    fn begin(&mut self, _world: &World, _part: PartId, _target: Pose) {}
    /// The next control step: `world` gives the robot's state (its joints, the TCP), `scene` the
    /// parts.
    fn act(
        &mut self,
        world: &World,
        scene: &PlacerScene,
        target: Pose,
        kinematics: &Kinematics,
    ) -> Result<PlacerAction, ConstructError>;
}

/// The placement task's scripted controller ([`mason_env::scripted::place_among`], the experts
/// every policy learns from): down an open cone, or a funnel among the parts beside the target,
/// steering the part (not the TCP, so the grasp's offset is corrected), letting go within 3 mm.
/// It steers around the parts within 3 cm of the target's footprint, as the task's does.
#[derive(Clone, Debug, Default)]
pub struct ScriptedPlacer;

impl Placer for ScriptedPlacer {
    fn name(&self) -> String {
        "scripted".into()
    }

    fn act(
        &mut self,
        world: &World,
        scene: &PlacerScene,
        target: Pose,
        _kinematics: &Kinematics,
    ) -> Result<PlacerAction, ConstructError> {
        let ids = neighbours(&scene.part_type, target, &scene.placed);
        let near: Vec<Pose> = scene.placed.iter().filter(|(i, _)| ids.contains(i)).map(|(_, pose)| *pose).collect();
        let limits = world.arm_velocity_limits();
        let action = place_among(world, scene.held, &scene.part_type, target, &near, 0.0, &limits)
            .ok_or_else(|| ConstructError::Placer("the world has no robot".into()))?;
        let arm_rad_s = action.iter().zip(&limits).map(|(a, l)| a * l).collect();
        Ok(PlacerAction { arm_rad_s, release: action[limits.len()] < 0.0 })
    }
}

/// Parts farther than this from the target are not shown to a policy, m: no structure it trained on
/// spans more (the generated ones about 1.3 m), and the failed parts the builder clears off the
/// site lie 2 m behind the base.
const NEIGHBOURHOOD_M: f32 = 1.5;

/// A policy as a function: observation in, action in [−1, 1] out.
pub type PolicyFn = Box<dyn FnMut(&[f32]) -> Vec<f32>>;

/// A deterministic policy trained on the placement task (`mason train --task place-gnd`): the
/// same observation (robot state, part pose, the nearest placed parts, target pose) and actions
/// (joint velocities as fractions of the limits, gripper closure; opening releases).
pub struct PolicyPlacer {
    name: String,
    nearest_parts: usize,
    policy: PolicyFn,
}

impl PolicyPlacer {
    /// Wraps `policy` (observation → action in [−1, 1]) expecting `observation_dim` inputs.
    pub fn new(name: String, observation_dim: usize, policy: PolicyFn) -> Result<Self, ConstructError> {
        let Some(layout) = PlacementLayout::without_tactile(observation_dim) else {
            let fixed = PlacementLayout { slots: 0, tactile: 0 }.dim();
            return Err(ConstructError::Placer(format!(
                "policy `{name}` takes {observation_dim} observations: a placement policy takes {fixed} + {} per neighbouring part",
                PlacementLayout::SLOT
            )));
        };
        Ok(Self { name, nearest_parts: layout.slots, policy })
    }
}

impl Placer for PolicyPlacer {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn act(
        &mut self,
        world: &World,
        scene: &PlacerScene,
        target: Pose,
        _kinematics: &Kinematics,
    ) -> Result<PlacerAction, ConstructError> {
        let others: Vec<Pose> = scene
            .placed
            .iter()
            .map(|(_, pose)| *pose)
            .filter(|p| p.translation.distance(target.translation) <= NEIGHBOURHOOD_M)
            .collect();
        let obs = placement(world, scene.held, target, &others, self.nearest_parts, &[])?;
        let action = (self.policy)(&obs);
        let limits = world.arm_velocity_limits();
        if action.len() != limits.len() + 1 || action.iter().any(|a| !a.is_finite()) {
            return Err(ConstructError::Placer(format!(
                "policy `{}` gave {action:?}: expected {} finite actions",
                self.name,
                limits.len() + 1
            )));
        }
        let arm_rad_s = action.iter().zip(&limits).map(|(a, l)| a.clamp(-1.0, 1.0) * l).collect();
        // The task's closure is (a + 1) / 2; below one half the fingers open.
        Ok(PlacerAction { arm_rad_s, release: action[limits.len()] < 0.0 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;
    use mason_model::{DEFAULT_PART, RobotDescription, RobotRoles};
    use mason_sim::SimConfig;

    #[test]
    fn a_policy_sees_the_placement_observation_and_opening_releases() {
        let mut world = World::with_robot(
            SimConfig::default(),
            &RobotDescription::bundled(),
            &RobotRoles::default(),
            Pose::IDENTITY,
        )
        .unwrap();
        let part = PartType::default();
        let held = world.add_part(DEFAULT_PART, &part, Pose::from_translation(Vec3::new(0.8, 0.0, 0.5)));
        let near = world.add_part(DEFAULT_PART, &part, Pose::from_translation(Vec3::new(0.8, 0.31, 0.05)));
        let _far = world.add_part(DEFAULT_PART, &part, Pose::from_translation(Vec3::new(-1.0, -1.0, 0.05)));
        let target = Pose::from_translation(Vec3::new(0.8, 0.0, 0.05));
        let seen = std::rc::Rc::new(std::cell::RefCell::new(Vec::new()));
        let record = seen.clone();
        let mut calls = 0;
        let policy: PolicyFn = Box::new(move |obs| {
            record.borrow_mut().push(obs.to_vec());
            calls += 1;
            let gripper = if calls < 2 { 1.0 } else { -0.5 };
            vec![0.5, 0.0, 0.0, 0.0, 0.0, 0.0, gripper]
        });
        // One neighbour slot: 36 + 9 + 10 + 9.
        let mut placer = PolicyPlacer::new("test".into(), 64, policy).unwrap();
        let kinematics = Kinematics::bundled();
        let scene = PlacerScene::truth(&world, held).unwrap();
        let first = placer.act(&world, &scene, target, &kinematics).unwrap();
        assert!(!first.release);
        assert_eq!(first.arm_rad_s[0], 0.5 * world.arm_velocity_limits()[0]);
        assert!(placer.act(&world, &scene, target, &kinematics).unwrap().release, "a negative gripper action opens");
        let obs = &seen.borrow()[0];
        assert_eq!(obs.len(), 64);
        let near_at = world.part_state(near).unwrap().pose.translation;
        assert_eq!(obs[45], 1.0, "the neighbour's presence flag");
        assert_eq!(&obs[46..49], &near_at.to_array(), "the nearest other part, not the far one");
        assert_eq!(&obs[55..58], &target.translation.to_array());
        let err = PolicyPlacer::new("pendulum".into(), 3, Box::new(|_| vec![])).err().unwrap();
        assert!(matches!(&err, ConstructError::Placer(m) if m.contains("takes 3 observations")), "{err}");
    }
}
