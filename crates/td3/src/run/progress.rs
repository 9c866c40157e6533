//! What a checkpoint keeps besides tensors, so that a resumed run continues as if never stopped:
//! its counters, random streams, running episodes and the figures pending for the next log row.
//!
//! Every persisted record is a named struct. Checkpoints written before they were (with positional
//! tuples in their place) still load: each field reads either form.

use std::collections::VecDeque;

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Deserializer, Serialize};

use crate::run::trainer::TargetReached;

/// The trainer's state in the checkpoint's `progress` metadata.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct Progress {
    pub task: String,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub num_timesteps: u64,
    pub episodes: u64,
    pub rng_seed: [u8; 32],
    pub rng_stream: u64,
    pub rng_word_pos: String,
    pub env_base_seed: u64,
    pub env_episodes: Vec<u64>,
    pub running_actions: Vec<Vec<Vec<f32>>>,
    pub running_returns: Vec<f64>,
    /// The last 100 finished episodes.
    #[serde(deserialize_with = "recent_episodes")]
    pub recent: VecDeque<FinishedEpisode>,
    /// Losses since the last log row.
    #[serde(deserialize_with = "named_or_tuple::<_, PendingLosses, (f64, u64, f64, u64)>")]
    pub pending_losses: PendingLosses,
    pub next_log: u64,
    pub next_eval: u64,
    pub next_checkpoint: u64,
    /// Behaviour-cloning figures since the last log row.
    #[serde(default, deserialize_with = "named_or_tuple::<_, PendingBc, (f64, f64, u64)>")]
    pub pending_bc: PendingBc,
    /// When the evaluation first reached the target error.
    #[serde(default)]
    pub target_reached: Option<TargetReached>,
    pub time_s: f64,
    pub last_log_time_s: f64,
    pub last_log_step: u64,
    /// `overlap_rollouts`: the last rollout's gradient steps are still to run (beside the next
    /// rollout, or alone at the run's end).
    #[serde(default)]
    pub train_due: bool,
    /// `overlap_rollouts`: the rollouts' random stream.
    #[serde(default, deserialize_with = "optional_rng")]
    pub act_rng: Option<RngState>,
}

/// A finished training episode.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct FinishedEpisode {
    /// The sum of its rewards.
    pub episode_return: f64,
    /// Its steps.
    pub length: usize,
    /// Its `final_error_m`, where the task reports one.
    pub final_error_m: Option<f64>,
}

impl From<(f64, usize, Option<f64>)> for FinishedEpisode {
    fn from((episode_return, length, final_error_m): (f64, usize, Option<f64>)) -> Self {
        Self { episode_return, length, final_error_m }
    }
}

/// The gradient steps' losses since the last log row: sums and counts (the actor's update runs
/// every `policy_delay` steps only).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct PendingLosses {
    pub actor_sum: f64,
    pub actor_count: u64,
    pub critic_sum: f64,
    pub critic_count: u64,
}

impl From<(f64, u64, f64, u64)> for PendingLosses {
    fn from((actor_sum, actor_count, critic_sum, critic_count): (f64, u64, f64, u64)) -> Self {
        Self { actor_sum, actor_count, critic_sum, critic_count }
    }
}

/// The behaviour-cloning term and the share of labels it used since the last log row.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct PendingBc {
    pub term_sum: f64,
    pub share_sum: f64,
    pub count: u64,
}

impl From<(f64, f64, u64)> for PendingBc {
    fn from((term_sum, share_sum, count): (f64, f64, u64)) -> Self {
        Self { term_sum, share_sum, count }
    }
}

/// Where a ChaCha8 stream stands: enough to continue it exactly. The word position is a `u128`,
/// kept as its decimal string (JSON numbers are not that wide).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct RngState {
    pub seed: [u8; 32],
    pub stream: u64,
    pub word_pos: String,
}

impl From<([u8; 32], u64, String)> for RngState {
    fn from((seed, stream, word_pos): ([u8; 32], u64, String)) -> Self {
        Self { seed, stream, word_pos }
    }
}

impl RngState {
    pub fn of(rng: &ChaCha8Rng) -> Self {
        Self { seed: rng.get_seed(), stream: rng.get_stream(), word_pos: rng.get_word_pos().to_string() }
    }

    /// The stream where it stood, or what is wrong with the word position.
    pub fn restore(&self) -> Result<ChaCha8Rng, String> {
        let mut rng = <ChaCha8Rng as rand::SeedableRng>::from_seed(self.seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos.parse().map_err(|e| format!("rng word position `{}`: {e}", self.word_pos))?);
        Ok(rng)
    }
}

/// A record as written now (named) or before (a positional tuple).
#[derive(Deserialize)]
#[serde(untagged)]
enum Persisted<N, T> {
    Named(N),
    Tuple(T),
}

impl<N: From<T>, T> Persisted<N, T> {
    fn get(self) -> N {
        match self {
            Self::Named(n) => n,
            Self::Tuple(t) => t.into(),
        }
    }
}

fn named_or_tuple<'de, D, N, T>(d: D) -> Result<N, D::Error>
where
    D: Deserializer<'de>,
    N: Deserialize<'de> + From<T>,
    T: Deserialize<'de>,
{
    Persisted::<N, T>::deserialize(d).map(Persisted::get)
}

fn recent_episodes<'de, D: Deserializer<'de>>(d: D) -> Result<VecDeque<FinishedEpisode>, D::Error> {
    let all = Vec::<Persisted<FinishedEpisode, (f64, usize, Option<f64>)>>::deserialize(d)?;
    Ok(all.into_iter().map(Persisted::get).collect())
}

fn optional_rng<'de, D: Deserializer<'de>>(d: D) -> Result<Option<RngState>, D::Error> {
    Ok(Option::<Persisted<RngState, ([u8; 32], u64, String)>>::deserialize(d)?.map(Persisted::get))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A checkpoint written with positional tuples (before 2026-12-24) reads as the named records.
    #[test]
    fn progress_with_the_old_tuples_reads_as_named_records() {
        let seed: Vec<u8> = (0..32).collect();
        let old = serde_json::json!({
            "task": "place-gnd", "obs_dim": 80, "act_dim": 7, "num_timesteps": 2048, "episodes": 3,
            "rng_seed": seed, "rng_stream": 0, "rng_word_pos": "17",
            "env_base_seed": 0, "env_episodes": [1, 2], "running_actions": [[], []], "running_returns": [0.0, -0.5],
            "recent": [[-1.25, 100, 0.004], [-0.5, 37, null]],
            "pending_losses": [0.75, 3, 0.125, 6], "next_log": 3072, "next_eval": 4096, "next_checkpoint": 4096,
            "pending_bc": [0.5, 1.5, 2], "time_s": 12.5, "last_log_time_s": 10.0, "last_log_step": 1024,
            "train_due": true, "act_rng": [seed, 1, "340282366920938463463374607431768211455"],
        });
        let progress: Progress = serde_json::from_value(old).unwrap();
        assert_eq!(
            progress.recent[0],
            FinishedEpisode { episode_return: -1.25, length: 100, final_error_m: Some(0.004) }
        );
        assert_eq!(progress.recent[1].final_error_m, None);
        let losses = PendingLosses { actor_sum: 0.75, actor_count: 3, critic_sum: 0.125, critic_count: 6 };
        assert_eq!(progress.pending_losses, losses);
        assert_eq!(progress.pending_bc, PendingBc { term_sum: 0.5, share_sum: 1.5, count: 2 });
        let act = progress.act_rng.clone().unwrap();
        assert_eq!((act.stream, act.word_pos.as_str()), (1, "340282366920938463463374607431768211455"));
        // Written again, it is named, and reads back the same.
        let text = serde_json::to_string(&progress).unwrap();
        assert!(text.contains("\"actor_sum\":0.75") && text.contains("\"episode_return\":-1.25"), "{text}");
        assert_eq!(serde_json::from_str::<Progress>(&text).unwrap(), progress);
    }

    #[test]
    fn a_random_stream_restores_where_it_stood() {
        use rand::{Rng, SeedableRng};
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        rng.set_stream(1);
        let _: [u64; 5] = rng.random();
        let state = RngState::of(&rng);
        let mut back = state.restore().unwrap();
        assert_eq!(back.random::<u64>(), rng.random::<u64>());
        let bad = RngState { word_pos: "x".into(), ..state };
        assert!(bad.restore().unwrap_err().contains("rng word position `x`"));
    }
}
