//! The renderer's properties: background and noise alone without contact, larger imprints for
//! deeper presses, seeded frames, every smoothing alike, errors named.

use mason_tactile::{Contact, DigitConfig, Renderer, Smoothing, contacts};

fn changed_pixels(a: &[u8], b: &[u8], threshold: u8) -> usize {
    a.chunks_exact(3)
        .zip(b.chunks_exact(3))
        .filter(|(p, q)| p.iter().zip(*q).any(|(x, y)| x.abs_diff(*y) > threshold))
        .count()
}

fn nothing(config: &DigitConfig) -> Vec<f32> {
    vec![f32::INFINITY; config.width * config.height]
}

#[test]
fn without_contact_the_frame_is_background_and_noise_only() {
    let config = DigitConfig::qvga();
    let mut textured = Renderer::new(config.clone()).unwrap();
    let mut smooth = Renderer::new(DigitConfig { texture_sigma_m: 0.0, ..config.clone() }).unwrap();
    let a = textured.render(&nothing(&config), 1).unwrap();
    let flat = smooth.render(&nothing(&config), 1).unwrap();
    assert_eq!(a.contact_pixels(), 0);
    // Without texture the flat gel shades every pixel of one background colour alike: the
    // frame's pixels come from the background through one fixed per-pixel map.
    let mean_diff =
        a.rgb.iter().zip(&flat.rgb).map(|(x, y)| f64::from(x.abs_diff(*y))).sum::<f64>() / a.rgb.len() as f64;
    assert!(mean_diff > 0.05 && mean_diff < 6.0, "the noise changes pixels a little: mean {mean_diff}");
    let background = mason_tactile::procedural_background(config.width, config.height);
    let (x, y) = (160, 120);
    let i = 3 * (y * config.width + x);
    // By hand at the centre, flat normal (0, 0, 1): each light blends towards its colour by
    // α = kd·l_z + ks·(l_z)^5 (R·V = 2 l_z − l_z), from ka · background, then the blur.
    let mut c = background.get_pixel(x as u32, y as u32).0.map(|v| f32::from(v) * config.ka);
    for l in &config.lights {
        let n = l.direction.iter().map(|v| v * v).sum::<f32>().sqrt();
        let lz = l.direction[2] / n;
        let alpha = l.kd * lz + l.ks * lz.powf(config.shininess);
        for (c, color) in c.iter_mut().zip(l.color) {
            *c = (1.0 - alpha) * *c + alpha * color;
        }
    }
    for (k, expected) in c.iter().enumerate() {
        assert!((f32::from(flat.rgb[i + k]) - expected).abs() <= 1.5, "channel {k}: {} vs {expected}", flat.rgb[i + k]);
    }
}

#[test]
fn a_deeper_press_changes_a_larger_area() {
    let config = DigitConfig::qvga();
    let mut r = Renderer::new(config.clone()).unwrap();
    let free = r.render(&nothing(&config), 3).unwrap();
    let mut last = 0;
    for press_mm in [0.25f32, 0.5, 1.0, 2.0] {
        let depth = contacts::depth_map(&config, Contact::Sphere { radius_m: 0.006 }, [0.0, 0.0], press_mm * 1e-3);
        let frame = r.render(&depth, 3).unwrap();
        let changed = changed_pixels(&frame.rgb, &free.rgb, 12);
        assert!(changed > last, "{press_mm} mm changes {changed} pixels, not more than {last}");
        last = changed;
        assert!(frame.pressed_m.iter().copied().fold(0.0, f32::max) >= press_mm * 1e-3 * 0.99);
    }
}

#[test]
fn the_same_seed_gives_the_same_frame_and_another_seed_another() {
    let config = DigitConfig::qvga();
    let depth = contacts::depth_map(&config, Contact::Edge, [0.001, 0.0], 0.001);
    let mut r = Renderer::new(config).unwrap();
    let a = r.render(&depth, 11).unwrap();
    assert_eq!(a, r.render(&depth, 11).unwrap());
    assert_ne!(a.rgb, r.render(&depth, 12).unwrap().rgb);
}

#[test]
fn every_smoothing_gives_nearly_the_same_image() {
    let config = DigitConfig::qvga();
    let depth = contacts::depth_map(&config, Contact::Sphere { radius_m: 0.004 }, [0.0, 0.0], 0.0015);
    let render =
        |smoothing| Renderer::new(DigitConfig { smoothing, ..config.clone() }).unwrap().render(&depth, 5).unwrap();
    let exact = render(Smoothing::Exact);
    for smoothing in [Smoothing::Recursive, Smoothing::HalfResolution] {
        let other = render(smoothing);
        let mean = exact.rgb.iter().zip(&other.rgb).map(|(x, y)| f64::from(x.abs_diff(*y))).sum::<f64>()
            / exact.rgb.len() as f64;
        assert!(mean < 2.0, "{smoothing:?}: mean difference {mean} levels");
    }
}

#[test]
fn bad_depth_maps_and_settings_are_named() {
    let config = DigitConfig::qvga();
    let mut r = Renderer::new(config.clone()).unwrap();
    let err = r.render(&[0.03; 10], 0).unwrap_err().to_string();
    assert!(err.contains("320×240"), "{err}");
    let mut depth = nothing(&config);
    depth[3 * 320 + 5] = f32::NAN;
    let err = r.render(&depth, 0).unwrap_err().to_string();
    assert!(err.contains("(5, 3)"), "{err}");
    let err = DigitConfig::from_toml("elastomer_thickness_m = -1.0\n", "gel.toml").unwrap_err().to_string();
    assert!(err.contains("gel.toml") && err.contains("elastomer_thickness_m"), "{err}");
    let err = DigitConfig::from_toml("thickness = 1.0\n", "gel.toml").unwrap_err().to_string();
    assert!(err.contains("thickness"), "{err}");
    assert_eq!(DigitConfig::from_toml("", "empty.toml").unwrap(), DigitConfig::default());
}
