//! Finding a graphics adapter and opening a device, headless.

use crate::error::{SimError, SimResult};

/// Which adapter the renderer runs on.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct AdapterDescription {
    /// Adapter name, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)" or a GPU's name.
    pub name: String,
    /// Backend: Vulkan, Gl, Metal, Dx12.
    pub backend: String,
    /// Device type: DiscreteGpu, IntegratedGpu, Cpu, VirtualGpu, Other.
    pub device_type: String,
    /// Driver name and version, as reported.
    pub driver: String,
}

/// The packages that provide a software adapter on Debian/Ubuntu.
pub const ADAPTER_HINT: &str = "no graphics adapter found. Install a software one: \
`apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri` (OpenGL through EGL on Mesa llvmpipe) \
or `apt-get install libvulkan1 mesa-vulkan-drivers` (Vulkan on Mesa lavapipe); \
set WGPU_BACKEND=vulkan|gl to choose one";

/// An open device and its queue.
pub struct Gpu {
    /// The wgpu device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// What it runs on.
    pub adapter: AdapterDescription,
}

impl Gpu {
    /// Opens the best adapter present (honouring `WGPU_BACKEND` and `WGPU_ADAPTER_NAME`).
    pub fn open() -> SimResult<Gpu> {
        let desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        let instance = wgpu::Instance::new(desc);
        let adapter = pollster::block_on(wgpu::util::initialize_adapter_from_env_or_default(
            &instance, None,
        ))
        .map_err(|e| SimError::Render(format!("{ADAPTER_HINT} ({e})")))?;
        let info = adapter.get_info();
        let limits = wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits());
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("stovsg"),
            required_features: wgpu::Features::empty(),
            required_limits: limits,
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| SimError::Render(format!("could not open a device on {}: {e}", info.name)))?;
        let adapter = AdapterDescription {
            name: info.name.clone(),
            backend: format!("{:?}", info.backend),
            device_type: format!("{:?}", info.device_type),
            driver: format!("{} {}", info.driver, info.driver_info)
                .trim()
                .to_string(),
        };
        tracing::info!(adapter = %adapter.name, backend = %adapter.backend, "renderer opened a device");
        Ok(Gpu {
            device,
            queue,
            adapter,
        })
    }
}
