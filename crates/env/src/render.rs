//! Pictures of a task for `Env::render`: a fixed camera per task, the target as a ghost.

use mason_gym::{EnvError, Frame};
use mason_sim::World;
use mason_sim::draw::{Drawn, View, draw_world};
use rapier3d::math::Vector;

/// The world from a camera framing `points`, with `ghosts` drawn translucent.
pub(crate) fn frame(
    world: &World,
    ghosts: Vec<Drawn>,
    points: &[Vector],
    width: u32,
    height: u32,
) -> Result<Option<Frame>, EnvError> {
    let view = View::framing(points, width, height);
    let image = draw_world(world, ghosts, &view).map_err(|e| EnvError::InvalidTask(format!("render: {e}")))?;
    Ok(Some(Frame { width, height, rgb: image.into_raw() }))
}
