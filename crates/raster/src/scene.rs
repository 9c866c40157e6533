use glam::Vec3;
use glamx::Pose3;
use image::RgbImage;

use crate::raster::rasterize_triangle;
use crate::{Camera, DepthImage, Mesh};

/// A mesh placed in the world with a colour.
#[derive(Clone, Copy, Debug)]
pub struct Instance<'a> {
    /// The mesh, in its own frame.
    pub mesh: &'a Mesh,
    /// Where it is.
    pub world_from_mesh: Pose3,
    /// Base colour.
    pub color: [u8; 3],
    /// Opacity in (0, 1]; below 1 the instance is drawn as a ghost over the opaque scene and
    /// left out of depth maps.
    pub alpha: f32,
    /// Draw a checkerboard of this cell size (metres, world x/y) on the surface, e.g. the ground.
    pub checker_m: Option<f32>,
}

impl<'a> Instance<'a> {
    /// An opaque instance.
    pub fn opaque(mesh: &'a Mesh, world_from_mesh: Pose3, color: [u8; 3]) -> Self {
        Self { mesh, world_from_mesh, color, alpha: 1.0, checker_m: None }
    }
}

/// A list of instances lit by one directional light.
#[derive(Clone, Debug)]
pub struct Scene<'a> {
    /// What to draw.
    pub instances: Vec<Instance<'a>>,
    /// Direction towards the light, world frame.
    pub light_towards: Vec3,
    /// Share of the colour lit regardless of orientation, in [0, 1].
    pub ambient: f32,
    /// Background colours at the top and the bottom of the image.
    pub background: [[u8; 3]; 2],
}

impl Default for Scene<'_> {
    fn default() -> Self {
        Self {
            instances: Vec::new(),
            light_towards: Vec3::new(0.4, -0.3, 1.0).normalize(),
            ambient: 0.35,
            background: [[200, 214, 230], [246, 248, 250]],
        }
    }
}

/// A triangle in the camera frame with its world-space unit normal.
fn camera_triangles<'m>(camera: &Camera, inst: &'m Instance<'_>) -> impl Iterator<Item = ([Vec3; 3], Vec3)> + 'm {
    let camera_from_mesh = camera.world_from_camera.inverse() * inst.world_from_mesh;
    let world_from_mesh = inst.world_from_mesh;
    inst.mesh.triangles.iter().map(move |t| {
        let v = t.map(|i| inst.mesh.vertices[i as usize]);
        let normal = world_from_mesh.transform_vector((v[1] - v[0]).cross(v[2] - v[0])).normalize_or_zero();
        (v.map(|p| camera_from_mesh.transform_point(p)), normal)
    })
}

impl<'a> Scene<'a> {
    /// Adds an instance.
    pub fn push(&mut self, instance: Instance<'a>) {
        self.instances.push(instance);
    }

    /// Depth of the nearest opaque surface per pixel.
    pub fn depth(&self, camera: &Camera) -> DepthImage {
        let mut image = DepthImage::empty(camera.width, camera.height);
        for inst in self.instances.iter().filter(|i| i.alpha >= 1.0) {
            for (tri, _) in camera_triangles(camera, inst) {
                rasterize_triangle(camera, tri, |i, z| {
                    if z < image.depth_m[i] {
                        image.depth_m[i] = z;
                    }
                });
            }
        }
        image
    }

    fn shade(&self, inst: &Instance<'_>, normal: Vec3, camera: &Camera, pixel: usize, depth: f32) -> Vec3 {
        // Two-sided lighting: meshes from collision shapes are not always consistently wound.
        let lambert = normal.dot(self.light_towards).abs();
        let mut c = Vec3::from(inst.color.map(f32::from)) * (self.ambient + (1.0 - self.ambient) * lambert);
        // Past some 40 cells the checkerboard would alias into moiré: leave it plain there.
        if let Some(cell) = inst.checker_m.filter(|cell| depth < 40.0 * cell) {
            let (u, v) = ((pixel as u32 % camera.width) as f32 + 0.5, (pixel as u32 / camera.width) as f32 + 0.5);
            let p = camera.world_from_camera.transform_point(camera.unproject(u, v, depth));
            if ((p.x / cell).floor() + (p.y / cell).floor()) as i64 % 2 == 0 {
                c *= 0.88;
            }
        }
        c
    }

    /// A flat-shaded image: opaque instances with a z-buffer, then ghosts blended over them.
    pub fn render(&self, camera: &Camera) -> RgbImage {
        let (w, h) = (camera.width as usize, camera.height as usize);
        let [top, bottom] = self.background.map(|c| Vec3::from(c.map(f32::from)));
        let mut color: Vec<Vec3> = (0..w * h).map(|i| top.lerp(bottom, (i / w) as f32 / h.max(1) as f32)).collect();
        let mut depth = vec![f32::INFINITY; w * h];
        for inst in self.instances.iter().filter(|i| i.alpha >= 1.0) {
            for (tri, normal) in camera_triangles(camera, inst) {
                rasterize_triangle(camera, tri, |i, z| {
                    if z < depth[i] {
                        depth[i] = z;
                        color[i] = self.shade(inst, normal, camera, i, z);
                    }
                });
            }
        }
        for inst in self.instances.iter().filter(|i| i.alpha < 1.0) {
            // The ghost's own nearest surface, so its back faces do not blend twice.
            let mut ghost: Vec<Option<(f32, Vec3)>> = vec![None; w * h];
            for (tri, normal) in camera_triangles(camera, inst) {
                rasterize_triangle(camera, tri, |i, z| {
                    if z < depth[i] && ghost[i].is_none_or(|(d, _)| z < d) {
                        ghost[i] = Some((z, self.shade(inst, normal, camera, i, z)));
                    }
                });
            }
            for (c, g) in color.iter_mut().zip(ghost) {
                if let Some((_, g)) = g {
                    *c = c.lerp(g, inst.alpha.clamp(0.0, 1.0));
                }
            }
        }
        let mut image = RgbImage::new(camera.width, camera.height);
        for (pixel, c) in image.pixels_mut().zip(color) {
            pixel.0 = c.to_array().map(|v| v.round().clamp(0.0, 255.0) as u8);
        }
        image
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearer_box_hides_farther_box() {
        let cube = Mesh::from_shape(&parry3d::shape::Cuboid::new(Vec3::splat(0.5))).unwrap();
        let camera = Camera::look_at(Vec3::new(5.0, 0.0, 0.0), Vec3::ZERO, Vec3::Z, 40.0, 80, 60);
        let mut scene = Scene::default();
        scene.push(Instance::opaque(&cube, Pose3::from_translation(Vec3::new(-2.0, 0.0, 0.0)), [0, 0, 255]));
        scene.push(Instance::opaque(&cube, Pose3::IDENTITY, [255, 0, 0]));
        let image = scene.render(&camera);
        let centre = image.get_pixel(40, 30).0;
        assert!(centre[0] > 50 && centre[2] == 0, "centre pixel {centre:?} should be the red box");
        assert!((scene.depth(&camera).at(40, 30) - 4.5).abs() < 1e-3);
    }

    #[test]
    fn ghost_tints_without_hiding() {
        let cube = Mesh::from_shape(&parry3d::shape::Cuboid::new(Vec3::splat(0.5))).unwrap();
        let camera = Camera::look_at(Vec3::new(5.0, 0.0, 0.0), Vec3::ZERO, Vec3::Z, 40.0, 80, 60);
        let mut scene = Scene::default();
        scene.push(Instance::opaque(&cube, Pose3::from_translation(Vec3::new(-1.0, 0.0, 0.0)), [255, 0, 0]));
        scene.push(Instance { alpha: 0.4, ..Instance::opaque(&cube, Pose3::IDENTITY, [0, 255, 0]) });
        let px = scene.render(&camera).get_pixel(40, 30).0;
        assert!(px[0] > 40 && px[1] > 40, "{px:?} should mix red and green");
        assert!((scene.depth(&camera).at(40, 30) - 5.5).abs() < 1e-3, "ghosts stay out of depth");
    }
}
