//! A simulated DIGIT tactile sensor (design §4), pure: no physics. A depth map of what the camera
//! inside the fingertip sees goes in; the gel's pressed depth and the RGB image come out.
//!
//! The optical model is Gomes et al.'s (GelSight simulation for Sim2Real learning), as the seed
//! used it for DIGIT: pressed depth → elastomer surface (a difference of iterated Gaussians) →
//! the gel's texture → normals → Phong shading of three coloured LEDs over the background, with an
//! internal shadow where pressed → 3 × 3 blur → the camera's noise. Constants:
//! `assets/sensors/digit.toml`. The gel at rest is rendered once; a frame recomputes only the
//! contact's region.
//!
//! ```
//! use mason_tactile::{Contact, DigitConfig, Renderer, contacts};
//! let config = DigitConfig::qvga();
//! let depth = contacts::depth_map(&config, Contact::Sphere { radius_m: 0.005 }, [0.0, 0.0], 0.001);
//! let frame = Renderer::new(config).unwrap().render(&depth, 7).unwrap();
//! assert!(frame.contact_pixels() > 0);
//! ```
//!
//! - [`Renderer`], [`Frame`]: depth map in, pressed depth and RGB out; [`DigitConfig`]: the sensor.
//! - [`contacts`]: depth maps of reference contacts (sphere, edge, face).
//! - [`filter`]: the Gaussians and blurs, with run-time SIMD dispatch.

mod background;
mod config;
pub mod contacts;
pub mod filter;
mod render;

pub use background::procedural as procedural_background;
pub use config::{DIGIT_TOML, DigitConfig, Light, Smoothing};
pub use contacts::Contact;
pub use render::{Frame, Led, NOISE_MARGIN, Rect, Renderer, Tables, blur_weights, camera_noise_offset, pressed_depth};

/// Errors of the tactile sensor.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TactileError {
    /// Bad settings.
    #[error("{0}")]
    Config(String),
    /// A depth map of the wrong size or with NaN.
    #[error("{0}")]
    Input(String),
}
