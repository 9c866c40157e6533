//! Golden frames of the canonical contacts at 160 × 120: review `tests/golden/*.png` by eye;
//! re-mint them after an intended change with `MASON_BLESS=1 cargo test -p mason-tactile --test golden`.

use mason_tactile::{Contact, DigitConfig, Renderer, contacts};

fn check(name: &str, contact: Contact, press_m: f32) {
    let config = DigitConfig::with_size(160, 120);
    let depth = contacts::depth_map(&config, contact, [0.0, 0.0], press_m);
    let frame = Renderer::new(config).unwrap().render(&depth, 3).unwrap().to_image();
    let golden = format!("{}/tests/golden/{name}.png", env!("CARGO_MANIFEST_DIR"));
    if std::env::var_os("MASON_BLESS").is_some() {
        frame.save(&golden).unwrap();
    }
    let expected = image::open(&golden).expect("golden frame missing: re-mint with MASON_BLESS=1").to_rgb8();
    assert_eq!(expected.dimensions(), frame.dimensions());
    // Tolerance: at most 0.5 % of pixels may differ by more than 2/255 in any channel (SIMD and
    // scalar shading round differently).
    let differing = expected
        .pixels()
        .zip(frame.pixels())
        .filter(|(a, b)| a.0.iter().zip(b.0).any(|(x, y)| x.abs_diff(y) > 2))
        .count();
    let share = differing as f64 / f64::from(expected.width() * expected.height());
    assert!(
        share <= 0.005,
        "{name}: {:.2} % of pixels differ from {golden}; if intended, re-mint with MASON_BLESS=1",
        share * 100.0
    );
}

#[test]
fn golden_sphere() {
    check("sphere_r4mm_press1mm", Contact::Sphere { radius_m: 0.004 }, 0.001);
}

#[test]
fn golden_edge() {
    check("edge_press0.5mm", Contact::Edge, 0.0005);
}

#[test]
fn golden_face() {
    check("face_press1mm", Contact::Face, 0.001);
}
