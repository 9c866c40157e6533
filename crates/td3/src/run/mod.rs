//! The training runs around the algorithm: the trainer's loop of rollouts and updates, evaluation
//! on unseen structures, checkpoints and resume, and what a run leaves for a person to read
//! (JSONL/CSV metrics, TensorBoard events, PNG curves).

pub mod checkpoint;
pub(crate) mod dir;
pub(crate) mod eval;
pub(crate) mod lock;
pub mod log;
pub mod plot;
pub(crate) mod progress;
pub(crate) mod rollout;
pub mod tensorboard;
pub(crate) mod trainer;
