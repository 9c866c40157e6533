//! Criterion benchmarks of the physics world: `cargo bench -p mason-sim`.
#![allow(missing_docs)] // criterion_group! generates undocumented items

mod world;

criterion::criterion_main!(world::benches);
