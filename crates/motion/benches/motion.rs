//! Hot paths of motion planning: analytic IK (raw and within limits), collision checks.
#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use mason_motion::{Chain, CollisionChecker, Kinematics, Scene};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn configurations(n: usize) -> Vec<Vec<f32>> {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    (0..n).map(|_| (0..6).map(|_| rng.random_range(-3.1f32..3.1)).collect()).collect()
}

fn ik(c: &mut Criterion) {
    let k = Kinematics::bundled();
    let poses: Vec<_> = configurations(1024).iter().map(|q| k.forward(q)).collect();
    let ur = k.analytic().expect("the bundled arm is a UR10").clone();
    let mut raw = [[0.0f64; 6]; 8];
    let mut i = 0;
    c.bench_function("ur10_solve_raw", |b| {
        b.iter(|| {
            i = (i + 1) % poses.len();
            black_box(ur.solve(&poses[i], 0.0, &mut raw))
        })
    });
    let mut out = Vec::with_capacity(8);
    c.bench_function("ur10_solve_all_within_limits", |b| {
        b.iter(|| {
            i = (i + 1) % poses.len();
            black_box(k.solve_all(&poses[i], &mut out))
        })
    });
    let q = configurations(1024);
    c.bench_function("forward_kinematics", |b| {
        b.iter(|| {
            i = (i + 1) % q.len();
            black_box(k.forward(&q[i]))
        })
    });
}

fn collision(c: &mut Criterion) {
    let chain = Chain::bundled();
    let checker = CollisionChecker::new(&chain, 0.01);
    let scene = Scene::with_ground();
    let q = configurations(1024);
    let mut i = 0;
    c.bench_function("collision_check_self_and_ground", |b| {
        b.iter(|| {
            i = (i + 1) % q.len();
            black_box(checker.check(&q[i], &scene, &[]))
        })
    });
}

criterion_group!(benches, ik, collision);
criterion_main!(benches);
