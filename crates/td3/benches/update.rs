//! Gradient steps of the seed's configuration (batch 256, observation 80, action 7, 400-300).
#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{Criterion, criterion_group, criterion_main};
use mason_td3::{Batch, Td3, Td3Config};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn batch(rng: &mut impl Rng, n: usize, obs: usize, act: usize) -> Batch {
    let mut v = |k: usize| (0..k).map(|_| rng.random_range(-1.0f32..1.0)).collect::<Vec<_>>();
    Batch {
        len: n,
        observations: v(n * obs),
        actions: v(n * act),
        rewards: v(n),
        next_observations: v(n * obs),
        dones: vec![0.0; n],
    }
}

fn update(c: &mut Criterion) {
    let config = Td3Config::default();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let device = burn::tensor::Device::flex();
    let mut agent = Td3::new(80, 7, &config, &mut rng, &device);
    let b = batch(&mut rng, 256, 80, 7);
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        c.bench_function(&format!("td3 gradient step (seed config, {threads} threads)"), |bench| {
            pool.install(|| bench.iter(|| agent.train_step(&b, &mut rng, 1e-4)))
        });
    }
}

criterion_group!(benches, update);
criterion_main!(benches);
