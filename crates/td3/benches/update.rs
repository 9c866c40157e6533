//! Gradient steps of the seed's configuration (batch 256, observation 80, action 7, 400-300).
#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{Criterion, criterion_group, criterion_main};
use mason_td3::{Batch, Td3, Td3Config};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn update(c: &mut Criterion) {
    let config = Td3Config::default();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let device = burn::tensor::Device::flex();
    let mut agent = Td3::new(80, 7, &config, &mut rng, &device);
    let b = Batch::random(256, 80, 7, &mut rng);
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        c.bench_function(&format!("td3 gradient step (seed config, {threads} threads)"), |bench| {
            pool.install(|| bench.iter(|| agent.train_step(&b, &mut rng, 1e-4)))
        });
    }
}

criterion_group!(benches, update);
criterion_main!(benches);
