//! A simulated DIGIT on each fingertip (design §4): what the parts' geometry looks like through the
//! gel at the fingertip's pose, rendered by `mason-tactile`.
//!
//! The physics keeps the fingers and the parts from interpenetrating, so, as TACTO does, the gel's
//! deformation comes from the contact force: the geometry in front of the pad is pushed into the
//! gel by `press = min(force / force_at_full_press, 1) · max_press`.

use mason_tactile::{DigitConfig, Frame, Renderer};
use rapier3d::math::{Pose, Vector};
use rapier3d::parry::query::Ray;
use serde::{Deserialize, Serialize};

use crate::{BodyKind, SimError, World};

/// Settings of the fingertip sensors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TactileConfig {
    /// The sensor's optics and image size. Default: `assets/sensors/digit.toml` at 320 × 240
    /// (DIGIT's QVGA), a quarter of the seed's pixels.
    pub digit: DigitConfig,
    /// Contact force at which the press reaches `max_press_m`, N. Default 150 (a firm grasp of the bundled gripper squeezes 40 to 100 N).
    pub force_at_full_press_n: f32,
    /// The deepest press, m. Default 0.005 (TACTO's cap).
    pub max_press_m: f32,
}

impl Default for TactileConfig {
    fn default() -> Self {
        Self { digit: DigitConfig::qvga(), force_at_full_press_n: 150.0, max_press_m: 0.005 }
    }
}

/// One measurement of both fingertips, `[left, right]`.
#[derive(Clone, Debug, PartialEq)]
pub struct TactileReading {
    /// The two frames: pressed depth and RGB.
    pub frames: [Frame; 2],
    /// The normal force on each pad, N.
    pub forces_n: [f32; 2],
    /// The press each force gave, m.
    pub press_m: [f32; 2],
}

/// The two fingertip sensors: a renderer and a depth buffer each, kept between measurements.
pub struct FingertipSensors {
    config: TactileConfig,
    sides: [(Renderer, Vec<f32>); 2],
}

impl FingertipSensors {
    /// Sensors with these settings.
    pub fn new(config: TactileConfig) -> Result<Self, SimError> {
        let invalid = |field, problem: String| SimError::InvalidConfig { field, problem };
        if !(config.force_at_full_press_n > 0.0 && config.force_at_full_press_n.is_finite()) {
            return Err(invalid(
                "tactile.force_at_full_press_n",
                format!("{}: expected > 0", config.force_at_full_press_n),
            ));
        }
        if !(config.max_press_m >= 0.0 && config.max_press_m <= 0.02) {
            return Err(invalid("tactile.max_press_m", format!("{}: expected 0 to 0.02 m", config.max_press_m)));
        }
        let renderer = || Renderer::new(config.digit.clone()).map_err(|e| invalid("tactile.digit", e.to_string()));
        let depth = || vec![f32::INFINITY; config.digit.width * config.digit.height];
        let sides = [(renderer()?, depth()), (renderer()?, depth())];
        Ok(Self { config, sides })
    }

    /// The settings.
    pub fn config(&self) -> &TactileConfig {
        &self.config
    }

    /// Measures both fingertips in the world's current state; `seed` drives the gel noise.
    pub fn sense(&mut self, world: &World, seed: u64) -> Result<TactileReading, SimError> {
        let poses = world.fingertip_poses()?;
        let mut forces_n = [0.0f32; 2];
        for part in 0..world.parts().len() {
            let f = world.finger_contact_forces(part)?;
            forces_n[0] += f[0];
            forces_n[1] += f[1];
        }
        let press_m = forces_n.map(|f| (f / self.config.force_at_full_press_n).min(1.0) * self.config.max_press_m);
        let shapes = world.shapes();
        let config = &self.config;
        // The two fingertips are independent: one on each core.
        let [left, right] = &mut self.sides;
        let measure = |(renderer, depth): &mut (Renderer, Vec<f32>), side: usize| {
            depth_map(config, &shapes, poses[side], press_m[side], depth);
            renderer
                .render(depth, seed.wrapping_mul(2).wrapping_add(side as u64))
                .map_err(|e| SimError::InvalidCommand { field: "tactile", problem: e.to_string() })
        };
        let (left, right) = rayon::join(|| measure(left, 0), || measure(right, 1));
        Ok(TactileReading { frames: [left?, right?], forces_n, press_m })
    }
}

/// What the camera inside the pad sees: for each gel pixel, the distance along the sensor's axis
/// to the nearest part surface, pushed `press_m` towards the gel (orthographic over the small gel,
/// as the contact primitives are), into `depth`. Rays are cast only inside each part's bounds.
fn depth_map(
    config: &TactileConfig,
    shapes: &[(BodyKind, &dyn rapier3d::parry::shape::Shape, Pose)],
    world_from_sensor: Pose,
    press_m: f32,
    depth: &mut [f32],
) {
    let digit = &config.digit;
    let (w, h, px) = (digit.width, digit.height, digit.pixel_m());
    depth.fill(f32::INFINITY);
    // Rays start this far behind the gel's surface, so parts already pressing in are seen.
    let behind_m = config.max_press_m + digit.elastomer_thickness_m;
    let reach_m = behind_m + digit.elastomer_thickness_m;
    let sensor_from_world = world_from_sensor.inverse();
    for (kind, shape, world_from_shape) in shapes {
        if !matches!(kind, BodyKind::Part(_)) {
            continue;
        }
        let sensor_from_shape = sensor_from_world * *world_from_shape;
        let aabb = shape.compute_aabb(&sensor_from_shape);
        if aabb.maxs.z < -behind_m || aabb.mins.z > reach_m {
            continue;
        }
        let column = |x: f32| ((x / px + w as f32 * 0.5).floor().max(0.0) as usize).min(w);
        let row = |y: f32| ((y / px + h as f32 * 0.5).floor().max(0.0) as usize).min(h);
        let (x0, x1) = (column(aabb.mins.x), (column(aabb.maxs.x) + 1).min(w));
        let (y0, y1) = (row(aabb.mins.y), (row(aabb.maxs.y) + 1).min(h));
        let shape_from_sensor = sensor_from_shape.inverse();
        let direction = shape_from_sensor.rotation * Vector::Z;
        let max_toi = reach_m + behind_m;
        let box_ray = shape.as_cuboid().map(|c| BoxRay::new(c.half_extents, direction));
        for y in y0..y1 {
            for x in x0..x1 {
                let gx = (x as f32 + 0.5 - w as f32 * 0.5) * px;
                let gy = (y as f32 + 0.5 - h as f32 * 0.5) * px;
                let origin = shape_from_sensor.transform_point(Vector::new(gx, gy, -behind_m));
                let hit = match &box_ray {
                    Some(b) => b.cast(origin, max_toi),
                    None => shape.cast_local_ray(&Ray::new(origin, direction), max_toi, true),
                };
                let Some(t) = hit else { continue };
                let d = digit.max_depth_m() + (t - behind_m) - press_m;
                let cell = &mut depth[y * w + x];
                *cell = cell.min(d);
            }
        }
    }
}

/// Rays of one direction against a solid box centred at the origin (slab test): the parts are
/// boxes, and parry's general ray cast costs several times more per pixel.
struct BoxRay {
    half: Vector,
    direction: Vector,
    inverse: Vector,
}

impl BoxRay {
    fn new(half: Vector, direction: Vector) -> Self {
        Self { half, direction, inverse: Vector::ONE / direction }
    }

    /// The time of impact from `origin` (0 from inside), if within `max_toi`; as parry's solid
    /// `cast_local_ray`.
    fn cast(&self, origin: Vector, max_toi: f32) -> Option<f32> {
        let (mut enter, mut exit) = (0.0f32, max_toi);
        for i in 0..3 {
            let (o, h) = (origin[i], self.half[i]);
            if self.direction[i].abs() < 1e-9 {
                if o.abs() > h {
                    return None;
                }
                continue;
            }
            let (a, b) = ((-h - o) * self.inverse[i], (h - o) * self.inverse[i]);
            enter = enter.max(a.min(b));
            exit = exit.min(a.max(b));
        }
        (enter <= exit).then_some(enter)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rapier3d::parry::query::RayCast;
    use rapier3d::parry::shape::Cuboid;

    #[test]
    fn the_box_slab_test_agrees_with_parrys_ray_cast() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut hits = 0;
        for _ in 0..20_000 {
            let half =
                Vector::new(rng.random_range(0.01..0.2), rng.random_range(0.01..0.2), rng.random_range(0.01..0.2));
            let mut direction =
                Vector::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            // Axis-aligned rays too, as a part held squarely gives.
            if rng.random_bool(0.2) {
                direction = Vector::Z;
            }
            let direction = direction.normalize();
            let origin =
                Vector::new(rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3));
            let max_toi = rng.random_range(0.0..0.5);
            let ours = BoxRay::new(half, direction).cast(origin, max_toi);
            let parry = Cuboid::new(half).cast_local_ray(&Ray::new(origin, direction), max_toi, true);
            match (ours, parry) {
                (Some(a), Some(b)) => {
                    hits += 1;
                    assert!((a - b).abs() < 1e-5, "{a} vs {b}");
                }
                (None, None) => {}
                other => panic!("half {half} origin {origin} direction {direction} max {max_toi}: {other:?}"),
            }
        }
        assert!(hits > 1000, "{hits} hits: the test must exercise hits");
    }
}
