//! Poses in JSON as `{"position_m": [x, y, z], "quaternion_xyzw": [x, y, z, w]}`.

use rapier3d::math::Pose;
use serde::Serializer;
use serde::ser::SerializeStruct;

pub(crate) fn serialize<S: Serializer>(pose: &Pose, s: S) -> Result<S::Ok, S::Error> {
    let mut st = s.serialize_struct("Pose", 2)?;
    st.serialize_field("position_m", &pose.translation.to_array())?;
    st.serialize_field("quaternion_xyzw", &pose.rotation.to_array())?;
    st.end()
}
