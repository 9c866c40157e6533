//! The environment interface every Mason task implements, in the spirit of Gymnasium:
//! `reset(seed) → observation`, `step(action) → (observation, reward, terminated, truncated, info)`,
//! box-shaped observation and action spaces, [`check_env`] (the conformance suite every task must
//! pass) and toy environments so learners can be tested without physics.
//!
//! - [`Env`], [`Step`], [`Info`], [`Frame`], [`RelativePosition`], [`ObservationSet`]: the interface;
//!   [`info`]: the names of the values the tasks report in a step's info, one constant each.
//! - [`BoxSpace`]: observation and action spaces; [`GoalLayout`]: where a goal task's goals sit.
//! - [`check_env`]: the conformance suite.
//! - [`VecEnv`]: environments stepped together on a worker pool, with automatic resets.
//! - [`Pendulum`], [`PointMassReach`]: toy tasks.
//! - [`EnvError`], [`with_causes`]: what can go wrong, and an error's causes on one line.
//! - [`upper_median`]: the median every report takes.
//!
//! ```
//! use mason_gym::{Env, Pendulum, check_env};
//! let report = check_env(&|| Ok(Box::new(Pendulum::default()) as Box<dyn Env>), 2).unwrap();
//! assert!(report.steps > 0);
//! let mut env = Pendulum::default();
//! let obs = env.reset(7).unwrap();
//! let step = env.step(&[0.5]).unwrap();
//! assert_eq!(obs.len(), step.observation.len());
//! ```

mod check;
mod env;
mod error;
mod goal;
pub mod info;
mod pendulum;
mod point_mass;
mod space;
mod stats;
mod vec_env;

pub use check::{CheckReport, MakeEnv, check_env};
pub use env::{Env, Frame, Info, ObservationSet, RelativePosition, Step};
pub use error::{EnvError, with_causes};
pub use goal::GoalLayout;
pub use pendulum::Pendulum;
pub use point_mass::PointMassReach;
pub use space::BoxSpace;
pub use stats::upper_median;
pub use vec_env::{VecEnv, VecStep};
