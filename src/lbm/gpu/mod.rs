//! The wgpu (WGSL compute) backend of the D2Q9 solver: the same [`Domain`], collision models,
//! units and window statistics as the CPU kernel, with f32 populations in two storage buffers
//! (ping-pong) and the whole step — streaming, collision and every boundary condition — in one
//! dispatch (`d2q9.wgsl`). A window's steps go to the GPU in one submission; the per-cell sums
//! stay on the GPU and are read back once per window, where the driver tests convergence.
//!
//! Errors (no adapter, a lattice larger than the adapter's buffers, a lost device) come back as
//! messages, never as panics: wgpu's default handler would abort the process.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;

use wgpu::util::DeviceExt;

use super::domain::{Domain, Node};
use super::lattice::C;
use super::solver::{Control, DIVERGENCE_SPEED, SolveError, Stepper, Sums};
use super::units::{LatticeParams, Subgrid};

/// Bytes moved per lattice update: nine f32 loads, nine f32 stores and the node's flag word.
pub const BYTES_PER_UPDATE: usize = 9 * 4 * 2 + 4;

/// Invocations per workgroup along x (`@workgroup_size` in the shader).
const WORKGROUP: u32 = 64;

/// Steps per command buffer: a long window is several submissions, so no single one holds the
/// GPU for seconds (some drivers reset a device that does).
const STEPS_PER_SUBMISSION: u64 = 2_000;

/// Which adapters a caller accepts. `auto` wants real hardware: a software rasteriser such as
/// lavapipe is slower than the CPU kernel. `gpu` takes what there is, which is how CI runs the
/// shaders on machines without a GPU.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Adapters {
    Hardware,
    Any,
}

/// A device with the compiled solver pipeline.
pub struct GpuContext {
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: wgpu::ComputePipeline,
    lattice_layout: wgpu::BindGroupLayout,
    step_layout: wgpu::BindGroupLayout,
    info: wgpu::AdapterInfo,
    limits: wgpu::Limits,
    /// The first error wgpu reported outside an error scope (validation, out of memory, loss).
    error: Arc<Mutex<Option<String>>>,
}

/// Wall time of the one-time set-up, seconds.
#[derive(Debug, Clone, Copy, Default)]
pub struct SetupTimes {
    pub adapter: f64,
    pub compile: f64,
}

impl GpuContext {
    /// The process's context for `adapters`, made on first use: adapter discovery and shader
    /// compilation cost tens of milliseconds, and a suite solves several fields.
    pub fn shared(adapters: Adapters) -> Result<Arc<GpuContext>, SolveError> {
        type Made = Result<Arc<GpuContext>, SolveError>;
        static CONTEXTS: OnceLock<Mutex<HashMap<Adapters, Made>>> = OnceLock::new();
        let mut contexts = CONTEXTS.get_or_init(Default::default).lock().unwrap_or_else(|e| e.into_inner());
        contexts.entry(adapters).or_insert_with(|| GpuContext::new(adapters).map(|(c, _)| Arc::new(c))).clone()
    }

    /// A fresh context (the benchmark times this), with how long its parts took. No adapter
    /// is [`SolveError::NoGpu`]; an adapter that fails is [`SolveError::Gpu`].
    pub fn new(adapters: Adapters) -> Result<(GpuContext, SetupTimes), SolveError> {
        let started = Instant::now();
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let found = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
        let rank = |t: wgpu::DeviceType| match t {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Other => 3,
            wgpu::DeviceType::Cpu => 4,
        };
        let seen: Vec<String> = found.iter().map(|a| describe(&a.get_info())).collect();
        let adapter = found
            .into_iter()
            .filter(|a| adapters == Adapters::Any || a.get_info().device_type != wgpu::DeviceType::Cpu)
            .min_by_key(|a| rank(a.get_info().device_type))
            .ok_or_else(|| {
                let seen = if seen.is_empty() { "none".to_string() } else { seen.join("; ") };
                SolveError::NoGpu(match adapters {
                    Adapters::Hardware => format!("no GPU adapter found (wgpu sees: {seen})"),
                    Adapters::Any => format!(
                        "no GPU adapter found (wgpu sees: {seen}); install a Vulkan driver (on Debian, `apt-get install mesa-vulkan-drivers` \
                         gives the lavapipe software adapter) or use solver = \"cpu\""
                    ),
                })
            })?;
        let info = adapter.get_info();
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("wespr lbm"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| SolveError::Gpu(format!("the GPU adapter {} would not open a device: {e}", describe(&info))))?;
        let error: Arc<Mutex<Option<String>>> = Arc::default();
        let sink = error.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            sink.lock().unwrap_or_else(|p| p.into_inner()).get_or_insert(e.to_string());
        }));
        let sink = error.clone();
        device.set_device_lost_callback(move |reason, message| {
            sink.lock().unwrap_or_else(|p| p.into_inner()).get_or_insert(format!("the GPU device was lost ({reason:?}): {message}"));
        });
        let adapter_s = started.elapsed().as_secs_f64();

        let started = Instant::now();
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("d2q9.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("d2q9.wgsl").into()),
        });
        let storage = |binding: u32, read_only: bool| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer { ty: wgpu::BufferBindingType::Storage { read_only }, has_dynamic_offset: false, min_binding_size: None },
            count: None,
        };
        let uniform = |binding: u32, has_dynamic_offset: bool| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer { ty: wgpu::BufferBindingType::Uniform, has_dynamic_offset, min_binding_size: None },
            count: None,
        };
        let lattice_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("lattice"),
            entries: &[
                uniform(0, false),
                storage(1, true),
                storage(2, true),
                storage(3, true),
                storage(4, false),
                storage(5, false),
                storage(6, false),
                storage(7, true),
            ],
        });
        let step_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some("step"), entries: &[uniform(0, true)] });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("d2q9"),
            bind_group_layouts: &[Some(&lattice_layout), Some(&step_layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("d2q9 step"),
            layout: Some(&layout),
            module: &module,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(SolveError::Gpu(format!("the D2Q9 shader does not compile on {}: {e}", describe(&info))));
        }
        let context = GpuContext { device, queue, pipeline, lattice_layout, step_layout, info, limits, error };
        context.wait().map_err(SolveError::Gpu)?;
        Ok((context, SetupTimes { adapter: adapter_s, compile: started.elapsed().as_secs_f64() }))
    }

    /// Adapter name, kind and API, for logs and the field artifact's metadata.
    pub fn description(&self) -> String {
        describe(&self.info)
    }

    /// Waits for all submitted work, then surfaces any error wgpu reported meanwhile.
    fn wait(&self) -> Result<(), String> {
        self.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| format!("waiting for the GPU failed: {e}"))?;
        match self.error.lock().unwrap_or_else(|p| p.into_inner()).clone() {
            Some(e) => Err(format!("the GPU reported an error: {e}")),
            None => Ok(()),
        }
    }

    /// Device-to-device copy bandwidth (read + write bytes per second), best of five copies
    /// between two 512 MiB buffers (half the adapter's largest buffer, if that is smaller).
    pub fn copy_bandwidth(&self) -> Result<f64, String> {
        let size = ((1u64 << 30).min(self.limits.max_buffer_size) / 2) & !255;
        let buffer = |label| {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage: wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let (a, b) = (buffer("copy source"), buffer("copy destination"));
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let mut encoder = self.device.create_command_encoder(&Default::default());
            encoder.copy_buffer_to_buffer(&a, 0, &b, 0, size);
            let started = Instant::now();
            self.queue.submit([encoder.finish()]);
            self.wait()?;
            best = best.min(started.elapsed().as_secs_f64());
        }
        Ok(2.0 * size as f64 / best)
    }
}

fn describe(info: &wgpu::AdapterInfo) -> String {
    let driver = [info.driver.as_str(), info.driver_info.as_str()].iter().filter(|s| !s.is_empty()).copied().collect::<Vec<_>>().join(" ");
    let kind = match info.device_type {
        wgpu::DeviceType::DiscreteGpu => "discrete GPU",
        wgpu::DeviceType::IntegratedGpu => "integrated GPU",
        wgpu::DeviceType::VirtualGpu => "virtual GPU",
        wgpu::DeviceType::Cpu => "software",
        wgpu::DeviceType::Other => "other",
    };
    if driver.is_empty() {
        format!("{} ({kind}, {:?})", info.name, info.backend)
    } else {
        format!("{} ({kind}, {:?}, {driver})", info.name, info.backend)
    }
}

/// Node kinds of the shader's flag word (bits 0–2).
const FLUID: u32 = 0;
const SOLID: u32 = 1;
const INLET: u32 = 2;
const OPEN: u32 = 3;
const PERIODIC: u32 = 4;
/// Bit 3 + q: the push along q leaves the fluid. Bits 12–31: index into the velocity table.
const LEAVES_FLUID: u32 = 3;
const VELOCITY_SHIFT: u32 = 12;

/// The shader's flag words and the wall and inlet velocities they index.
fn node_words(domain: &Domain) -> Result<(Vec<u32>, Vec<[f32; 2]>), String> {
    let (width, height) = (domain.padded_width(), domain.ny + 2);
    let mut velocities = vec![[0.0f32, 0.0]];
    let mut index: HashMap<[u32; 2], u32> = HashMap::from([([0, 0], 0)]);
    let mut velocity = |ux: f32, uy: f32| -> Result<u32, String> {
        let key = [ux.to_bits(), uy.to_bits()];
        if let Some(&k) = index.get(&key) {
            return Ok(k);
        }
        let k = velocities.len() as u32;
        if k >= 1 << (32 - VELOCITY_SHIFT) {
            return Err(format!(
                "the domain has more than {} distinct wall and inlet velocities, the GPU backend's limit",
                1 << (32 - VELOCITY_SHIFT)
            ));
        }
        velocities.push([ux, uy]);
        index.insert(key, k);
        Ok(k)
    };
    let mut words = Vec::with_capacity(width * height);
    for pj in 0..height {
        for pi in 0..width {
            words.push(match domain.node(pi, pj) {
                Node::Fluid => (1..9).fold(FLUID, |word, q| {
                    let target = domain.node((pi as isize + C[q].0 as isize) as usize, (pj as isize + C[q].1 as isize) as usize);
                    if target == Node::Fluid { word } else { word | 1 << (LEAVES_FLUID + q as u32) }
                }),
                Node::Solid { ux, uy } => SOLID | velocity(ux, uy)? << VELOCITY_SHIFT,
                Node::Inlet { ux, uy, .. } => INLET | velocity(ux, uy)? << VELOCITY_SHIFT,
                Node::Open => OPEN,
                Node::Periodic => PERIODIC,
            });
        }
    }
    Ok((words, velocities))
}

/// One lattice on the GPU, at rest when made.
pub struct GpuLattice {
    context: Arc<GpuContext>,
    nx: usize,
    ny: usize,
    workgroups: (u32, u32),
    /// Bind group `k` reads population buffer `k` and writes the other.
    lattice_groups: [wgpu::BindGroup; 2],
    step_group: wgpu::BindGroup,
    /// Dynamic offset between step entries: entry 0 steps without sampling, entry 1 + k
    /// samples into slot k.
    step_stride: u32,
    slots: usize,
    sums: wgpu::Buffer,
    bad: wgpu::Buffer,
    readback: wgpu::Buffer,
    /// Dispatches done: population buffer `steps % 2` holds the state after `steps` steps.
    steps: u64,
}

impl GpuLattice {
    /// Uploads `domain`; `slots` is the most samples one window takes.
    pub fn new(context: Arc<GpuContext>, domain: &Domain, params: &LatticeParams, slots: usize) -> Result<GpuLattice, String> {
        let (nx, ny) = (domain.nx, domain.ny);
        let (width, height) = (domain.padded_width(), ny + 2);
        let nodes = width * height;
        let limits = &context.limits;
        let population_bytes = (9 * nodes * 4) as u64;
        let largest = population_bytes.max((6 * nx * ny * 4) as u64);
        let binding_limit = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        if largest > binding_limit {
            return Err(format!(
                "the {nx} × {ny} lattice needs {:.0} MB per population buffer, above the {:.0} MB this GPU ({}) binds; coarsen the grid or use solver = \"cpu\"",
                largest as f64 / 1e6,
                binding_limit as f64 / 1e6,
                context.description()
            ));
        }
        let workgroups = ((width as u32).div_ceil(WORKGROUP), height as u32);
        if workgroups.1 > limits.max_compute_workgroups_per_dimension {
            return Err(format!("the lattice has {height} rows, above the {} this GPU dispatches", limits.max_compute_workgroups_per_dimension));
        }
        let (words, velocities) = node_words(domain)?;
        let device = &context.device;
        let scope = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let init = |label: &str, contents: &[u8], usage: wgpu::BufferUsages| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents, usage })
        };
        let empty = |label: &str, size: u64, usage: wgpu::BufferUsages| {
            device.create_buffer(&wgpu::BufferDescriptor { label: Some(label), size, usage, mapped_at_creation: false })
        };
        use wgpu::BufferUsages as U;
        let subgrid = Subgrid::of(params);
        let uniform: [u32; 16] = [
            width as u32,
            height as u32,
            nodes as u32,
            nx as u32,
            ny as u32,
            (params.omega_plus as f32).to_bits(),
            (params.omega_minus as f32).to_bits(),
            domain.force[0].to_bits(),
            domain.force[1].to_bits(),
            (DIVERGENCE_SPEED * DIVERGENCE_SPEED).to_bits(),
            subgrid.is_some() as u32,
            subgrid.map_or(0.0, |s| s.tau0).to_bits(),
            subgrid.map_or(0.0, |s| s.strain_coefficient).to_bits(),
            0,
            0,
            0,
        ];
        let lattice_uniform = init("lattice", bytemuck::cast_slice(&uniform), U::UNIFORM);
        let node = init("nodes", bytemuck::cast_slice(&words), U::STORAGE);
        let velocity = init("velocities", bytemuck::cast_slice(&velocities), U::STORAGE);
        // What the absorbing layer adds to each node's τ₀, read by the subgrid model only (one
        // unread value without it).
        let sponge: Vec<f32> = match subgrid {
            Some(s) => domain.sponge_tau0(s.tau0),
            None => vec![0.0],
        };
        let sponge = init("sponge", bytemuck::cast_slice(&sponge), U::STORAGE);
        // Zero populations: the shifted lattice at rest (ρ = 1, u = 0), as on the CPU.
        let populations = [0, 1].map(|k| empty(&format!("populations {k}"), population_bytes, U::STORAGE));
        let sums_bytes = (6 * nx * ny * 4) as u64;
        let sums = empty("window sums", sums_bytes, U::STORAGE | U::COPY_SRC | U::COPY_DST);
        let bad_bytes = (2 * slots.max(1) * 4) as u64;
        let bad = empty("diverged cells", bad_bytes, U::STORAGE | U::COPY_SRC | U::COPY_DST);
        let readback = empty("readback", sums_bytes + bad_bytes, U::MAP_READ | U::COPY_DST);
        let step_stride = limits.min_uniform_buffer_offset_alignment.max(16);
        let mut steps = vec![0u32; (slots + 1) * step_stride as usize / 4];
        for k in 0..slots {
            let at = (k + 1) * step_stride as usize / 4;
            steps[at] = 1;
            steps[at + 1] = k as u32;
        }
        let step_uniform = init("steps", bytemuck::cast_slice(&steps), U::UNIFORM);
        let lattice_groups = [0, 1].map(|k| {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("lattice"),
                layout: &context.lattice_layout,
                entries: &[
                    wgpu::BindGroupEntry { binding: 0, resource: wgpu::Buffer::as_entire_binding(&lattice_uniform) },
                    wgpu::BindGroupEntry { binding: 1, resource: wgpu::Buffer::as_entire_binding(&node) },
                    wgpu::BindGroupEntry { binding: 2, resource: wgpu::Buffer::as_entire_binding(&velocity) },
                    wgpu::BindGroupEntry { binding: 3, resource: wgpu::Buffer::as_entire_binding(&populations[k]) },
                    wgpu::BindGroupEntry { binding: 4, resource: wgpu::Buffer::as_entire_binding(&populations[1 - k]) },
                    wgpu::BindGroupEntry { binding: 5, resource: wgpu::Buffer::as_entire_binding(&sums) },
                    wgpu::BindGroupEntry { binding: 6, resource: wgpu::Buffer::as_entire_binding(&bad) },
                    wgpu::BindGroupEntry { binding: 7, resource: wgpu::Buffer::as_entire_binding(&sponge) },
                ],
            })
        });
        let step_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("step"),
            layout: &context.step_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding { buffer: &step_uniform, offset: 0, size: wgpu::BufferSize::new(16) }),
            }],
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(format!("the {nx} × {ny} lattice does not fit in the GPU's memory ({}): {e}", context.description()));
        }
        let lattice = GpuLattice { context, nx, ny, workgroups, lattice_groups, step_group, step_stride, slots, sums, bad, readback, steps: 0 };
        lattice.context.wait()?;
        Ok(lattice)
    }

    /// Where the lattice runs.
    pub fn description(&self) -> String {
        self.context.description()
    }

    /// `n` steps without sampling (the benchmark), waiting for them to finish.
    pub fn advance(&mut self, n: u64) -> Result<(), String> {
        self.submit(n);
        self.finish()
    }

    /// Encodes and submits `n` steps without sampling, returning before the GPU has run them;
    /// an error in them surfaces at the next [`GpuLattice::finish`].
    pub fn submit(&mut self, n: u64) {
        let first = self.steps;
        self.run(first..first + n, |_| 0);
    }

    /// Waits for everything submitted.
    pub fn finish(&self) -> Result<(), String> {
        self.context.wait()
    }

    /// Encodes and submits dispatches `steps` (dispatch s reads the state after s steps), each
    /// with the step entry `entry(s)`. wgpu reports errors in them when the queue is waited on.
    fn run(&mut self, steps: std::ops::Range<u64>, entry: impl Fn(u64) -> u32) {
        assert_eq!(steps.start, self.steps, "dispatches continue from the lattice's state");
        let mut s = steps.start;
        while s < steps.end {
            let last = (s + STEPS_PER_SUBMISSION).min(steps.end);
            let mut encoder = self.context.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("lattice steps") });
            {
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("d2q9"), timestamp_writes: None });
                pass.set_pipeline(&self.context.pipeline);
                for d in s..last {
                    pass.set_bind_group(0, &self.lattice_groups[(d % 2) as usize], &[]);
                    pass.set_bind_group(1, &self.step_group, &[entry(d) * self.step_stride]);
                    pass.dispatch_workgroups(self.workgroups.0, self.workgroups.1, 1);
                }
            }
            self.context.queue.submit([encoder.finish()]);
            s = last;
        }
        self.steps = steps.end;
    }

    /// Copies the window sums and the diverged-cell slots to the host.
    fn read_back(&self) -> Result<(Vec<f32>, Vec<u32>), String> {
        let sums_bytes = self.sums.size();
        let mut encoder = self.context.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("read back") });
        encoder.copy_buffer_to_buffer(&self.sums, 0, &self.readback, 0, sums_bytes);
        encoder.copy_buffer_to_buffer(&self.bad, 0, &self.readback, sums_bytes, self.bad.size());
        self.context.queue.submit([encoder.finish()]);
        let mapped: Arc<Mutex<Option<Result<(), wgpu::BufferAsyncError>>>> = Arc::default();
        let done = mapped.clone();
        self.readback.map_async(wgpu::MapMode::Read, .., move |r| *done.lock().unwrap_or_else(|p| p.into_inner()) = Some(r));
        // Another thread sharing the device may be the one whose poll runs this callback, so
        // wait until it has run, not merely for one poll to return.
        let outcome = loop {
            self.context.wait()?;
            if let Some(outcome) = mapped.lock().unwrap_or_else(|p| p.into_inner()).take() {
                break outcome;
            }
            std::thread::yield_now();
        };
        outcome.map_err(|e| format!("reading the window sums back from the GPU failed: {e}"))?;
        let view = self.readback.get_mapped_range(..).map_err(|e| format!("reading the window sums back from the GPU failed: {e}"))?;
        let bytes: &[u8] = &view;
        let sums = bytemuck::cast_slice::<u8, f32>(&bytes[..sums_bytes as usize]).to_vec();
        let bad = bytemuck::cast_slice::<u8, u32>(&bytes[sums_bytes as usize..]).to_vec();
        drop(view);
        self.readback.unmap();
        Ok((sums, bad))
    }
}

impl Stepper for GpuLattice {
    /// The shader marks its divergence from the node kinds it was given, so `fluid` is not read.
    fn window(&mut self, control: &Control, start: u64, _fluid: &[bool], sums: &mut Sums, on_step: &(dyn Fn(u64) + Sync)) -> Result<(), SolveError> {
        let gpu = SolveError::Gpu;
        let (every, samples) = (control.sample_every, (control.window_steps / control.sample_every) as usize);
        if samples > self.slots {
            return Err(gpu(format!("a window of {samples} samples, but the GPU lattice was made for {}", self.slots)));
        }
        // Fresh sums and "no bad cell" (u32::MAX first cell, speed 0) in every slot.
        let mut encoder = self.context.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("window start") });
        encoder.clear_buffer(&self.sums, 0, None);
        self.context.queue.submit([encoder.finish()]);
        let reset: Vec<u32> = (0..2 * self.slots.max(1)).map(|k| if k % 2 == 0 { u32::MAX } else { 0 }).collect();
        self.context.queue.write_buffer(&self.bad, 0, bytemuck::cast_slice(&reset));
        // Sampling the state after s steps is part of dispatch s, so the window runs to the
        // dispatch that reads its last state.
        self.run(self.steps..start + control.window_steps + 1, |s| {
            if s > start && (s - start).is_multiple_of(every) { ((s - start) / every) as u32 } else { 0 }
        });
        let (raw, bad) = self.read_back().map_err(gpu)?;
        on_step(control.window_steps);
        if let Some(k) = (0..samples).find(|&k| bad[2 * k] != u32::MAX) {
            let cell = bad[2 * k] as usize;
            return Err(SolveError::Diverged {
                step: start + (k as u64 + 1) * every,
                i: cell % self.nx,
                j: cell / self.nx,
                speed: f32::from_bits(bad[2 * k + 1]),
            });
        }
        // The GPU summed deviations from each cell's first sample: back to plain sums, in f64.
        let cells = self.nx * self.ny;
        let n = samples as f64;
        let run = |r: usize| &raw[r * cells..][..cells];
        let (dx, dy, d2, drho) = (run(0), run(1), run(2), run(3));
        let shift = &raw[4 * cells..][..2 * cells];
        for c in 0..cells {
            let (x0, y0) = (shift[2 * c] as f64, shift[2 * c + 1] as f64);
            let (sx, sy) = (dx[c] as f64, dy[c] as f64);
            sums.ux[c] += n * x0 + sx;
            sums.uy[c] += n * y0 + sy;
            sums.u2[c] += d2[c] as f64 + 2.0 * (x0 * sx + y0 * sy) + n * (x0 * x0 + y0 * y0);
            sums.rho[c] += n + drho[c] as f64;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lbm::Edge;

    #[test]
    fn flag_words_mark_the_pushes_that_leave_the_fluid_and_index_the_velocities() {
        // A 3 × 2 channel: periodic west and east, still south wall, moving north lid, and an
        // interior inlet at (2, 0).
        let mut domain = Domain::new(3, 2, [Edge::Periodic, Edge::Periodic, Edge::STILL_WALL, Edge::Wall { ux: 0.1, uy: 0.0 }]);
        domain.set_interior(2, 0, Node::Inlet { ux: 0.05, uy: 0.0, fan: 0 });
        let (words, velocities) = node_words(&domain).unwrap();
        let word = |pi: usize, pj: usize| words[pj * domain.padded_width() + pi];
        let leaves = |w: u32| (1..9).filter(|&q| w & 1 << (LEAVES_FLUID + q as u32) != 0).collect::<Vec<_>>();
        // Fluid (0, 1), padded (1, 2): its west-going pushes reach the periodic ghost, its
        // north-going ones the lid; east (1) and south-east (8) stay in the fluid.
        assert_eq!(word(1, 2) & 7, FLUID);
        assert_eq!(leaves(word(1, 2)), vec![2, 3, 5, 6, 7]);
        // Fluid (1, 0), padded (2, 1): the inlet to the east, the wall below.
        assert_eq!(leaves(word(2, 1)), vec![1, 4, 7, 8]);
        assert_eq!(word(3, 1) & 7, INLET);
        assert_eq!(velocities[(word(3, 1) >> VELOCITY_SHIFT) as usize], [0.05, 0.0]);
        // The lid row shares one entry; still walls and the corners (walls win) take entry 0.
        let lid = word(2, 3) >> VELOCITY_SHIFT;
        assert_eq!((word(2, 3) & 7, word(1, 3) >> VELOCITY_SHIFT), (SOLID, lid));
        assert_eq!(velocities[lid as usize], [0.1, 0.0]);
        assert_eq!((word(0, 3) & 7, word(0, 3) >> VELOCITY_SHIFT, word(2, 0) >> VELOCITY_SHIFT), (SOLID, 0, 0));
        assert_eq!((word(0, 1) & 7, word(4, 2) & 7), (PERIODIC, PERIODIC));
        assert_eq!(velocities.len(), 3);
    }
}
