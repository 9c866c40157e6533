//! Observation encodings of SPEC §3: angles as `(sin, cos)` pairs, orientations as the 6-D
//! continuous representation (the first two columns of the rotation matrix, Zhou et al.), never
//! Euler angles or raw quaternions.

use glam::{Mat3, Quat, Vec3};

/// `[sin φ, cos φ]` for each angle, in order.
pub fn sin_cos(angles: &[f32]) -> Vec<f32> {
    angles.iter().flat_map(|a| [a.sin(), a.cos()]).collect()
}

/// The first two columns of the rotation matrix: `[r00, r10, r20, r01, r11, r21]`.
pub fn rotation_6d(q: Quat) -> [f32; 6] {
    let m = Mat3::from_quat(q);
    let (x, y) = (m.x_axis, m.y_axis);
    [x.x, x.y, x.z, y.x, y.y, y.z]
}

/// The rotation a 6-D encoding stands for (Gram–Schmidt on its two columns).
pub fn rotation_from_6d(r: [f32; 6]) -> Quat {
    let x = Vec3::new(r[0], r[1], r[2]).normalize();
    let y = Vec3::new(r[3], r[4], r[5]);
    let y = (y - x * x.dot(y)).normalize();
    Quat::from_mat3(&Mat3::from_cols(x, y, x.cross(y)))
}

/// A pose as position followed by its 6-D rotation: 9 numbers.
pub fn pose_9d(position: Vec3, rotation: Quat) -> [f32; 9] {
    let r = rotation_6d(rotation);
    [position.x, position.y, position.z, r[0], r[1], r[2], r[3], r[4], r[5]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn identity_is_the_first_two_unit_axes() {
        assert_eq!(rotation_6d(Quat::IDENTITY), [1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        assert_eq!(sin_cos(&[0.0]), [0.0, 1.0]);
    }

    proptest! {
        #[test]
        fn the_6d_encoding_is_invertible_and_continuous_across_quaternion_signs(
            x in -1.0f32..1.0, y in -1.0f32..1.0, z in -1.0f32..1.0, w in -1.0f32..1.0
        ) {
            let q = Quat::from_xyzw(x, y, z, w);
            prop_assume!(q.length() > 0.1);
            let q = q.normalize();
            prop_assert!(rotation_from_6d(rotation_6d(q)).angle_between(q) < 2e-3);
            // q and −q are one rotation: one encoding (raw quaternions would jump).
            let (a, b) = (rotation_6d(q), rotation_6d(-q));
            prop_assert!(a.iter().zip(b).all(|(u, v)| (u - v).abs() < 1e-6));
        }
    }
}
