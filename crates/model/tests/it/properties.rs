use glam::{EulerRot, Quat, Vec3};
use mason_model::compas::Frame;
use mason_model::{Plan, PlanStep, Quaternion};
use proptest::prelude::*;

proptest! {
    #[test]
    fn frame_orientation_inverts_from_pose(yaw in -3.1f32..3.1, pitch in -1.5f32..1.5, roll in -3.1f32..3.1) {
        let q = Quat::from_euler(EulerRot::ZYX, yaw, pitch, roll);
        let back = Frame::from_pose(Vec3::ZERO, q).orientation();
        prop_assert!(back.angle_between(q) < 2e-3);
    }

    #[test]
    fn plans_round_trip_through_json_and_toml(
        steps in prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0, 0.0f64..1.0, -3.0f32..3.0), 0..8)
    ) {
        let plan = Plan {
            name: "p".into(),
            steps: steps.iter().map(|&(x, y, z, yaw)| PlanStep {
                part: "box".into(),
                position_m: [x, y, z],
                orientation: Quat::from_rotation_z(yaw).into(),
            }).collect(),
        };
        prop_assert_eq!(&Plan::from_json_str(&plan.to_json(), "j").unwrap(), &plan);
        prop_assert_eq!(&Plan::from_toml_str(&plan.to_toml(), "t").unwrap(), &plan);
    }

    #[test]
    fn quaternion_norm_check_accepts_exactly_the_unit_band(scale in 0.5f64..1.5) {
        let q = Quaternion { w: scale, x: 0.0, y: 0.0, z: 0.0 };
        let plan = Plan { name: String::new(), steps: vec![PlanStep { part: "box".into(), position_m: [0.8, 0.0, 0.05], orientation: q }] };
        let accepted = Plan::from_json_str(&plan.to_json(), "q").is_ok();
        prop_assert_eq!(accepted, (scale - 1.0).abs() <= mason_model::UNIT_QUATERNION_TOLERANCE);
    }
}
