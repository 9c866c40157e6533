//! The GPU path against the CPU path, frame for frame. Runs on whatever adapter wgpu finds: in
//! CI, Mesa's lavapipe (software Vulkan), which `.ci/run` installs and requires with
//! `MASON_REQUIRE_GPU=1`; elsewhere without an adapter the test says so and passes.

use mason_tactile::{Contact, DigitConfig, Renderer, Smoothing, contacts};
use mason_tactile_gpu::{GpuError, GpuRenderer};

fn gpu_or_skip(cpu: &Renderer) -> Option<GpuRenderer> {
    match GpuRenderer::from_cpu(cpu) {
        Ok(gpu) => Some(gpu),
        Err(GpuError::NoAdapter(e)) if std::env::var_os("MASON_REQUIRE_GPU").is_none() => {
            // Right for a laptop without Vulkan; CI sets MASON_REQUIRE_GPU so that it cannot pass this way.
            eprintln!("skipped, no GPU adapter (set MASON_REQUIRE_GPU=1 to make this a failure): {e}");
            None
        }
        Err(e) => panic!("{e}"),
    }
}

#[test]
fn gpu_frames_match_cpu_frames_within_one_level() {
    // An odd size too: rows that do not fill a vector block, bytes that do not fill a word.
    for (w, h) in [(160, 120), (97, 61)] {
        let config = DigitConfig::with_size(w, h);
        let mut cpu = Renderer::new(config.clone()).unwrap();
        let Some(mut gpu) = gpu_or_skip(&cpu) else { return };
        eprintln!("adapter: {:?}", gpu.adapter());
        let contacts = [
            (Contact::Sphere { radius_m: 0.004 }, [0.0015, -0.001], 0.0012),
            (Contact::Edge, [0.002, 0.0], 0.0006),
            (Contact::Face, [0.0, 0.0], 0.001),
            (Contact::Sphere { radius_m: 0.0 }, [0.0, 0.0], 0.0),
        ];
        for (k, (contact, centre, press)) in contacts.into_iter().enumerate() {
            let depth = contacts::depth_map(&config, contact, centre, press);
            let seed = 40 + k as u64;
            let expected = cpu.render(&depth, seed).unwrap();
            let frame = gpu.render(&depth, seed).unwrap();
            assert_eq!(frame.pressed_m, expected.pressed_m);
            assert_eq!(frame.rgb.len(), expected.rgb.len());
            let worst = frame.rgb.iter().zip(&expected.rgb).map(|(a, b)| a.abs_diff(*b)).max().unwrap();
            let differing = frame.rgb.iter().zip(&expected.rgb).filter(|(a, b)| a != b).count();
            eprintln!("{w}×{h} {contact:?}: {differing} of {} bytes differ, by at most {worst}", frame.rgb.len());
            assert!(worst <= 1, "{w}×{h} {contact:?}: a byte differs by {worst} levels");
        }
    }
}

#[test]
fn the_gpu_path_names_what_it_does_not_take() {
    let config = DigitConfig { smoothing: Smoothing::Recursive, ..DigitConfig::with_size(64, 48) };
    let err = GpuRenderer::new(config).err().expect("recursive smoothing is refused");
    assert!(err.to_string().contains("Recursive"), "{err}");
    let config = DigitConfig::with_size(64, 48);
    let Some(mut gpu) = gpu_or_skip(&Renderer::new(config).unwrap()) else { return };
    let err = gpu.render(&[0.03; 10], 0).unwrap_err().to_string();
    assert!(err.contains("64×48"), "{err}");
}
