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
    /// `[capacity, act]` the expert's action at each observation, when labels are on (else empty).
    expert_actions: Vec<f32>,
    /// `[capacity]` 1 where the transition has an expert label.
    expert_mask: Vec<f32>,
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
            expert_actions: Vec::new(),
            expert_mask: Vec::new(),
            position: 0,
            full: false,
        }
    }

    /// An empty buffer that also stores behaviour-cloning labels ([`Self::label_last`]).
    pub fn with_expert_labels(capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        Self {
            expert_actions: vec![0.0; capacity * act_dim],
            expert_mask: vec![0.0; capacity],
            ..Self::new(capacity, obs_dim, act_dim)
        }
    }

    /// Whether transitions carry expert labels.
    pub fn has_expert_labels(&self) -> bool {
        !self.expert_mask.is_empty()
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
        if self.has_expert_labels() {
            self.expert_mask[i] = 0.0;
        }
        self.position = (i + 1) % self.capacity;
        self.full |= self.position == 0;
    }

    /// Labels the transition added last with the expert's action at its observation (`None`:
    /// unlabelled). Ignored by a buffer without labels.
    pub fn label_last(&mut self, expert_action: Option<&[f32]>) {
        if !self.has_expert_labels() || self.is_empty() {
            return;
        }
        let (a, i) = (self.act_dim, (self.position + self.capacity - 1) % self.capacity);
        match expert_action {
            Some(action) => {
                self.expert_actions[i * a..(i + 1) * a].copy_from_slice(action);
                self.expert_mask[i] = 1.0;
            }
            None => self.expert_mask[i] = 0.0,
        }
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
        batch.expert_actions.clear();
        batch.expert_mask.clear();
        let labels = self.has_expert_labels();
        for _ in 0..n {
            let i = rng.random_range(0..len);
            batch.observations.extend_from_slice(&self.observations[i * o..(i + 1) * o]);
            batch.actions.extend_from_slice(&self.actions[i * a..(i + 1) * a]);
            batch.rewards.push(self.rewards[i]);
            batch.next_observations.extend_from_slice(&self.next_observations[i * o..(i + 1) * o]);
            batch.dones.push(self.dones[i]);
            if labels {
                batch.expert_actions.extend_from_slice(&self.expert_actions[i * a..(i + 1) * a]);
                batch.expert_mask.push(self.expert_mask[i]);
            }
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

    /// The stored labels, for checkpoints: `(expert actions, mask)`; `None` without labels.
    pub fn export_labels(&self) -> Option<[&[f32]; 2]> {
        let n = self.len();
        self.has_expert_labels().then(|| [&self.expert_actions[..n * self.act_dim], &self.expert_mask[..n]])
    }

    /// Refills the labels from [`Self::export_labels`]' arrays, after [`Self::import`].
    pub fn import_labels(&mut self, arrays: [&[f32]; 2]) -> Result<(), String> {
        let n = self.len();
        if !self.has_expert_labels() {
            return Err("the buffer stores no expert labels".into());
        }
        if arrays[0].len() != n * self.act_dim || arrays[1].len() != n {
            return Err(format!(
                "labels of {} actions and {} flags for {n} transitions of {} actions",
                arrays[0].len(),
                arrays[1].len(),
                self.act_dim
            ));
        }
        self.expert_actions[..n * self.act_dim].copy_from_slice(arrays[0]);
        self.expert_mask[..n].copy_from_slice(arrays[1]);
        Ok(())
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

    #[test]
    fn labels_follow_their_transitions_through_the_ring_sampling_and_checkpoints() {
        let mut buffer = ReplayBuffer::with_expert_labels(3, 1, 2);
        for k in 0..5 {
            let x = k as f32;
            buffer.add(&[x], &[x, x], x, &[x], false);
            // Odd transitions are the expert's; even ones are unlabelled (and slot 1 held a label
            // from transition 1 before transition 4 overwrote it).
            buffer.label_last((k % 2 == 1).then_some(&[10.0 + x, -x][..]));
        }
        let mut batch = Batch::default();
        buffer.sample(100, &mut ChaCha8Rng::seed_from_u64(1), &mut batch);
        for i in 0..batch.len {
            let x = batch.rewards[i];
            let labelled = x == 3.0;
            assert_eq!(batch.expert_mask[i], f32::from(labelled), "transition {x}");
            if labelled {
                assert_eq!(batch.expert_actions[2 * i..2 * i + 2], [13.0, -3.0]);
            }
        }
        let (arrays, position, full) = buffer.export();
        let mut copy = ReplayBuffer::with_expert_labels(3, 1, 2);
        copy.import(arrays, position, full).unwrap();
        copy.import_labels(buffer.export_labels().unwrap()).unwrap();
        assert_eq!(copy, buffer);
        assert!(ReplayBuffer::new(3, 1, 2).export_labels().is_none());
        assert!(copy.import_labels([&[0.0], &[0.0]]).is_err());
    }
}
