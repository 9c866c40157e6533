//! The sensor's constants, documented in `assets/sensors/digit.toml`.

use serde::{Deserialize, Serialize};

/// The bundled settings file.
pub const DIGIT_TOML: &str = include_str!("../../../assets/sensors/digit.toml");

/// How the elastomer's Gaussians are computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Smoothing {
    /// Separable convolution with the window truncated as published.
    Exact,
    /// Young–van Vliet recursive (IIR) Gaussian: cost independent of sigma.
    Recursive,
    /// The rounds on the 2 × 2 means with the windows and sigmas halved; bilinear back up once.
    HalfResolution,
}

/// One LED.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Light {
    /// Direction towards the light in the sensor frame (x right, y down the image, z towards the
    /// camera); normalised when used.
    pub direction: [f32; 3],
    /// RGB, 0–255.
    pub color: [f32; 3],
    /// Diffuse factor.
    pub kd: f32,
    /// Specular factor.
    pub ks: f32,
}

/// Settings of the simulated DIGIT; see `assets/sensors/digit.toml` for what each means.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DigitConfig {
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Pixel size on the gel at 640 × 480, m.
    pub pixel_m_at_640: f32,
    /// Camera to the gel's outer surface, m.
    pub min_depth_m: f32,
    /// Gel thickness, m.
    pub elastomer_thickness_m: f32,
    /// Rounds of each Gaussian.
    pub iterations: usize,
    /// Narrow Gaussian window, pixels at 640 × 480.
    pub narrow_kernel_px: usize,
    /// Narrow Gaussian sigma, pixels at 640 × 480.
    pub narrow_sigma_px: f32,
    /// Wide Gaussian window, pixels at 640 × 480.
    pub wide_kernel_px: usize,
    /// Wide Gaussian sigma, pixels at 640 × 480.
    pub wide_sigma_px: f32,
    /// How the Gaussians are computed.
    pub smoothing: Smoothing,
    /// The gel's surface texture, m (Gaussian, the same every frame).
    pub texture_sigma_m: f32,
    /// The camera's noise per pixel and channel, grey levels (Gaussian, seeded per frame).
    pub camera_noise_levels: f32,
    /// Ambient factor on the background.
    pub ka: f32,
    /// Phong exponent.
    pub shininess: f32,
    /// The LEDs.
    pub lights: Vec<Light>,
}

impl Default for DigitConfig {
    fn default() -> Self {
        toml::from_str(DIGIT_TOML).expect("the bundled DIGIT settings parse")
    }
}

impl DigitConfig {
    /// The defaults at another resolution (the gel keeps its size: pixels and kernels scale).
    pub fn with_size(width: usize, height: usize) -> Self {
        Self { width, height, ..Self::default() }
    }

    /// DIGIT's QVGA, 320 × 240.
    pub fn qvga() -> Self {
        Self::with_size(320, 240)
    }

    /// Reads settings from TOML text; `origin` names the file in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, crate::TactileError> {
        // Fields left out take the defaults: the file's tables go over the bundled ones.
        let mut table: toml::Table = toml::from_str(DIGIT_TOML).expect("the bundled DIGIT settings parse");
        let overrides: toml::Table =
            toml::from_str(text).map_err(|e| crate::TactileError::Config(format!("{origin}: {e}")))?;
        table.extend(overrides);
        let config: Self = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| crate::TactileError::Config(format!("{origin}: {e}")))?;
        config.validate(origin)?;
        Ok(config)
    }

    /// Checks the numbers.
    pub fn validate(&self, origin: &str) -> Result<(), crate::TactileError> {
        let bad = |field: &str, problem: String| crate::TactileError::Config(format!("{origin}: {field}: {problem}"));
        if self.width < 8 || self.height < 8 || self.width > 8192 || self.height > 8192 {
            return Err(bad("width/height", format!("{}×{}: expected 8 to 8192 pixels", self.width, self.height)));
        }
        for (field, v) in [
            ("pixel_m_at_640", self.pixel_m_at_640),
            ("min_depth_m", self.min_depth_m),
            ("elastomer_thickness_m", self.elastomer_thickness_m),
            ("narrow_sigma_px", self.narrow_sigma_px),
            ("wide_sigma_px", self.wide_sigma_px),
            ("shininess", self.shininess),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(field, format!("{v}: expected a positive number")));
            }
        }
        if self.smoothing == Smoothing::HalfResolution && (self.width % 2 == 1 || self.height % 2 == 1) {
            return Err(bad(
                "smoothing",
                format!("half-resolution at {}×{}: expected an even width and height", self.width, self.height),
            ));
        }
        if !(0.0..=40.0).contains(&self.camera_noise_levels) {
            return Err(bad("camera_noise_levels", format!("{}: expected 0 to 40", self.camera_noise_levels)));
        }
        for (field, v) in [("texture_sigma_m", self.texture_sigma_m), ("ka", self.ka)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(field, format!("{v}: expected a non-negative number")));
            }
        }
        if self.narrow_kernel_px < 1 || self.wide_kernel_px < 1 {
            return Err(bad("*_kernel_px", "expected windows of at least one pixel".into()));
        }
        for (i, l) in self.lights.iter().enumerate() {
            let n = l.direction.iter().map(|v| v * v).sum::<f32>().sqrt();
            if !(n.is_finite() && n > 1e-6) || l.color.iter().chain([&l.kd, &l.ks]).any(|v| !v.is_finite()) {
                return Err(bad(
                    &format!("lights[{i}]"),
                    format!("{l:?}: expected a non-zero direction and finite numbers"),
                ));
            }
        }
        Ok(())
    }

    /// Pixel size at this resolution, m.
    pub fn pixel_m(&self) -> f32 {
        self.pixel_m_at_640 * 640.0 / self.width as f32
    }

    /// Factor from 640-wide pixel units to this resolution's.
    pub fn scale(&self) -> f32 {
        self.width as f32 / 640.0
    }

    /// The deepest camera distance still touching the gel, m.
    pub fn max_depth_m(&self) -> f32 {
        self.min_depth_m + self.elastomer_thickness_m
    }
}
