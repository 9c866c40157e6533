//! Mason's learning tasks (SPEC §3). So far: the cost functions and observation encodings, as
//! pure functions of data; the tasks that use them (path finding, placement) build on these.
//!
//! ```
//! use mason_env::cost::delta_log;
//! assert_eq!(delta_log(0.0), 0.0);
//! ```

pub mod cost;
pub mod observation;
