use mason_model::{DEFAULT_PART, PartType};
use mason_sim::depth_camera::{DepthCamera, DepthCameraConfig, looking_at};
use mason_sim::{SimConfig, World};
use rapier3d::math::{Pose, Vector};

#[test]
fn a_camera_above_a_block_sees_the_ground_and_the_block_top_at_their_depths() {
    let mut world = World::new(SimConfig::default()).unwrap();
    world.add_part(DEFAULT_PART, &PartType::default(), Pose::from_translation(Vector::new(0.0, 0.0, 0.05)));
    let camera = DepthCamera::new(DepthCameraConfig::default()).unwrap();
    let pose = looking_at(Vector::new(0.0, 0.0, 1.5), Vector::ZERO, Vector::Y);
    let frame = camera.capture(&world, pose);
    assert_eq!((frame.width, frame.height, frame.depth_m.len()), (1024, 768, 1024 * 768));
    let at = |x: u32, y: u32| frame.depth_m[(y * frame.width + x) as usize];
    // The block's top, 0.10 m up, fills the centre; the ground is 1.5 m away at the corners'
    // optical-axis depth too (a plane facing the camera).
    assert!((at(512, 384) - 1.4).abs() < 1e-3, "centre {}", at(512, 384));
    assert!((at(5, 5) - 1.5).abs() < 1e-3, "corner {}", at(5, 5));
    let png = frame.to_png_mm();
    assert_eq!(png.get_pixel(512, 384).0[0], 1400);
    // The block's 0.20 m side runs along world y, the image's vertical: 0.20 / (2 · 1.4 · tan 27.5°)
    // of the image height.
    let block_px = (0..768).filter(|y| (at(512, *y) - 1.4).abs() < 1e-3).count() as f32;
    let expected = 0.20 / (2.0 * 1.4 * 27.5f32.to_radians().tan()) * 768.0;
    assert!((block_px - expected).abs() < 3.0, "{block_px} px, expected {expected}");
    // Looking up at the sky, or at a wall nearer than the minimum range: no readings.
    let up = camera.capture(&world, looking_at(Vector::new(0.0, 0.0, 1.5), Vector::new(0.0, 0.0, 3.0), Vector::Y));
    assert!(up.depth_m.iter().all(|d| *d == 0.0));
    let close = camera.capture(&world, looking_at(Vector::new(0.0, 0.0, 0.2), Vector::ZERO, Vector::Y));
    assert!(close.depth_m.iter().all(|d| *d == 0.0 || *d >= 0.25));
}

#[test]
fn bad_depth_camera_settings_are_named() {
    let err = DepthCamera::new(DepthCameraConfig { min_range_m: 10.0, ..Default::default() }).err().unwrap();
    assert!(err.to_string().contains("range"), "{err}");
}
