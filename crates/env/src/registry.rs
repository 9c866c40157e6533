//! The task registry behind `mason env list` and `mason env check`.

use mason_gym::{Env, EnvError, Pendulum, PointMassReach};

use crate::{PathFinding, Placement, PlacementConfig, PlacementVariant};

/// A registered task.
#[derive(Clone, Copy, Debug)]
pub struct TaskInfo {
    /// Name, as on the command line.
    pub name: &'static str,
    /// One line on what it is.
    pub description: &'static str,
    /// Whether it runs the physics simulator.
    pub physics: bool,
    /// Its episode length T in control steps at the default settings (Gymnasium's
    /// `max_episode_steps`); a task's `steps` setting may change it.
    pub steps: usize,
}

/// Every registered task.
pub const TASKS: &[TaskInfo] = &[
    TaskInfo {
        name: "path-finding",
        description: "move the TCP to a target in a 0.30 m sphere 1.15 m up; T = 40 (design §3)",
        physics: true,
        steps: 40,
    },
    TaskInfo {
        name: "place-gnd",
        description: "the paper's gnd: carry a part held at floor level 0.5 m onto a target on the ground; T = 100 (design §3)",
        physics: true,
        steps: 100,
    },
    TaskInfo {
        name: "place-air",
        description: "the paper's air: as place-gnd, the part starting 0.30 m above the ground (design §3)",
        physics: true,
        steps: 100,
    },
    TaskInfo {
        name: "place-wall",
        description: "Mason's: among up to 3 parts placed before it (beside or under), starting above them",
        physics: true,
        steps: 100,
    },
    TaskInfo {
        name: "place-structure",
        description: "Mason's: the next part of a generated structure (walls, corners, pyramids, stairs, towers, piers), handed over as `mason build` does, every placed part observed",
        physics: true,
        steps: 100,
    },
    TaskInfo {
        name: "pendulum",
        description: "toy: Gymnasium's Pendulum-v1 swing-up, no physics engine",
        physics: false,
        steps: 200,
    },
    TaskInfo {
        name: "point-mass",
        description: "toy: push a point mass to a goal in the unit square",
        physics: false,
        steps: 100,
    },
];

/// Builds a task by name; `config_toml` overrides its settings (tasks with settings only).
pub fn make(name: &str, config_toml: Option<&str>) -> Result<Box<dyn Env>, EnvError> {
    match (name, config_toml) {
        ("path-finding" | "place-gnd" | "place-air" | "place-wall" | "place-structure", config) => {
            Ok(match SimTask::with_settings(name, config)? {
                SimTask::PathFinding(e) => e as Box<dyn Env>,
                SimTask::Placement(e) => e,
            })
        }
        ("pendulum", None) => Ok(Box::new(Pendulum::default())),
        ("point-mass", None) => Ok(Box::new(PointMassReach::default())),
        ("pendulum" | "point-mass", Some(_)) => Err(EnvError::InvalidTask(format!("task `{name}` takes no settings"))),
        _ => {
            let known: Vec<&str> = TASKS.iter().map(|t| t.name).collect();
            Err(EnvError::InvalidTask(format!("unknown task `{name}` (known: {})", known.join(", "))))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PathFindingConfig;

    #[test]
    fn every_registered_task_passes_check_env() {
        for task in TASKS {
            let make_env = || make(task.name, None);
            mason_gym::check_env(&make_env, 1).unwrap_or_else(|e| panic!("{}: {e}", task.name));
        }
    }

    /// The figures a task's description states are its settings' (issue 38: place-wall's said "up
    /// to 2 parts" when it placed among 3).
    #[test]
    fn every_task_description_states_its_own_settings() {
        let describe = |name: &str| TASKS.iter().find(|t| t.name == name).unwrap().description;
        let path = PathFindingConfig::default();
        let (gnd, air) = (PlacementConfig::new(PlacementVariant::Gnd), PlacementConfig::new(PlacementVariant::Air));
        let expected = [
            ("path-finding", format!("a {:.2} m sphere {:.2} m up", path.target_radius_m, path.target_centre_m[2])),
            ("path-finding", format!("T = {}", path.steps)),
            ("place-gnd", format!("{} m onto", gnd.start_distance_m)),
            ("place-gnd", format!("T = {}", gnd.steps)),
            ("place-air", format!("{:.2} m above the ground", air.start_height())),
            ("place-wall", format!("up to {} parts", PlacementConfig::wall().placed_parts)),
        ];
        for (name, figure) in expected {
            assert!(describe(name).contains(&figure), "{name}: `{}` does not say `{figure}`", describe(name));
        }
        for task in TASKS {
            if let Some(t) = task.description.split("T = ").nth(1) {
                let stated: usize = t.split(|c: char| !c.is_ascii_digit()).next().unwrap().parse().unwrap();
                assert_eq!(stated, task.steps, "{}", task.name);
            }
        }
    }

    #[test]
    fn every_task_lists_its_default_episode_length() {
        for task in TASKS {
            assert_eq!(make(task.name, None).unwrap().max_episode_steps(), task.steps, "{}", task.name);
        }
    }

    #[test]
    fn physics_tasks_draw_their_target_and_toys_do_not() {
        for task in TASKS {
            let mut env = make(task.name, None).unwrap();
            env.reset(1).unwrap();
            let a = env.render(96, 72).unwrap();
            if !task.physics {
                assert!(a.is_none(), "{}", task.name);
                continue;
            }
            let a = a.unwrap_or_else(|| panic!("{} does not draw", task.name));
            assert_eq!((a.width, a.height, a.rgb.len()), (96, 72, 96 * 72 * 3));
            env.reset(2).unwrap();
            let b = env.render(96, 72).unwrap().unwrap();
            assert_ne!(a.rgb, b.rgb, "{}: another target, the same picture", task.name);
            assert!(env.render(0, 72).is_err());
        }
    }

    #[test]
    fn the_bundled_wall_settings_are_place_walls_defaults() {
        let text = include_str!("../../../assets/tasks/place_wall.toml");
        let from_file = make("place-wall", Some(text)).unwrap();
        let default = make("place-wall", None).unwrap();
        assert_eq!(from_file.observation_space(), default.observation_space());
        let wall: PlacementConfig = toml::from_str(text).unwrap();
        assert_eq!(wall, PlacementConfig::wall());
    }

    #[test]
    fn the_bundled_structure_settings_are_place_structures_defaults() {
        let text = include_str!("../../../assets/tasks/place_structure.toml");
        let config: PlacementConfig = toml::from_str(text).unwrap();
        assert_eq!(config, PlacementConfig::structure());
        assert!(make("place-structure", Some(text)).is_ok());
    }

    #[test]
    fn the_bundled_tactile_settings_switch_the_fingertip_sensors_on() {
        let text = include_str!("../../../assets/tasks/place_gnd_tactile.toml");
        let config: PlacementConfig = toml::from_str(text).unwrap();
        let tactile = config.tactile.expect("the file sets [tactile]");
        assert_eq!(tactile, crate::TactileObservation::default());
        let env = make("place-gnd", Some(text)).unwrap();
        assert_eq!(env.observation_space().dim(), make("place-gnd", None).unwrap().observation_space().dim() + 96);
    }

    #[test]
    fn the_bundled_task_settings_parse_and_match_the_defaults() {
        let text = include_str!("../../../assets/tasks/path_finding.toml");
        let config: PathFindingConfig = toml::from_str(text).unwrap();
        assert_eq!(config, PathFindingConfig::default());
    }

    #[test]
    fn the_bundled_placement_settings_parse_and_match_the_defaults() {
        let gnd: PlacementConfig = toml::from_str(include_str!("../../../assets/tasks/place_gnd.toml")).unwrap();
        assert_eq!(gnd, PlacementConfig::new(PlacementVariant::Gnd));
        let air: PlacementConfig = toml::from_str(include_str!("../../../assets/tasks/place_air.toml")).unwrap();
        assert_eq!(air, PlacementConfig::new(PlacementVariant::Air));
        let mismatch = make("place-gnd", Some(include_str!("../../../assets/tasks/place_air.toml"))).err().unwrap();
        assert!(mismatch.to_string().contains("variant"), "{mismatch}");
    }

    #[test]
    fn the_120_hz_presets_change_only_the_physics_step() {
        let sim = mason_sim::SimConfig { physics_dt_s: 1.0 / 120.0, ..Default::default() };
        let path: PathFindingConfig =
            toml::from_str(include_str!("../../../assets/tasks/path_finding_120hz.toml")).unwrap();
        assert_eq!(path, PathFindingConfig { sim: sim.clone(), ..Default::default() });
        let gnd: PlacementConfig = toml::from_str(include_str!("../../../assets/tasks/place_gnd_120hz.toml")).unwrap();
        assert_eq!(gnd, PlacementConfig { sim: sim.clone(), ..PlacementConfig::new(PlacementVariant::Gnd) });
        assert_eq!(sim.substeps_per_control(), 6);
    }

    #[test]
    fn unknown_tasks_and_bad_settings_are_named() {
        let err = make("juggling", None).err().unwrap().to_string();
        assert!(err.contains("`juggling`") && err.contains("path-finding"), "{err}");
        let err = make("path-finding", Some("steps = \"many\"")).err().unwrap().to_string();
        assert!(err.contains("path-finding") && err.contains("steps"), "{err}");
        // Issue 40: these gave `env baseline` exit 0 with a null mean return.
        for (settings, field) in [("steps = 0", "`steps`"), ("[cost]\nalpha_pose = nan", "cost.alpha_pose")] {
            for (task, head) in [("path-finding", ""), ("place-gnd", "variant = \"gnd\"\n")] {
                let text = format!("{head}{settings}");
                let err = make(task, Some(&text)).err().unwrap_or_else(|| panic!("{task}: {text}")).to_string();
                assert!(err.contains(field), "{task}: {err}");
            }
        }
    }
}

/// How a scripted reference policy did over a set of structures.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BaselineReport {
    /// The task.
    pub task: String,
    /// Episodes run (one per structure seed).
    pub episodes: usize,
    /// Mean final distance of the part (or TCP) from its target, m.
    pub mean_final_error_m: f64,
    /// Median of the same.
    pub median_final_error_m: f64,
    /// Share of episodes ending within 1 cm.
    pub success_rate_1cm: f64,
    /// Mean undiscounted return (the negative episode cost).
    pub mean_return: f64,
    /// The farthest any part placed before the target moved, in any episode (`place-wall`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_disturbance_m: Option<f64>,
    /// The figures by situation in the structure (`place-structure`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub by_situation: Option<crate::SituationReport>,
    /// How well the sensors told the state (placement from sensed state).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensing: Option<crate::SensingReport>,
}

/// A task on the simulator, with the privileged access scripted policies and renderers need.
pub enum SimTask {
    /// `path-finding` (boxed, as the other: each holds a whole world, some 11 kB).
    PathFinding(Box<PathFinding>),
    /// `place-gnd`, `place-air`, `place-wall` or `place-structure`.
    Placement(Box<Placement>),
}

impl SimTask {
    /// The simulator task of this name with default settings.
    pub fn new(name: &str) -> Result<Self, EnvError> {
        Self::with_settings(name, None)
    }

    /// The simulator task of this name; `config_toml` overrides its settings
    /// (`assets/tasks/*.toml`).
    pub fn with_settings(name: &str, config_toml: Option<&str>) -> Result<Self, EnvError> {
        let bad = |e: toml::de::Error| EnvError::InvalidTask(format!("task settings for `{name}`: {e}"));
        Ok(match name {
            "path-finding" => {
                let config = config_toml.map(toml::from_str).transpose().map_err(bad)?.unwrap_or_default();
                Self::PathFinding(Box::new(PathFinding::new(config)?))
            }
            "place-gnd" | "place-air" | "place-wall" | "place-structure" => {
                let variant = match name {
                    "place-gnd" => PlacementVariant::Gnd,
                    "place-air" => PlacementVariant::Air,
                    "place-structure" => PlacementVariant::Structure,
                    _ => PlacementVariant::Above,
                };
                let config = match config_toml {
                    Some(text) => {
                        let c: PlacementConfig = toml::from_str(text).map_err(bad)?;
                        if c.variant != variant {
                            return Err(EnvError::InvalidTask(format!(
                                "settings for `{name}` say variant {:?}",
                                c.variant
                            )));
                        }
                        c
                    }
                    None if name == "place-wall" => PlacementConfig::wall(),
                    None if name == "place-structure" => PlacementConfig::structure(),
                    None => PlacementConfig::new(variant),
                };
                Self::Placement(Box::new(Placement::new(config)?))
            }
            _ => {
                return Err(EnvError::InvalidTask(format!(
                    "`{name}` is not a simulator task (path-finding, place-gnd, place-air, place-wall, place-structure)"
                )));
            }
        })
    }

    /// The task as an environment.
    pub fn env(&mut self) -> &mut dyn Env {
        match self {
            Self::PathFinding(e) => e.as_mut(),
            Self::Placement(e) => e.as_mut(),
        }
    }

    /// The scripted reference policy's action; `None` outside an episode.
    pub fn scripted_action(&self) -> Option<Vec<f32>> {
        match self {
            Self::PathFinding(e) => e.scripted_action(),
            Self::Placement(e) => e.scripted_action(),
        }
    }

    /// The simulated world.
    pub fn world(&self) -> &mason_sim::World {
        match self {
            Self::PathFinding(e) => e.world(),
            Self::Placement(e) => e.world(),
        }
    }

    /// The running episode's target.
    pub fn target(&self) -> Option<rapier3d::math::Pose> {
        match self {
            Self::PathFinding(e) => e.target(),
            Self::Placement(e) => e.target(),
        }
    }
}

/// Runs a task's scripted reference policy (privileged state) on the given structure seeds.
pub fn scripted_baseline(
    name: &str,
    config_toml: Option<&str>,
    seeds: std::ops::Range<u64>,
) -> Result<BaselineReport, EnvError> {
    let mut task = SimTask::with_settings(name, config_toml)?;
    let (mut errors, mut returns, mut disturbance) = (Vec::new(), Vec::new(), None::<f64>);
    let mut finals = Vec::new();
    for seed in seeds {
        task.env().reset(seed)?;
        let mut total = 0.0;
        loop {
            let action = task.scripted_action().ok_or(EnvError::NotReset)?;
            let step = task.env().step(&action)?;
            total += f64::from(step.reward);
            if let Some(e) = step.info.get(crate::info::FINAL_ERROR_M) {
                errors.push(*e);
                if let Some(d) = step.info.get(crate::info::DISTURBANCE_M) {
                    disturbance = Some(disturbance.map_or(*d, |m| m.max(*d)));
                }
                finals.push(step.info);
                break;
            }
        }
        returns.push(total);
    }
    let n = errors.len().max(1) as f64;
    Ok(BaselineReport {
        task: name.to_owned(),
        episodes: errors.len(),
        mean_final_error_m: errors.iter().sum::<f64>() / n,
        median_final_error_m: mason_gym::upper_median(&errors),
        success_rate_1cm: errors.iter().filter(|e| **e < 0.01).count() as f64 / n,
        mean_return: returns.iter().sum::<f64>() / n,
        max_disturbance_m: disturbance,
        by_situation: crate::situation_report(&finals),
        sensing: crate::sensing_report(&finals),
    })
}
