//! The task registry behind `mason env list` and `mason env check`.

use mason_gym::{Env, EnvError, Pendulum, PointMassReach};

use crate::{PathFinding, PathFindingConfig, Placement, PlacementConfig, PlacementVariant};

/// A registered task.
#[derive(Clone, Copy, Debug)]
pub struct TaskInfo {
    /// Name, as on the command line.
    pub name: &'static str,
    /// One line on what it is.
    pub description: &'static str,
    /// Whether it runs the physics simulator.
    pub physics: bool,
}

/// Every registered task.
pub const TASKS: &[TaskInfo] = &[
    TaskInfo {
        name: "path-finding",
        description: "move the TCP to a target in a 0.30 m sphere 1.15 m up; T = 40 (SPEC §3)",
        physics: true,
    },
    TaskInfo {
        name: "pendulum",
        description: "toy: Gymnasium's Pendulum-v1 swing-up, no physics engine",
        physics: false,
    },
    TaskInfo { name: "point-mass", description: "toy: push a point mass to a goal in the unit square", physics: false },
];

/// Builds a task by name; `config_toml` overrides its settings (tasks with settings only).
pub fn make(name: &str, config_toml: Option<&str>) -> Result<Box<dyn Env>, EnvError> {
    let parse = |text: &str| -> Result<PathFindingConfig, EnvError> {
        toml::from_str(text).map_err(|e| EnvError::InvalidTask(format!("task settings for `{name}`: {e}")))
    };
    match (name, config_toml) {
        ("path-finding", config) => Ok(Box::new(PathFinding::new(config.map(parse).transpose()?.unwrap_or_default())?)),
        ("place-gnd" | "place-air", config) => {
            let variant = if name == "place-gnd" { PlacementVariant::Gnd } else { PlacementVariant::Air };
            let config = match config {
                Some(text) => {
                    let c: PlacementConfig = toml::from_str(text)
                        .map_err(|e| EnvError::InvalidTask(format!("task settings for `{name}`: {e}")))?;
                    if c.variant != variant {
                        return Err(EnvError::InvalidTask(format!(
                            "settings for `{name}` say variant {:?}",
                            c.variant
                        )));
                    }
                    c
                }
                None => PlacementConfig::new(variant),
            };
            Ok(Box::new(Placement::new(config)?))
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

    #[test]
    fn every_registered_task_passes_check_env() {
        for task in TASKS {
            let make_env = || make(task.name, None).unwrap();
            mason_gym::check_env(&make_env, 1).unwrap_or_else(|e| panic!("{}: {e}", task.name));
        }
    }

    #[test]
    fn the_bundled_task_settings_parse_and_match_the_defaults() {
        let text = include_str!("../../../assets/tasks/path_finding.toml");
        let config: PathFindingConfig = toml::from_str(text).unwrap();
        assert_eq!(config, PathFindingConfig::default());
    }

    #[test]
    fn unknown_tasks_and_bad_settings_are_named() {
        let err = make("juggling", None).err().unwrap().to_string();
        assert!(err.contains("`juggling`") && err.contains("path-finding"), "{err}");
        let err = make("path-finding", Some("steps = \"many\"")).err().unwrap().to_string();
        assert!(err.contains("path-finding") && err.contains("steps"), "{err}");
    }
}
