//! The replay buffer: a ring of transitions in preallocated f32 arrays, sampled uniformly with
//! replacement as SB3's `ReplayBuffer` (without `optimize_memory_usage`).
//!
//! Memory: `capacity × (2·obs + act + 2) × 4` bytes, allocated up front. The seed's setting
//! (500,000 transitions, observation 80, action 7) takes 338 MB; path finding (39, 6) 174 MB.

use rand::Rng;

use crate::Batch;

/// Transitions `(s, a, r, s', terminated)`.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayBuffer {
    capacity: usize,
    obs_dim: usize,
    act_dim: usize,
    observations: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    next_observations: Vec<f32>,
    dones: Vec<f32>,
    /// Where the next transition goes.
    position: usize,
    /// Whether the ring has wrapped.
    full: bool,
}

impl ReplayBuffer {
    /// An empty buffer with every array allocated.
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        Self {
            capacity,
            obs_dim,
            act_dim,
            observations: vec![0.0; capacity * obs_dim],
            actions: vec![0.0; capacity * act_dim],
            rewards: vec![0.0; capacity],
            next_observations: vec![0.0; capacity * obs_dim],
            dones: vec![0.0; capacity],
            position: 0,
            full: false,
        }
    }

    /// Bytes the arrays take.
    pub fn memory_bytes(&self) -> usize {
        4 * self.capacity * (2 * self.obs_dim + self.act_dim + 2)
    }

    /// Bytes a buffer of this shape takes, before allocating it.
    pub fn memory_bytes_for(capacity: usize, obs_dim: usize, act_dim: usize) -> usize {
        4 * capacity * (2 * obs_dim + act_dim + 2)
    }

    /// Transitions stored.
    pub fn len(&self) -> usize {
        if self.full { self.capacity } else { self.position }
    }

    /// Whether nothing is stored yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `(obs, act)` dimensions.
    pub fn dims(&self) -> (usize, usize) {
        (self.obs_dim, self.act_dim)
    }

    /// Stores one transition, overwriting the oldest once full.
    pub fn add(&mut self, obs: &[f32], action: &[f32], reward: f32, next_obs: &[f32], terminated: bool) {
        let (o, a, i) = (self.obs_dim, self.act_dim, self.position);
        self.observations[i * o..(i + 1) * o].copy_from_slice(obs);
        self.actions[i * a..(i + 1) * a].copy_from_slice(action);
        self.rewards[i] = reward;
        self.next_observations[i * o..(i + 1) * o].copy_from_slice(next_obs);
        self.dones[i] = if terminated { 1.0 } else { 0.0 };
        self.position = (i + 1) % self.capacity;
        self.full |= self.position == 0;
    }

    /// `n` transitions drawn uniformly with replacement.
    pub fn sample(&self, n: usize, rng: &mut impl Rng, batch: &mut Batch) {
        let (o, a, len) = (self.obs_dim, self.act_dim, self.len());
        assert!(len > 0, "sampling an empty replay buffer");
        batch.len = n;
        for v in [&mut batch.observations, &mut batch.actions, &mut batch.rewards, &mut batch.next_observations] {
            v.clear();
        }
        batch.dones.clear();
        for _ in 0..n {
            let i = rng.random_range(0..len);
            batch.observations.extend_from_slice(&self.observations[i * o..(i + 1) * o]);
            batch.actions.extend_from_slice(&self.actions[i * a..(i + 1) * a]);
            batch.rewards.push(self.rewards[i]);
            batch.next_observations.extend_from_slice(&self.next_observations[i * o..(i + 1) * o]);
            batch.dones.push(self.dones[i]);
        }
    }

    /// The stored part of each array, for checkpoints: `(observations, actions, rewards,
    /// next_observations, dones)`, plus the write position and whether the ring wrapped.
    pub fn export(&self) -> ([&[f32]; 5], usize, bool) {
        let n = self.len();
        let (o, a) = (self.obs_dim, self.act_dim);
        (
            [
                &self.observations[..n * o],
                &self.actions[..n * a],
                &self.rewards[..n],
                &self.next_observations[..n * o],
                &self.dones[..n],
            ],
            self.position,
            self.full,
        )
    }

    /// Refills an empty buffer from [`Self::export`]'s arrays.
    pub fn import(&mut self, arrays: [&[f32]; 5], position: usize, full: bool) -> Result<(), String> {
        let n = if full { self.capacity } else { position };
        let (o, a) = (self.obs_dim, self.act_dim);
        let expected = [n * o, n * a, n, n * o, n];
        if position >= self.capacity {
            return Err(format!("position {position} outside a buffer of {}", self.capacity));
        }
        for (k, (array, want)) in arrays.iter().zip(expected).enumerate() {
            if array.len() != want {
                return Err(format!("array {k} holds {} values, expected {want}", array.len()));
            }
        }
        self.observations[..n * o].copy_from_slice(arrays[0]);
        self.actions[..n * a].copy_from_slice(arrays[1]);
        self.rewards[..n].copy_from_slice(arrays[2]);
        self.next_observations[..n * o].copy_from_slice(arrays[3]);
        self.dones[..n].copy_from_slice(arrays[4]);
        self.position = position;
        self.full = full;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_ring_overwrites_the_oldest_and_samples_what_it_holds() {
        let mut buffer = ReplayBuffer::new(3, 2, 1);
        assert!(buffer.is_empty());
        for k in 0..5 {
            let x = k as f32;
            buffer.add(&[x, x], &[x], x, &[x + 1.0, x + 1.0], k == 4);
        }
        assert_eq!(buffer.len(), 3);
        let mut batch = Batch::default();
        buffer.sample(200, &mut ChaCha8Rng::seed_from_u64(0), &mut batch);
        let mut seen: Vec<f32> = batch.rewards.clone();
        seen.sort_by(f32::total_cmp);
        seen.dedup();
        assert_eq!(seen, vec![2.0, 3.0, 4.0], "uniform over what is held, with replacement");
        for i in 0..batch.len {
            let r = batch.rewards[i];
            assert_eq!(batch.observations[2 * i..2 * i + 2], [r, r]);
            assert_eq!(batch.next_observations[2 * i], r + 1.0);
            assert_eq!(batch.dones[i], if r == 4.0 { 1.0 } else { 0.0 });
        }
        assert_eq!(buffer.memory_bytes(), 4 * 3 * (2 * 2 + 1 + 2));
        assert_eq!(ReplayBuffer::memory_bytes_for(500_000, 80, 7), 338_000_000);
    }

    #[test]
    fn export_and_import_round_trip() {
        let mut buffer = ReplayBuffer::new(4, 1, 1);
        for k in 0..6 {
            buffer.add(&[k as f32], &[0.5], 1.0, &[k as f32], false);
        }
        let (arrays, position, full) = buffer.export();
        let mut copy = ReplayBuffer::new(4, 1, 1);
        copy.import(arrays, position, full).unwrap();
        assert_eq!(copy, buffer);
        let mut bad = ReplayBuffer::new(4, 1, 1);
        assert!(bad.import([&[1.0], &[], &[], &[], &[]], 1, false).is_err());
    }
}
