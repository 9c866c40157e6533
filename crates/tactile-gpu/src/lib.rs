//! The simulated DIGIT's renderer (`mason-tactile`) as wgpu compute shaders (`digit.wgsl`): the
//! same stages, in the same arithmetic order, over the whole image, so a frame matches the CPU
//! path's to within one grey level (the test suite checks it on Mesa's lavapipe).
//!
//! The GPU computes the exact Gaussians only: they are the published model, and on a GPU their
//! cost is small. A frame uploads the pressed depth, runs the kernels in one submission and reads
//! the RGB bytes back.
//!
//! ```no_run
//! use mason_tactile::{Contact, DigitConfig, contacts};
//! use mason_tactile_gpu::GpuRenderer;
//! let config = DigitConfig::default();
//! let depth = contacts::depth_map(&config, Contact::Edge, [0.0, 0.0], 0.001);
//! let mut gpu = GpuRenderer::new(config).unwrap();
//! let frame = gpu.render(&depth, 7).unwrap();
//! assert!(frame.contact_pixels() > 0);
//! ```
//!
//! `mason-bench` times it (`mason bench tactile`).

use mason_tactile::{
    DigitConfig, Frame, NOISE_MARGIN, Renderer, Smoothing, TactileError, blur_weights, camera_noise_offset,
    pressed_depth,
};
use wgpu::util::DeviceExt;

/// Errors of the GPU path.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GpuError {
    /// No adapter could be opened.
    #[error("no GPU adapter: {0} (without a GPU, Mesa's software Vulkan serves: apt-get install mesa-vulkan-drivers)")]
    NoAdapter(String),
    /// The device failed.
    #[error("GPU device: {0}")]
    Device(String),
    /// Settings the GPU path does not take.
    #[error("{0}")]
    Unsupported(String),
    /// Bad settings or input, as the CPU path reports them.
    #[error(transparent)]
    Tactile(#[from] TactileError),
}

/// The kernels of `digit.wgsl`, in the order a frame runs them.
struct Pipelines {
    start: wgpu::ComputePipeline,
    clear_peaks: wgpu::ComputePipeline,
    rows: wgpu::ComputePipeline,
    columns: wgpu::ComputePipeline,
    renormalise: wgpu::ComputePipeline,
    height: wgpu::ComputePipeline,
    shade: wgpu::ComputePipeline,
    pack: wgpu::ComputePipeline,
}

/// Renders DIGIT frames on a GPU.
pub struct GpuRenderer {
    config: DigitConfig,
    adapter: wgpu::AdapterInfo,
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipelines: Pipelines,
    bind_group: wgpu::BindGroup,
    params: wgpu::Buffer,
    pressed: wgpu::Buffer,
    out: wgpu::Buffer,
    readback: wgpu::Buffer,
    /// `Params` of `digit.wgsl` but the per-frame fields.
    base_params: [u32; 16],
    words: usize,
}

/// Threads per workgroup, as the shader's `GROUP`.
const GROUP: u32 = 256;

impl GpuRenderer {
    /// A renderer with the procedural background on the first adapter wgpu finds (a discrete
    /// GPU preferred).
    pub fn new(config: DigitConfig) -> Result<Self, GpuError> {
        Self::from_cpu(&Renderer::new(config)?)
    }

    /// A renderer of the same sensor as `cpu` (its background, texture and noise).
    pub fn from_cpu(cpu: &Renderer) -> Result<Self, GpuError> {
        let config = cpu.config().clone();
        if config.smoothing != Smoothing::Exact {
            return Err(GpuError::Unsupported(format!(
                "the GPU path computes the exact Gaussians: smoothing {:?} is for the CPU",
                config.smoothing
            )));
        }
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let options = wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            ..Default::default()
        };
        let adapter =
            pollster::block_on(instance.request_adapter(&options)).map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let limits = adapter.limits();
        let (w, h) = (config.width, config.height);
        let pixels = w * h;
        let largest = (4 * pixels * 4).max(4 * 3 * (w + NOISE_MARGIN) * (h + NOISE_MARGIN)) as u64;
        if largest > limits.max_storage_buffer_binding_size {
            return Err(GpuError::Unsupported(format!(
                "{w}×{h} needs {largest}-byte buffers: this adapter binds at most {}",
                limits.max_storage_buffer_binding_size
            )));
        }
        let descriptor =
            wgpu::DeviceDescriptor { label: Some("mason-tactile-gpu"), required_limits: limits, ..Default::default() };
        let (device, queue) =
            pollster::block_on(adapter.request_device(&descriptor)).map_err(|e| GpuError::Device(e.to_string()))?;
        let tables = cpu.tables();

        let storage = |label: &str, contents: &[u8]| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage: wgpu::BufferUsages::STORAGE,
            })
        };
        let empty = |label: &str, size: usize, usage: wgpu::BufferUsages| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size as u64,
                usage,
                mapped_at_creation: false,
            })
        };
        let mut consts: Vec<f32> = tables.narrow.iter().chain(&tables.wide).copied().collect();
        for led in &tables.leds {
            consts.extend(led.direction);
            consts.push(led.kd);
            consts.extend(led.color);
            consts.push(led.ks);
        }
        let rest: Vec<f32> =
            tables.texture_px.iter().zip(&tables.ambient).flat_map(|(t, a)| [*t, a[0], a[1], a[2]]).collect();
        let noise: Vec<i32> = tables.camera_noise.iter().map(|n| i32::from(*n)).collect();
        let words = (3 * pixels).div_ceil(4);
        let rw = wgpu::BufferUsages::STORAGE;
        let params = empty("params", 64, wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST);
        let pressed = empty("pressed", pixels * 4, wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST);
        let consts = storage("consts", bytemuck::cast_slice(&consts));
        let gel = empty("gel", 4 * pixels * 4, rw);
        let peaks = empty("peaks", 8, rw);
        let rest = storage("rest", bytemuck::cast_slice(&rest));
        let surf = empty("surface", 4 * pixels * 4, rw);
        let noise = storage("noise", bytemuck::cast_slice(&noise));
        let out = empty("out", words * 4, wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC);
        let readback = empty("readback", words * 4, wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST);

        // One layout for every kernel: each uses some of the bindings.
        let buffer = |binding: u32, ty: wgpu::BufferBindingType| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer { ty, has_dynamic_offset: false, min_binding_size: None },
            count: None,
        };
        let read = wgpu::BufferBindingType::Storage { read_only: true };
        let write = wgpu::BufferBindingType::Storage { read_only: false };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("digit"),
            entries: &[
                buffer(0, wgpu::BufferBindingType::Uniform),
                buffer(1, read),
                buffer(2, read),
                buffer(3, write),
                buffer(4, write),
                buffer(5, read),
                buffer(6, write),
                buffer(7, read),
                buffer(8, write),
            ],
        });
        let buffers = [&params, &pressed, &consts, &gel, &peaks, &rest, &surf, &noise, &out];
        let entries: Vec<_> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry { binding: i as u32, resource: b.as_entire_binding() })
            .collect();
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("digit"),
            layout: &layout,
            entries: &entries,
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("digit"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("digit.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("digit.wgsl").into()),
        });
        let pipeline = |entry: &str| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let pipelines = Pipelines {
            start: pipeline("start"),
            clear_peaks: pipeline("clear_peaks"),
            rows: pipeline("rows"),
            columns: pipeline("columns"),
            renormalise: pipeline("renormalise"),
            height: pipeline("height"),
            shade: pipeline("shade"),
            pack: pipeline("pack"),
        };
        let k = blur_weights();
        let base_params = [
            w as u32,
            h as u32,
            tables.narrow.len() as u32,
            tables.wide.len() as u32,
            0, // noise offset x, per frame
            0, // noise offset y, per frame
            (3 * (w + NOISE_MARGIN)) as u32,
            tables.leds.len() as u32,
            0, // peak, per frame
            (1.0 / config.pixel_m()).to_bits(),
            (1.0 / config.elastomer_thickness_m).to_bits(),
            config.shininess.to_bits(),
            k[0].to_bits(),
            k[1].to_bits(),
            k[2].to_bits(),
            pixels as u32,
        ];
        Ok(Self {
            config,
            adapter: adapter.get_info(),
            device,
            queue,
            pipelines,
            bind_group,
            params,
            pressed,
            out,
            readback,
            base_params,
            words,
        })
    }

    /// The settings.
    pub fn config(&self) -> &DigitConfig {
        &self.config
    }

    /// The adapter in use: its name, driver and kind (a real GPU, or a CPU such as lavapipe).
    pub fn adapter(&self) -> &wgpu::AdapterInfo {
        &self.adapter
    }

    /// Whether the adapter is a CPU running Vulkan in software (lavapipe): right, but slow.
    pub fn is_software(&self) -> bool {
        self.adapter.device_type == wgpu::DeviceType::Cpu
    }

    /// As [`Renderer::render`].
    pub fn render(&mut self, depth_m: &[f32], seed: u64) -> Result<Frame, GpuError> {
        let mut frame = Frame::default();
        self.render_into(depth_m, seed, &mut frame)?;
        Ok(frame)
    }

    /// As [`Renderer::render_into`]: the same frame, to within one grey level.
    pub fn render_into(&mut self, depth_m: &[f32], seed: u64, frame: &mut Frame) -> Result<(), GpuError> {
        let (w, h) = (self.config.width, self.config.height);
        pressed_depth(&self.config, depth_m, &mut frame.pressed_m)?;
        (frame.width, frame.height) = (w, h);
        let peak = mason_tactile::filter::peak(&frame.pressed_m);
        let (ox, oy) = camera_noise_offset(seed);
        let mut params = self.base_params;
        (params[4], params[5], params[8]) = (ox as u32, oy as u32, peak.to_bits());
        self.queue.write_buffer(&self.params, 0, bytemuck::cast_slice(&params));
        self.queue.write_buffer(&self.pressed, 0, bytemuck::cast_slice(&frame.pressed_m));

        let mut encoder = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("digit") });
        {
            let mut pass = encoder
                .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("digit"), timestamp_writes: None });
            pass.set_bind_group(0, &self.bind_group, &[]);
            let pixels = w * h;
            let p = &self.pipelines;
            let mut run = |pipeline: &wgpu::ComputePipeline, n: usize| {
                pass.set_pipeline(pipeline);
                let (x, y) = grid(n);
                pass.dispatch_workgroups(x, y, 1);
            };
            // Dispatches in one pass run in order, each seeing the writes before it.
            run(&p.start, pixels);
            for _ in 0..self.config.iterations {
                run(&p.clear_peaks, 1);
                run(&p.rows, pixels);
                run(&p.columns, pixels);
                run(&p.renormalise, pixels);
            }
            run(&p.height, pixels);
            run(&p.shade, pixels);
            run(&p.pack, self.words);
        }
        encoder.copy_buffer_to_buffer(&self.out, 0, &self.readback, 0, (self.words * 4) as u64);
        self.queue.submit([encoder.finish()]);

        let (sender, receiver) = std::sync::mpsc::channel();
        self.readback.map_async(wgpu::MapMode::Read, .., move |result| {
            let _ = sender.send(result);
        });
        self.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| GpuError::Device(e.to_string()))?;
        receiver.recv().map_err(|e| GpuError::Device(e.to_string()))?.map_err(|e| GpuError::Device(e.to_string()))?;
        {
            let view = self.readback.get_mapped_range(..).map_err(|e| GpuError::Device(e.to_string()))?;
            frame.rgb.clear();
            frame.rgb.extend_from_slice(&view[..3 * w * h]);
        }
        self.readback.unmap();
        Ok(())
    }
}

/// Workgroups for `n` invocations, as `(x, y)` within the per-dimension limit of 65,535.
fn grid(n: usize) -> (u32, u32) {
    let groups = n.div_ceil(GROUP as usize).max(1);
    let x = groups.min(65_535);
    (x as u32, groups.div_ceil(x) as u32)
}
