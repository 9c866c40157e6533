use glam::Vec3;
use parry3d::shape::{Shape, ShapeType};

/// Segments around the axis of cylinders, capsules and balls.
const ROUND_SUBDIVISIONS: u32 = 24;

/// A triangle mesh in its own frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions, metres.
    pub vertices: Vec<Vec3>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Triangulates a parry shape (cuboid, cylinder, capsule, ball, cone, convex polyhedron,
    /// triangle mesh, or a compound of those); `None` for shapes without a surface to draw.
    pub fn from_shape(shape: &dyn Shape) -> Option<Self> {
        let (vertices, triangles) = match shape.shape_type() {
            ShapeType::Cuboid => shape.as_cuboid()?.to_trimesh(),
            ShapeType::Cylinder => shape.as_cylinder()?.to_trimesh(ROUND_SUBDIVISIONS),
            ShapeType::Capsule => shape.as_capsule()?.to_trimesh(ROUND_SUBDIVISIONS, ROUND_SUBDIVISIONS / 2),
            ShapeType::Ball => shape.as_ball()?.to_trimesh(ROUND_SUBDIVISIONS, ROUND_SUBDIVISIONS / 2),
            ShapeType::Cone => shape.as_cone()?.to_trimesh(ROUND_SUBDIVISIONS),
            ShapeType::ConvexPolyhedron => shape.as_convex_polyhedron()?.to_trimesh(),
            ShapeType::TriMesh => {
                let m = shape.as_trimesh()?;
                (m.vertices().to_vec(), m.indices().to_vec())
            }
            ShapeType::Compound => {
                let mut out = Self::default();
                for (pose, part) in shape.as_compound()?.shapes() {
                    if let Some(m) = Self::from_shape(part.as_ref()) {
                        let base = out.vertices.len() as u32;
                        out.vertices.extend(m.vertices.iter().map(|v| pose.transform_point(*v)));
                        out.triangles.extend(m.triangles.iter().map(|t| t.map(|i| i + base)));
                    }
                }
                return Some(out);
            }
            _ => return None,
        };
        Some(Self { vertices, triangles })
    }
}
