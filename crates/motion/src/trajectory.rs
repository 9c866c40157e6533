//! Time parameterisation of a joint-space path under joint velocity and acceleration limits.
//!
//! Each segment between waypoints is a synchronised trapezoidal profile that starts and ends at
//! rest: every joint follows the same normalised progress s(t) ∈ [0, 1], whose speed and
//! acceleration are set by the joint that needs them most. Stopping at waypoints costs a little
//! time but keeps the motion on the planned, collision-checked segments exactly.

use serde::Serialize;

/// One segment's profile.
#[derive(Clone, Debug, PartialEq, Serialize)]
struct Segment {
    from: Vec<f32>,
    to: Vec<f32>,
    start_s: f64,
    accel_s: f64,
    duration_s: f64,
    peak_rate: f64,
    rate_accel: f64,
}

impl Segment {
    /// Progress and its rate at `t` seconds into the segment.
    fn progress(&self, t: f64) -> (f64, f64) {
        if self.duration_s <= 0.0 {
            return (1.0, 0.0);
        }
        let t = t.clamp(0.0, self.duration_s);
        let (a, ta, d) = (self.rate_accel, self.accel_s, self.duration_s);
        if t < ta {
            (0.5 * a * t * t, a * t)
        } else if t <= d - ta {
            (0.5 * a * ta * ta + self.peak_rate * (t - ta), self.peak_rate)
        } else {
            let r = d - t;
            (1.0 - 0.5 * a * r * r, a * r)
        }
    }
}

/// A timed joint trajectory.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Trajectory {
    segments: Vec<Segment>,
}

impl Trajectory {
    /// Times `waypoints` under per-joint `velocity` (rad/s) and `acceleration` (rad/s²) limits.
    pub fn new(waypoints: &[Vec<f32>], velocity: &[f32], acceleration: &[f32]) -> Self {
        let mut segments = Vec::with_capacity(waypoints.len().saturating_sub(1));
        let mut start_s = 0.0;
        for pair in waypoints.windows(2) {
            let (from, to) = (&pair[0], &pair[1]);
            // The largest rate and acceleration of progress that every joint can follow.
            let (mut rate, mut accel) = (f64::INFINITY, f64::INFINITY);
            for ((a, b), (v, acc)) in from.iter().zip(to).zip(velocity.iter().zip(acceleration)) {
                let delta = f64::from((b - a).abs());
                if delta > 1e-9 {
                    rate = rate.min(f64::from(*v) / delta);
                    accel = accel.min(f64::from(*acc) / delta);
                }
            }
            let (accel_s, duration_s, peak_rate) = if !rate.is_finite() {
                (0.0, 0.0, 0.0)
            } else if rate * rate / accel >= 1.0 {
                // Triangular: never reaches the velocity limit.
                let ta = (1.0 / accel).sqrt();
                (ta, 2.0 * ta, accel * ta)
            } else {
                let ta = rate / accel;
                (ta, ta + 1.0 / rate, rate)
            };
            segments.push(Segment {
                from: from.clone(),
                to: to.clone(),
                start_s,
                accel_s,
                duration_s,
                peak_rate,
                rate_accel: if accel.is_finite() { accel } else { 0.0 },
            });
            start_s += duration_s;
        }
        Self { segments }
    }

    /// Total duration, s.
    pub fn duration_s(&self) -> f64 {
        self.segments.last().map_or(0.0, |s| s.start_s + s.duration_s)
    }

    /// Joint angles and velocities at time `t` (clamped to the trajectory).
    pub fn sample(&self, t: f64) -> (Vec<f32>, Vec<f32>) {
        let Some(last) = self.segments.last() else {
            return (vec![], vec![]);
        };
        let segment = self.segments.iter().find(|s| t < s.start_s + s.duration_s).unwrap_or(last);
        let (s, rate) = segment.progress(t - segment.start_s);
        let q = segment.from.iter().zip(&segment.to).map(|(a, b)| a + (b - a) * s as f32).collect();
        let qd = segment.from.iter().zip(&segment.to).map(|(a, b)| (b - a) * rate as f32).collect();
        (q, qd)
    }
}
