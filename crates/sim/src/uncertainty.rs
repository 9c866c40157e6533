//! What a real cell never knows exactly, as settings whose defaults are zero: where the part sits
//! in the fingers, its mass and friction, the finger pads' friction, the servos' delay, gain and
//! noise, and the depth camera's noise. Each episode (or build) draws one [`Draw`] from its seed;
//! with every setting at zero nothing is drawn and nothing changes, to the bit.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rapier3d::math::{Pose, Rotation, Vector};
use serde::{Deserialize, Serialize};

use crate::{PartId, SimError, World};

/// The uncertainty settings. Every range is drawn uniformly, once per episode, from its seed.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Uncertainty {
    /// The part's offset in the fingers along its long horizontal axis, ± mm (example 15).
    pub grasp_along_mm: f32,
    /// … and across it in the pads' plane, along the tool axis, ± mm (example 15): a positive
    /// offset holds the part higher in the fingers. Deeper than [`MAX_DEEPER_MM`] the part's top
    /// would touch the gripper body, so draws stop there.
    pub grasp_across_mm: f32,
    /// The part's rotation in the fingers about their closing axis, ± degrees (example 5).
    pub grasp_rotation_deg: f32,
    /// The part's mass scaled by 1 ± this fraction (example 0.3: ±30 %).
    pub part_mass_fraction: f32,
    /// The part's friction coefficient, drawn from `[low, high]` (example `[0.5, 1.0]`); none: the
    /// part type's.
    pub part_friction: Option<[f32; 2]>,
    /// The finger pads' friction coefficient, drawn from `[low, high]`; none: `SimConfig`'s
    /// `pad_friction`.
    pub pad_friction: Option<[f32; 2]>,
    /// The servos act on the command of the previous control step (one step, 50 ms, of delay).
    pub servo_delay: bool,
    /// Each arm joint's velocity gain, 1 ± this fraction, drawn per episode (example 0.05).
    pub servo_gain_fraction: f32,
    /// Gaussian noise on each commanded joint velocity, every control step, as a fraction of the
    /// joint's velocity limit (1σ; example 0.002).
    pub servo_noise_fraction: f32,
    /// The depth camera's noise.
    pub depth: DepthNoise,
}

/// The deepest a grasp offset puts the part into the fingers, mm: the bundled grasp leaves the
/// part's top 10 mm below the gripper body.
pub const MAX_DEEPER_MM: f32 = 8.0;

/// Depth-camera noise after the Intel RealSense LiDAR Camera L515 data sheet (rev. 003, 2021):
/// temporal noise 2.5 mm (1σ) at 1 m, growing with distance (to 15.5 mm at 9 m), and depth in units
/// of 0.25 mm. Defaults are zero (a perfect camera); [`DepthNoise::l515`] gives the data sheet's.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DepthNoise {
    /// Gaussian noise on each pixel's depth at 1 m, mm (1σ); it grows linearly with the depth
    /// (the data sheet: 2.5 mm at 1 m).
    pub sigma_at_1m_mm: f32,
    /// Depth reported in steps of this, mm (the L515's depth unit: 0.25). 0: not quantised.
    pub quantisation_mm: f32,
    /// Share of the pixels that report no depth (0), drawn per frame. The data sheet gives no
    /// figure; it depends on the surfaces.
    pub dropout: f32,
}

impl DepthNoise {
    /// The L515 data sheet's temporal noise and depth unit, with 1 % of the pixels dropped.
    pub fn l515() -> Self {
        Self { sigma_at_1m_mm: 2.5, quantisation_mm: 0.25, dropout: 0.01 }
    }

    /// Whether it changes any depth.
    pub fn is_zero(&self) -> bool {
        self.sigma_at_1m_mm == 0.0 && self.quantisation_mm == 0.0 && self.dropout == 0.0
    }

    /// Adds the noise to depths in metres (0: no reading, left so), drawing from `rng`.
    pub fn apply(&self, depth_m: &mut [f32], rng: &mut ChaCha8Rng) {
        if self.is_zero() {
            return;
        }
        let unit = Normal::new(0.0f32, 1.0).expect("unit normal");
        let step_m = self.quantisation_mm * 1e-3;
        for d in depth_m.iter_mut().filter(|d| **d > 0.0) {
            if self.dropout > 0.0 && rng.random::<f32>() < self.dropout {
                *d = 0.0;
                continue;
            }
            let mut noisy = *d + unit.sample(rng) * self.sigma_at_1m_mm * 1e-3 * *d;
            if step_m > 0.0 {
                noisy = (noisy / step_m).round() * step_m;
            }
            *d = noisy.max(f32::MIN_POSITIVE);
        }
    }

    fn check(&self) -> Result<(), SimError> {
        check_range("depth.sigma_at_1m_mm", self.sigma_at_1m_mm, 0.0, 50.0, "0 to 50 mm")?;
        check_range("depth.quantisation_mm", self.quantisation_mm, 0.0, 10.0, "0 to 10 mm")?;
        check_range("depth.dropout", self.dropout, 0.0, 1.0, "a share, 0 to 1")
    }
}

impl Uncertainty {
    /// Whether every setting is zero: an episode then draws nothing.
    pub fn is_zero(&self) -> bool {
        *self == Self::default()
    }

    /// Refuses settings out of range, naming the field.
    pub fn check(&self) -> Result<(), SimError> {
        check_range("grasp_along_mm", self.grasp_along_mm, 0.0, 50.0, "0 to 50 mm")?;
        check_range("grasp_across_mm", self.grasp_across_mm, 0.0, 50.0, "0 to 50 mm")?;
        check_range("grasp_rotation_deg", self.grasp_rotation_deg, 0.0, 30.0, "0 to 30 degrees")?;
        check_range("part_mass_fraction", self.part_mass_fraction, 0.0, 0.9, "0 to 0.9 (±90 %)")?;
        check_range("servo_gain_fraction", self.servo_gain_fraction, 0.0, 0.5, "0 to 0.5")?;
        check_range("servo_noise_fraction", self.servo_noise_fraction, 0.0, 0.5, "0 to 0.5 of the limit")?;
        for (field, range) in [("part_friction", self.part_friction), ("pad_friction", self.pad_friction)] {
            if let Some([lo, hi]) = range
                && !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi && hi <= 3.0)
            {
                return Err(SimError::InvalidConfig {
                    field,
                    problem: format!("[{lo}, {hi}]: expected 0 ≤ low ≤ high ≤ 3"),
                });
            }
        }
        self.depth.check()
    }

    /// Whether the servos lag, scale or wander: only then does a draw carry a [`Servo`].
    pub fn moves_servos(&self) -> bool {
        self.servo_delay || self.servo_gain_fraction > 0.0 || self.servo_noise_fraction > 0.0
    }

    /// The draw for the episode or build seeded `seed`, for an arm of `joints` joints. The stream
    /// is the uncertainty's own, so the task's other draws stay what they were.
    pub fn draw(&self, seed: u64, joints: usize) -> Draw {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x756e_6365_7274_6169);
        let mut spread = |h: f32| if h > 0.0 { rng.random_range(-h..=h) } else { 0.0 };
        let along = spread(self.grasp_along_mm) * 1e-3;
        let across = spread(self.grasp_across_mm).min(MAX_DEEPER_MM) * 1e-3;
        let turn = spread(self.grasp_rotation_deg).to_radians();
        let mass_scale = 1.0 + spread(self.part_mass_fraction);
        let gains = (0..joints).map(|_| 1.0 + spread(self.servo_gain_fraction)).collect();
        let mut within =
            |range: Option<[f32; 2]>| range.map(|[lo, hi]| if hi > lo { rng.random_range(lo..=hi) } else { lo });
        let part_friction = within(self.part_friction);
        let pad_friction = within(self.pad_friction);
        Draw {
            grasp: GraspOffset { along_m: along, across_m: across, rotation_rad: turn },
            mass_scale,
            part_friction,
            pad_friction,
            servo: self.moves_servos().then(|| Servo {
                delay: self.servo_delay,
                gains,
                noise_fraction: self.servo_noise_fraction,
                previous: None,
                rng: ChaCha8Rng::seed_from_u64(seed ^ 0x7365_7276_6f73_0001),
            }),
        }
    }
}

/// Where the part sits in the fingers relative to the nominal grasp, in the part's frame as the
/// top grasp holds it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GraspOffset {
    /// Along the part's long horizontal axis, m.
    pub along_m: f32,
    /// Along the tool axis, m (positive: higher in the fingers).
    pub across_m: f32,
    /// About the fingers' closing axis, rad.
    pub rotation_rad: f32,
}

impl GraspOffset {
    /// Whether the part sits exactly as nominal.
    pub fn is_zero(&self) -> bool {
        *self == Self::default()
    }

    /// The part's pose in the TCP frame, held off the nominal top grasp `tcp_from_part` by this,
    /// in the TCP's frame (x the fingers' closing axis, y along the part's long side, z the tool
    /// axis, pointing down): shifted along y and up the tool axis, turned about x through the TCP,
    /// where the pads hold it.
    pub fn apply(&self, tcp_from_part: Pose) -> Pose {
        if self.is_zero() {
            return tcp_from_part;
        }
        let shift = Vector::new(0.0, self.along_m, -self.across_m);
        Pose::from_parts(shift, Rotation::from_rotation_x(self.rotation_rad)) * tcp_from_part
    }
}

/// One episode's draw.
#[derive(Clone, Debug)]
pub struct Draw {
    /// Where the part sits in the fingers.
    pub grasp: GraspOffset,
    /// The part's mass, as a multiple of its type's.
    pub mass_scale: f32,
    /// The part's friction, if drawn.
    pub part_friction: Option<f32>,
    /// The pads' friction, if drawn.
    pub pad_friction: Option<f32>,
    /// The servos, where they lag, scale or wander ([`Uncertainty::moves_servos`]); none, the
    /// commands act as given.
    pub servo: Option<Servo>,
}

impl Draw {
    /// Gives `part` its drawn mass and friction and the pads theirs (nothing where nothing was
    /// drawn).
    pub fn apply_to(&self, world: &mut World, part: PartId) -> Result<(), SimError> {
        if self.mass_scale != 1.0 || self.part_friction.is_some() {
            world.set_part_physics(part, self.mass_scale, self.part_friction)?;
        }
        if let Some(f) = self.pad_friction {
            world.set_pad_friction(f)?;
        }
        Ok(())
    }
}

/// The servos' delay, gains and noise over an episode.
#[derive(Clone, Debug)]
pub struct Servo {
    delay: bool,
    gains: Vec<f32>,
    noise_fraction: f32,
    previous: Option<Vec<f32>>,
    rng: ChaCha8Rng,
}

impl Servo {
    /// The joint velocities the servos act on when `wanted` (rad/s) is commanded now, given the
    /// joints' velocity limits: the previous command with a delay, each times its gain, plus noise.
    /// Without delay, gains and noise it is `wanted` itself.
    pub fn command(&mut self, wanted: &[f32], limits: &[f32]) -> Vec<f32> {
        let acted = match (self.delay, self.previous.replace(wanted.to_vec())) {
            (true, Some(previous)) => previous,
            (true, None) => vec![0.0; wanted.len()],
            (false, _) => wanted.to_vec(),
        };
        let unit = Normal::new(0.0f32, 1.0).expect("unit normal");
        acted
            .iter()
            .zip(limits)
            .enumerate()
            .map(|(j, (v, limit))| {
                let gain = self.gains.get(j).copied().unwrap_or(1.0);
                let noise = if self.noise_fraction > 0.0 {
                    unit.sample(&mut self.rng) * self.noise_fraction * limit
                } else {
                    0.0
                };
                if gain == 1.0 && noise == 0.0 { *v } else { v * gain + noise }
            })
            .collect()
    }
}

fn check_range(field: &'static str, value: f32, lo: f32, hi: f32, expected: &str) -> Result<(), SimError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(SimError::InvalidConfig { field, problem: format!("{value}: expected {expected}") })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example() -> Uncertainty {
        Uncertainty {
            grasp_along_mm: 15.0,
            grasp_across_mm: 15.0,
            grasp_rotation_deg: 5.0,
            part_mass_fraction: 0.3,
            part_friction: Some([0.5, 1.0]),
            pad_friction: Some([0.8, 1.2]),
            servo_delay: true,
            servo_gain_fraction: 0.05,
            servo_noise_fraction: 0.002,
            depth: DepthNoise::l515(),
        }
    }

    #[test]
    fn zero_settings_draw_the_nominal_episode() {
        let draw = Uncertainty::default().draw(7, 6);
        assert!(draw.grasp.is_zero() && draw.mass_scale == 1.0 && draw.part_friction.is_none());
        assert!(draw.servo.is_none(), "the commands act as given");
        // A servo that only lags passes each command on unchanged, bit for bit, a step later.
        let mut servo = Uncertainty { servo_delay: true, ..Uncertainty::default() }.draw(7, 6).servo.unwrap();
        let wanted = [0.1, -0.2, 0.3, 0.0, 1e-7, -2.0];
        servo.command(&wanted, &[2.0; 6]);
        for _ in 0..3 {
            assert_eq!(servo.command(&wanted, &[2.0; 6]), wanted.to_vec(), "bit for bit");
        }
        let mut depth = vec![1.0, 0.0, 2.5];
        DepthNoise::default().apply(&mut depth, &mut ChaCha8Rng::seed_from_u64(0));
        assert_eq!(depth, [1.0, 0.0, 2.5]);
    }

    #[test]
    fn draws_stay_within_their_ranges_and_follow_the_seed() {
        let u = example();
        let (mut deepest, mut widest) = (0.0f32, 0.0f32);
        for seed in 0..200 {
            let d = u.draw(seed, 6);
            assert!(d.grasp.along_m.abs() <= 0.015 && d.grasp.rotation_rad.abs() <= 5f32.to_radians());
            assert!((-0.015..=MAX_DEEPER_MM * 1e-3).contains(&d.grasp.across_m));
            assert!((0.7..=1.3).contains(&d.mass_scale));
            assert!((0.5..=1.0).contains(&d.part_friction.unwrap()) && (0.8..=1.2).contains(&d.pad_friction.unwrap()));
            deepest = deepest.max(d.grasp.across_m);
            widest = widest.max(d.grasp.along_m.abs());
        }
        assert!(deepest > 0.007 && widest > 0.014, "the ranges are used: {deepest} {widest}");
        let (a, b) = (u.draw(3, 6), u.draw(3, 6));
        let gains = |d: &Draw| d.servo.as_ref().unwrap().gains.clone();
        assert_eq!((a.grasp, a.mass_scale, gains(&a)), (b.grasp, b.mass_scale, gains(&b)));
        assert_ne!(u.draw(3, 6).grasp, u.draw(4, 6).grasp);
    }

    #[test]
    fn the_servos_lag_one_step_scale_and_add_noise() {
        let u = Uncertainty { servo_delay: true, ..Uncertainty::default() };
        let mut servo = u.draw(0, 2).servo.unwrap();
        assert_eq!(servo.command(&[1.0, 2.0], &[2.0; 2]), [0.0, 0.0], "nothing commanded before");
        assert_eq!(servo.command(&[3.0, 4.0], &[2.0; 2]), [1.0, 2.0], "the previous step's");
        let gains = Uncertainty { servo_gain_fraction: 0.1, ..Uncertainty::default() };
        let mut servo = gains.draw(1, 2).servo.unwrap();
        let acted = servo.command(&[1.0, 1.0], &[2.0; 2]);
        assert!(acted.iter().all(|v| (0.9..=1.1).contains(v)) && acted[0] != acted[1], "{acted:?}");
        let noisy = Uncertainty { servo_noise_fraction: 0.01, ..Uncertainty::default() };
        let mut servo = noisy.draw(2, 1).servo.unwrap();
        let samples: Vec<f32> = (0..2000).map(|_| servo.command(&[0.0], &[2.0])[0]).collect();
        let sd = (samples.iter().map(|v| v * v).sum::<f32>() / samples.len() as f32).sqrt();
        assert!((sd - 0.02).abs() < 0.002, "noise 1σ {sd}, expected 0.02 rad/s");
    }

    #[test]
    fn the_depth_noise_grows_with_distance_quantises_and_drops_pixels() {
        let noise = DepthNoise { sigma_at_1m_mm: 2.5, quantisation_mm: 0.0, dropout: 0.0 };
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let sd_at = |d: f32, rng: &mut ChaCha8Rng| {
            let mut v = vec![d; 4000];
            noise.apply(&mut v, rng);
            (v.iter().map(|x| (x - d).powi(2)).sum::<f32>() / v.len() as f32).sqrt()
        };
        let (near, far) = (sd_at(1.0, &mut rng), sd_at(2.0, &mut rng));
        assert!((near - 0.0025).abs() < 0.0002 && (far - 0.005).abs() < 0.0004, "{near} {far}");
        let mut v = vec![1.0f32; 1000];
        DepthNoise::l515().apply(&mut v, &mut rng);
        let dropped = v.iter().filter(|d| **d == 0.0).count();
        assert!((3..=25).contains(&dropped), "{dropped} of 1000 dropped at 1 %");
        for d in v.iter().filter(|d| **d > 0.0) {
            let steps = d / 0.00025;
            assert!((steps - steps.round()).abs() < 0.01, "{d} is not on the 0.25 mm grid");
        }
    }

    #[test]
    fn settings_out_of_range_are_named() {
        let bad = Uncertainty { grasp_rotation_deg: f32::NAN, ..example() };
        assert!(bad.check().unwrap_err().to_string().contains("grasp_rotation_deg"));
        let bad = Uncertainty { part_friction: Some([1.0, 0.5]), ..example() };
        assert!(bad.check().unwrap_err().to_string().contains("part_friction"));
        let bad = Uncertainty { depth: DepthNoise { dropout: 2.0, ..DepthNoise::l515() }, ..example() };
        assert!(bad.check().unwrap_err().to_string().contains("depth.dropout"));
        example().check().unwrap();
    }

    #[test]
    fn a_grasp_offset_moves_the_part_in_the_fingers_plane() {
        let nominal = Pose::from_translation(Vector::new(0.0, 0.0, 0.03));
        let offset = GraspOffset { along_m: 0.01, across_m: 0.005, rotation_rad: 0.1 };
        let held = offset.apply(nominal);
        // Higher in the fingers is up the tool axis (−z), and the turn leaves the closing axis.
        let expected = Vector::new(0.0, 0.01 - 0.03 * 0.1f32.sin(), -0.005 + 0.03 * 0.1f32.cos());
        assert!((held.translation - expected).length() < 1e-6, "{}", held.translation);
        assert!((held.rotation * Vector::X - Vector::X).length() < 1e-6);
        assert_eq!(GraspOffset::default().apply(nominal), nominal);
    }
}
