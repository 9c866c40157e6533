//! The default background: what a DIGIT shows with nothing touching, made up rather than
//! photographed (a real sensor's PNG replaces it through `Renderer::with_background`).

/// A grey gel lit from three sides: each LED tints the edge it sits at, the centre is darker, as
/// on the real sensor.
pub fn procedural(width: usize, height: usize) -> image::RgbImage {
    let (cx, cy) = (width as f32 * 0.5, height as f32 * 0.5);
    let radius = cx.hypot(cy);
    // Tints towards the three LEDs' sides (left red, bottom-right green, top-right blue).
    let tints = [
        ([-1.0f32, 0.0], [40.0f32, -10.0, -10.0]),
        ([0.5, 0.866], [-10.0, 35.0, -10.0]),
        ([0.5, -0.866], [-10.0, -10.0, 40.0]),
    ];
    image::RgbImage::from_fn(width as u32, height as u32, |x, y| {
        let (dx, dy) = ((x as f32 - cx) / radius, (y as f32 - cy) / radius);
        let r = (dx * dx + dy * dy).sqrt();
        let mut c = [118.0f32, 118.0, 124.0].map(|v| v * (0.9 + 0.25 * r));
        for (dir, tint) in tints {
            let along = (dx * dir[0] + dy * dir[1]).max(0.0);
            for k in 0..3 {
                c[k] += tint[k] * along;
            }
        }
        image::Rgb(c.map(|v| v.clamp(0.0, 255.0).round() as u8))
    })
}
