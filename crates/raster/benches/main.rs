//! Criterion benchmarks of the rasteriser: `cargo bench -p mason-raster`.
#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{Criterion, criterion_group, criterion_main};
use glam::Vec3;
use glamx::Pose3;
use mason_raster::{Camera, Instance, Mesh, Scene};

/// Poses and colours of a ground slab (first) and a wall of 100 boxes.
fn wall_scene() -> Vec<(Pose3, [u8; 3])> {
    let mut poses = vec![(Pose3::from_translation(Vec3::new(0.0, 0.0, -0.5)), [200, 200, 190])];
    for c in 0..10 {
        for b in 0..10 {
            poses.push((
                Pose3::from_translation(Vec3::new(b as f32 * 0.3 + (c % 2) as f32 * 0.075, 0.0, 0.05 + c as f32 * 0.1)),
                [190, 110, 70],
            ));
        }
    }
    poses
}

fn render(c: &mut Criterion) {
    let block = Mesh::from_shape(&parry3d::shape::Cuboid::new(Vec3::new(0.15, 0.1, 0.05))).unwrap();
    let ground = Mesh::from_shape(&parry3d::shape::Cuboid::new(Vec3::new(50.0, 50.0, 0.5))).unwrap();
    let poses = wall_scene();
    let mut scene = Scene::default();
    for (i, (pose, color)) in poses.iter().enumerate() {
        let mesh = if i == 0 { &ground } else { &block };
        scene.push(Instance { checker_m: (i == 0).then_some(0.25), ..Instance::opaque(mesh, *pose, *color) });
    }
    for (w, h) in [(320, 240), (640, 480)] {
        let camera = Camera::look_at(Vec3::new(1.5, -3.0, 1.5), Vec3::new(1.5, 0.0, 0.5), Vec3::Z, 50.0, w, h);
        c.bench_function(&format!("render_wall_{w}x{h}"), |b| b.iter(|| scene.render(&camera)));
        c.bench_function(&format!("depth_wall_{w}x{h}"), |b| b.iter(|| scene.depth(&camera)));
    }
}

criterion_group!(benches, render);
criterion_main!(benches);
