use mason_model::{RobotDescription, RobotRoles};
use mason_sim::{SimConfig, World};
use rapier3d::math::Pose;

/// A two-joint arm with a one-finger "gripper", as a user might bring.
const SMALL_ARM: &str = r#"<?xml version="1.0"?>
<robot name="small_arm">
  <link name="base"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="2"/></joint>
  <link name="l1"><inertial><origin xyz="0 0 0.2"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.03" length="0.4"/></geometry></collision></link>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.4"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="2"/></joint>
  <link name="l2"><inertial><origin xyz="0 0 0.15"/><mass value="0.5"/><inertia ixx="0.005" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.005"/></inertial>
    <collision><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.02" length="0.3"/></geometry></collision></link>
  <joint name="finger" type="revolute"><parent link="l2"/><child link="f"/><origin xyz="0 0 0.3"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1" effort="5" velocity="1"/></joint>
  <link name="f"><inertial><mass value="0.05"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <collision><geometry><box size="0.01 0.02 0.04"/></geometry></collision></link>
  <joint name="tip_joint" type="fixed"><parent link="f"/><child link="tip"/><origin xyz="0 0 0.02"/></joint>
  <link name="tip"/>
</robot>"#;

fn roles() -> RobotRoles {
    RobotRoles {
        urdf_path: None,
        arm_joints: vec!["j1".into(), "j2".into()],
        gripper_joint: "finger".into(),
        tcp_frame: "tip".into(),
        fingertip_frames: ["tip".into(), "tip".into()],
    }
}

#[test]
fn any_urdf_with_named_roles_loads_and_moves() {
    let robot = RobotDescription::from_urdf_str(SMALL_ARM, std::path::Path::new("."), "small_arm.urdf").unwrap();
    let mut world = World::with_robot(SimConfig::default(), &robot, &roles(), Pose::IDENTITY).unwrap();
    assert_eq!(world.arm_joint_names(), ["j1", "j2"]);
    let tip = world.tcp_state().unwrap().pose.translation;
    assert!((tip.z - 0.82).abs() < 1e-4, "tip at {tip}");
    for _ in 0..10 {
        world.step_control(&[1.0, 0.5], 1.0).unwrap();
    }
    let q = world.joint_state().unwrap().arm_rad;
    assert!((q[0] - 0.5).abs() < 0.02 && (q[1] - 0.25).abs() < 0.02, "{q:?}");
}

#[test]
fn a_role_naming_a_missing_joint_is_a_clear_error() {
    let robot = RobotDescription::from_urdf_str(SMALL_ARM, std::path::Path::new("."), "small_arm.urdf").unwrap();
    let roles = RobotRoles { arm_joints: vec!["j1".into(), "elbow".into()], ..roles() };
    let err = World::with_robot(SimConfig::default(), &robot, &roles, Pose::IDENTITY).err().unwrap();
    assert!(err.to_string().contains("small_arm") && err.to_string().contains("`elbow`"), "{err}");
}

#[test]
fn malformed_urdf_is_a_parse_error_naming_the_file() {
    let err =
        RobotDescription::from_urdf_str("<robot name='x'><link", std::path::Path::new("."), "broken.urdf").unwrap_err();
    assert!(err.to_string().contains("broken.urdf") && err.to_string().contains("URDF"), "{err}");
}

/// A closed tetrahedron as ASCII STL, 0.1 m edges along the axes.
const TETRAHEDRON_STL: &str = "solid t
facet normal 0 0 -1
outer loop
vertex 0 0 0
vertex 0 0.1 0
vertex 0.1 0 0
endloop
endfacet
facet normal 0 -1 0
outer loop
vertex 0 0 0
vertex 0.1 0 0
vertex 0 0 0.1
endloop
endfacet
facet normal -1 0 0
outer loop
vertex 0 0 0
vertex 0 0 0.1
vertex 0 0.1 0
endloop
endfacet
facet normal 0.577 0.577 0.577
outer loop
vertex 0.1 0 0
vertex 0 0.1 0
vertex 0 0 0.1
endloop
endfacet
endsolid t
";

#[test]
fn vendor_layout_with_package_mesh_uris_loads_meshes() {
    let dir = tempfile::tempdir().unwrap();
    let package = dir.path().join("small_arm_description");
    std::fs::create_dir_all(package.join("urdf")).unwrap();
    std::fs::create_dir_all(package.join("meshes")).unwrap();
    std::fs::write(package.join("meshes/tip.stl"), TETRAHEDRON_STL).unwrap();
    let urdf = SMALL_ARM.replace(
        r#"<collision><geometry><box size="0.01 0.02 0.04"/></geometry></collision>"#,
        r#"<collision><geometry><mesh filename="package://small_arm_description/meshes/tip.stl"/></geometry></collision>"#,
    );
    assert_ne!(urdf, SMALL_ARM, "the finger's collision box was replaced by a mesh");
    let path = package.join("urdf/small_arm.urdf");
    std::fs::write(&path, urdf).unwrap();
    let robot = RobotDescription::from_path(&path).unwrap();
    let world = World::with_robot(SimConfig::default(), &robot, &roles(), Pose::IDENTITY).unwrap();
    let meshes = world.shapes().iter().filter(|(_, s, _)| s.as_trimesh().is_some()).count();
    assert_eq!(meshes, 1, "the STL mesh became a collider");
}

#[test]
fn missing_mesh_package_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("robot.urdf");
    std::fs::write(
        &path,
        SMALL_ARM.replace("<box size=\"0.1 0.1 0.1\"/>", "<mesh filename=\"package://nowhere/base.stl\"/>"),
    )
    .unwrap();
    let err = RobotDescription::from_path(&path).unwrap_err();
    assert!(err.to_string().contains("`nowhere`"), "{err}");
}
