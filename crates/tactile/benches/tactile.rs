//! Per-frame time of the DIGIT renderer: 640 × 480 and 320 × 240, a sphere pressed 1.5 mm,
//! each smoothing, one and two threads; no contact. `mason bench tactile` prints the same kind
//! of figures as JSON, with the face contact, both sensors and the GPU path.
#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use mason_tactile::{Contact, DigitConfig, Renderer, Smoothing, contacts};

fn frames(c: &mut Criterion) {
    for (w, h) in [(640, 480), (320, 240)] {
        for smoothing in [Smoothing::Exact, Smoothing::Recursive, Smoothing::HalfResolution] {
            let config = DigitConfig { smoothing, ..DigitConfig::with_size(w, h) };
            let depth = contacts::depth_map(&config, Contact::Sphere { radius_m: 0.004 }, [0.0, 0.0], 0.0015);
            let mut renderer = Renderer::new(config).unwrap();
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let mut seed = 0;
                let mut frame = renderer.render(&depth, 0).unwrap();
                c.bench_function(&format!("digit {w}x{h} sphere {smoothing:?} {threads} thread(s)"), |b| {
                    pool.install(|| {
                        b.iter(|| {
                            seed += 1;
                            renderer.render_into(&depth, seed, &mut frame).unwrap();
                            black_box(frame.rgb[0])
                        })
                    })
                });
            }
        }
        let config = DigitConfig::with_size(w, h);
        let nothing = vec![f32::INFINITY; w * h];
        let mut renderer = Renderer::new(config).unwrap();
        c.bench_function(&format!("digit {w}x{h} no contact 1 thread"), |b| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
            let mut frame = renderer.render(&nothing, 0).unwrap();
            pool.install(|| {
                b.iter(|| {
                    renderer.render_into(&nothing, 1, &mut frame).unwrap();
                    black_box(frame.rgb[0])
                })
            })
        });
    }
}

criterion_group!(benches, frames);
criterion_main!(benches);
