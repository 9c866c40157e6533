//! The path-finding sanity task of design §3: move the TCP to a target.

use crate::TaskError;
use crate::info as key;
use mason_gym::{BoxSpace, Env, EnvError, GoalLayout, Info, RelativePosition, Step};
use mason_model::{RobotDescription, RobotRoles};
use mason_sim::draw::Drawn;
use mason_sim::scenarios::UPRIGHT_RAD;
use mason_sim::{SimConfig, Snapshot, World};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::math::{Pose, Vector};
use serde::{Deserialize, Serialize};

use crate::cost::{CostConfig, path_cost, phi_acc};

/// Settings of the path-finding task; defaults as design §3.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PathFindingConfig {
    /// Episode length in control steps. Default 40 (2 s at 20 Hz).
    pub steps: usize,
    /// Each arm joint starts uniformly within ± this of the upright pose, rad. Default 0.1.
    pub start_perturbation_rad: f32,
    /// Centre of the target sphere, m, world frame (above the robot's base). Default `[0, 0, 1.15]`.
    pub target_centre_m: [f32; 3],
    /// Radius of the target sphere, m. Default 0.30.
    pub target_radius_m: f32,
    /// Cost weights and normalisers.
    pub cost: CostConfig,
    /// Physics settings.
    pub sim: SimConfig,
}

impl Default for PathFindingConfig {
    fn default() -> Self {
        Self {
            steps: 40,
            start_perturbation_rad: 0.1,
            target_centre_m: [0.0, 0.0, 1.15],
            target_radius_m: 0.30,
            cost: CostConfig::default(),
            sim: SimConfig::default(),
        }
    }
}

/// Observation: `(sin, cos)` of the 6 arm joints and the gripper driver (14), their velocities
/// (7), TCP position (3), TCP rotation in 6-D (6), TCP linear and angular velocity (6), target
/// position (3): 39 numbers. Action: 6 arm joint velocities in `[-1, 1]`, scaled to the limits.
/// Reward per step: `−(0.95 φ_ee + 0.05 φ_acc) / T`, so an episode's return is `−φ_path`.
pub struct PathFinding {
    config: PathFindingConfig,
    world: World,
    start: Snapshot,
    velocity_limits: Vec<f32>,
    observation_space: BoxSpace,
    action_space: BoxSpace,
    episode: Option<Episode>,
}

struct Episode {
    target: Vector,
    steps: usize,
    tcp_velocity: (Vector, Vector),
}

/// Number of observation values.
pub const PATH_FINDING_OBSERVATION_DIM: usize = crate::observation::ROBOT_OBSERVATION_DIM + 3;

impl PathFinding {
    /// The task with the bundled robot.
    pub fn new(config: PathFindingConfig) -> Result<Self, EnvError> {
        crate::cost::check_episode(config.steps, &config.cost)?;
        let world =
            World::with_robot(config.sim.clone(), &RobotDescription::bundled(), &RobotRoles::default(), Pose::IDENTITY)
                .map_err(TaskError::Sim)?;
        let start = world.snapshot();
        let velocity_limits = world.arm_velocity_limits();
        let mut observation_space = BoxSpace::uniform(PATH_FINDING_OBSERVATION_DIM, f32::NEG_INFINITY, f32::INFINITY);
        observation_space.low[..14].fill(-1.0);
        observation_space.high[..14].fill(1.0);
        let action_space = BoxSpace::uniform(velocity_limits.len(), -1.0, 1.0);
        Ok(Self { config, world, start, velocity_limits, observation_space, action_space, episode: None })
    }

    fn observe(&self, target: Vector) -> Result<Vec<f32>, EnvError> {
        let mut obs = crate::observation::robot(&self.world).map_err(TaskError::Sim)?;
        obs.extend(target.to_array());
        Ok(obs)
    }
}

impl PathFinding {
    /// A scripted reference policy with privileged state (the Jacobian controller of the issue):
    /// position-only inverse kinematics for the target, a quarter of the way there each step.
    /// `None` outside an episode.
    pub fn scripted_action(&self) -> Option<Vec<f32>> {
        let target = self.episode.as_ref()?.target;
        Some(crate::scripted::towards(&self.world, crate::scripted::Goal::Point(target), &self.velocity_limits, 0.25))
    }
}

impl PathFinding {
    /// The simulated world, for drawing and inspection.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The current episode's target (a point for path finding), if an episode is running.
    pub fn target(&self) -> Option<Pose> {
        self.episode.as_ref().map(|e| Pose::from_translation(e.target))
    }
}

impl Env for PathFinding {
    /// The scripted reference policy's action ([`Self::scripted_action`]).
    fn expert_action(&self) -> Option<Vec<f32>> {
        self.scripted_action()
    }

    fn observation_space(&self) -> &BoxSpace {
        &self.observation_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.action_space
    }

    fn max_episode_steps(&self) -> usize {
        self.config.steps
    }

    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let p = self.config.start_perturbation_rad;
        let q: Vec<f32> = UPRIGHT_RAD.iter().map(|q| q + rng.random_range(-p..=p)).collect();
        // Uniform in the ball: rejection from its bounding cube.
        let target = loop {
            let v =
                Vector::new(rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0));
            if v.length_squared() <= 1.0 {
                break Vector::from(self.config.target_centre_m) + v * self.config.target_radius_m;
            }
        };
        self.world.restore(&self.start);
        self.world.set_robot_configuration(&q, 0.0).map_err(TaskError::Sim)?;
        self.episode = Some(Episode { target, steps: 0, tcp_velocity: (Vector::ZERO, Vector::ZERO) });
        self.observe(target)
    }

    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        self.action_space.check_action(action)?;
        let episode = self.episode.as_ref().ok_or(EnvError::NotReset)?;
        let target = episode.target;
        let previous = episode.tcp_velocity;
        let velocities: Vec<f32> =
            action.iter().zip(&self.velocity_limits).map(|(a, limit)| a.clamp(-1.0, 1.0) * limit).collect();
        self.world.step_control(&velocities, 0.0).map_err(TaskError::Sim)?;
        let tcp = self.world.tcp_state().map_err(TaskError::Sim)?;
        let now = (tcp.linear_m_s, tcp.angular_rad_s);
        let observation = self.observe(target)?;
        let episode = self.episode.as_mut().expect("checked above");
        episode.steps += 1;
        episode.tcp_velocity = now;
        let truncated = episode.steps >= self.config.steps;
        let mut info = Info::new();
        info.insert(key::DISTANCE_M, f64::from(tcp.pose.translation.distance(target)));
        info.insert(key::PHI_ACC, f64::from(phi_acc(previous, now, &self.config.cost)));
        if truncated {
            info.insert(key::FINAL_ERROR_M, f64::from(tcp.pose.translation.distance(target)));
            self.episode = None;
        }
        let layout = self.goal_layout().expect("path finding is goal-conditioned");
        let reward = self.goal_reward(&observation[layout.achieved], &observation[layout.desired], &info)?;
        Ok(Step { observation, reward, terminated: false, truncated, info })
    }

    /// The arm and the target (a 4 cm cube), from a camera framing the base and the target sphere.
    fn render(&self, width: u32, height: u32) -> Result<Option<mason_gym::Frame>, EnvError> {
        let (c, r) = (Vector::from(self.config.target_centre_m), self.config.target_radius_m);
        let points = [Vector::ZERO, c - Vector::splat(r), c + Vector::splat(r)];
        let ghosts = self.episode.iter().map(|e| Drawn::ghost([0.04; 3], Pose::from_translation(e.target))).collect();
        crate::render::frame(&self.world, ghosts, &points, width, height)
    }

    /// The TCP from the target.
    fn relative_positions(&self) -> Vec<RelativePosition> {
        vec![RelativePosition {
            point: crate::observation::TCP_POSITION.start,
            origin: PATH_FINDING_OBSERVATION_DIM - 3,
            len: 3,
        }]
    }

    /// The TCP position (21..24) is the achieved goal, the target (36..39) the desired one.
    fn goal_layout(&self) -> Option<GoalLayout> {
        let tcp = crate::observation::TCP_POSITION;
        Some(GoalLayout {
            achieved: tcp,
            desired: PATH_FINDING_OBSERVATION_DIM - 3..PATH_FINDING_OBSERVATION_DIM,
            info_keys: &[key::PHI_ACC],
        })
    }

    /// `−(0.95 φ_ee + 0.05 φ_acc) / T`, with `φ_acc` from `info["phi_acc"]`.
    fn goal_reward(&self, achieved: &[f32], desired: &[f32], info: &Info) -> Result<f32, EnvError> {
        let [tcp, target] = [achieved, desired].map(crate::observation::vec3);
        let (Some(tcp), Some(target)) = (tcp, target) else {
            return Err(EnvError::InvalidGoal(format!(
                "goals of {} and {} values: expected positions of 3",
                achieved.len(),
                desired.len()
            )));
        };
        let phi_acc = crate::observation::info_value(info, key::PHI_ACC)? as f32;
        Ok(-path_cost(target, tcp, phi_acc, &self.config.cost) / self.config.steps as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_check_env() {
        let make = || Ok(Box::new(PathFinding::new(PathFindingConfig::default()).unwrap()) as Box<dyn Env>);
        let report = mason_gym::check_env(&make, 1).unwrap();
        assert_eq!(report.steps, 40);
    }

    #[test]
    fn targets_lie_in_the_sphere_and_the_start_near_upright() {
        let mut env = PathFinding::new(PathFindingConfig::default()).unwrap();
        for seed in 0..20 {
            let obs = env.reset(seed).unwrap();
            let target = Vector::new(obs[36], obs[37], obs[38]);
            assert!(target.distance(Vector::new(0.0, 0.0, 1.15)) <= 0.30 + 1e-6, "{target}");
            let q: Vec<f32> = (0..6).map(|i| obs[2 * i].atan2(obs[2 * i + 1])).collect();
            for (a, b) in q.iter().zip(UPRIGHT_RAD) {
                assert!((a - b).abs() <= 0.1 + 1e-5, "joint {a} vs upright {b}");
            }
        }
    }

    #[test]
    fn the_scripted_controller_earns_more_than_standing_still_and_reaches() {
        let mut env = PathFinding::new(PathFindingConfig::default()).unwrap();
        env.reset(3).unwrap();
        let still: f32 = (0..40).map(|_| env.step(&[0.0; 6]).unwrap().reward).sum();
        env.reset(3).unwrap();
        let (mut total, mut final_error) = (0.0, f64::MAX);
        for _ in 0..40 {
            let step = env.step(&env.scripted_action().unwrap()).unwrap();
            total += step.reward;
            if let Some(e) = step.info.get(crate::info::FINAL_ERROR_M) {
                final_error = *e;
            }
        }
        assert!(total > still, "controller {total} vs still {still}");
        assert!(final_error < 0.01, "controller final error {final_error} m");
    }
}
