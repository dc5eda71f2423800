//! The headless RGB-D + instance-id renderer.

use glam::{DMat4, DVec3, Mat4, Vec3};
use stovsg_core::{Intrinsics, Pose};

use super::gpu::{AdapterDescription, Gpu};
use crate::error::{SimError, SimResult};
use crate::mesh::TriMesh;
use crate::shape::Shape;
use crate::world::SimWorld;

const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
const U32_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Uint;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Clip planes of the depth-test buffer (m). The linear depth output does not depend on them;
/// the sensor model applies the camera's own valid range.
const CLIP_NEAR: f32 = 0.01;
const CLIP_FAR: f32 = 100.0;
/// Analytic shapes are ray-cast inside a box this much larger than their bounds.
const PROXY_MARGIN: f32 = 1.02;
/// Background colour (linear RGB).
const BACKGROUND: [f64; 3] = [0.02, 0.025, 0.035];

/// One rendered view: colour, linear depth and instance ids, row-major from the top-left pixel.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RenderOutput {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// RGB8 (sRGB-encoded), `width * height * 3` bytes.
    pub color: Vec<u8>,
    /// Depth along the optical axis in metres, 0 where nothing was drawn.
    pub depth: Vec<f32>,
    /// Instance id per pixel, 0 = background.
    pub ids: Vec<u32>,
}

/// Lighting of the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// Direction towards the (directional) light, world frame.
    pub towards_light: Vec3,
    /// Ambient term.
    pub ambient: f32,
    /// Diffuse weight.
    pub diffuse: f32,
}

impl Default for Lighting {
    fn default() -> Self {
        Self {
            towards_light: Vec3::new(0.35, 0.45, 1.0).normalize(),
            ambient: 0.35,
            diffuse: 0.65,
        }
    }
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Globals {
    proj: [[f32; 4]; 4],
    light: [f32; 4],
    shade: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct InstanceRaw {
    cam_from_local: [[f32; 4]; 4],
    colour: [f32; 4],
    params: [f32; 4],
    cam_local: [f32; 4],
    kind_id: [u32; 2],
    _pad: [u32; 2],
}

/// How one part of an instance is drawn.
#[derive(Clone, Copy, Debug)]
struct DrawItem {
    /// Index of the instance in the world.
    instance: usize,
    /// Pose of the part in the body frame (compounds), `None` for the body frame itself.
    local: Option<Pose>,
    mesh: usize,
    kind: u32,
    params: [f32; 4],
    half_height: f32,
    /// Corners (min, max) of a box around what the item draws, in its own frame.
    bounds: (Vec3, Vec3),
}

/// A rectangle of pixels: columns `x..x + w`, rows `y..y + h`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Rect {
    x: u32,
    y: u32,
    w: u32,
    h: u32,
}

impl Rect {
    fn is_empty(&self) -> bool {
        self.w == 0 || self.h == 0
    }

    /// The smallest rectangle holding both (an empty one holds nothing).
    fn union(self, o: Rect) -> Rect {
        if self.is_empty() {
            return o;
        }
        if o.is_empty() {
            return self;
        }
        let (x, y) = (self.x.min(o.x), self.y.min(o.y));
        let (x1, y1) = (
            (self.x + self.w).max(o.x + o.w),
            (self.y + self.h).max(o.y + o.h),
        );
        Rect {
            x,
            y,
            w: x1 - x,
            h: y1 - y,
        }
    }

    const EMPTY: Rect = Rect {
        x: 0,
        y: 0,
        w: 0,
        h: 0,
    };
}

struct GpuMesh {
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    index_count: u32,
}

struct Targets {
    intrinsics: Intrinsics,
    color: wgpu::Texture,
    depth_out: wgpu::Texture,
    ids: wgpu::Texture,
    depth_texture: wgpu::Texture,
    depth: wgpu::TextureView,
    views: [wgpu::TextureView; 3],
    readback: [wgpu::Buffer; 3],
}

/// The static part of the scene drawn once: colour, linear depth, ids and the depth-test buffer
/// of the instances that stood still, for one camera pose and lighting.
struct Background {
    color: wgpu::Texture,
    depth_out: wgpu::Texture,
    ids: wgpu::Texture,
    depth_texture: wgpu::Texture,
    views: [wgpu::TextureView; 3],
    depth: wgpu::TextureView,
    /// The camera pose, lighting and image size it was drawn for.
    camera: Pose,
    lighting: Lighting,
    intrinsics: Intrinsics,
    /// Per instance: whether it is in the background, and its pose when it was drawn.
    drawn: Vec<Option<Pose>>,
}

/// How the renderer reused its static background, counted since it was created or last cleared
/// ([`Renderer::clear_geometry`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct CompositeStats {
    /// Frames drawn in full (compositing off).
    pub full: u64,
    /// Frames that (re)drew the background first: the first one, and each one where an instance
    /// in the background had moved or the camera or lighting had changed.
    pub rebuilt: u64,
    /// Frames that reused the background and drew only the moving instances over it.
    pub reused: u64,
    /// Pixels those frames read back (the ones that could have changed), summed.
    pub reused_pixels: u64,
    /// Pixels of those frames' images, summed (the share read back is the ratio).
    pub reused_image_pixels: u64,
}

impl CompositeStats {
    /// Adds another count.
    pub fn add(&mut self, o: &CompositeStats) {
        self.full += o.full;
        self.rebuilt += o.rebuilt;
        self.reused += o.reused;
        self.reused_pixels += o.reused_pixels;
        self.reused_image_pixels += o.reused_image_pixels;
    }
}

/// An instance that has not moved for this many frames goes into the background at its next
/// redraw (a pause of the arm shorter than this does not make the next move redraw it).
const STILL_FRAMES: u32 = 10;

/// Draws a [`SimWorld`] from a camera into colour, depth and id images in one render pass.
///
/// Geometry is uploaded once per instance; each frame only the instance transforms are written.
/// It runs on whatever adapter wgpu finds: a GPU, Vulkan lavapipe, or OpenGL through EGL.
pub struct Renderer {
    gpu: Gpu,
    mesh_pipeline: wgpu::RenderPipeline,
    analytic_pipeline: wgpu::RenderPipeline,
    globals: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    instances: wgpu::Buffer,
    instance_capacity: usize,
    meshes: Vec<GpuMesh>,
    items: Vec<DrawItem>,
    synced: usize,
    targets: Targets,
    lighting: Lighting,
    raw: Vec<InstanceRaw>,
    /// Whether frames are composited over a cached static background.
    composite: bool,
    background: Option<Background>,
    /// Per instance: its pose in the previous frame and for how many frames it has not moved.
    history: Vec<(Pose, u32)>,
    stats: CompositeStats,
    /// Per item of this frame: the pixels it can cover.
    item_rects: Vec<Rect>,
    /// The pixels the instances outside the background covered in the last frame.
    last_dynamic: Rect,
    /// The last frame as read back (before the sensor model); a reused background's frame
    /// reads back only the pixels that can have changed and takes the rest from here.
    ideal: RenderOutput,
}

fn mesh_bytes(mesh: &TriMesh) -> (Vec<u8>, Vec<u8>) {
    let v: Vec<[f32; 3]> = mesh.positions.iter().map(|p| p.to_array()).collect();
    let i: Vec<u32> = mesh.indices.iter().flatten().copied().collect();
    (
        bytemuck::cast_slice(&v).to_vec(),
        bytemuck::cast_slice(&i).to_vec(),
    )
}

impl Renderer {
    /// Opens a device and prepares a renderer for images of the given intrinsics.
    pub fn new(intrinsics: Intrinsics) -> SimResult<Renderer> {
        intrinsics
            .validate()
            .map_err(|e| SimError::Render(e.to_string()))?;
        let gpu = Gpu::open()?;
        check_size(&gpu.device, &intrinsics)?;
        let device = &gpu.device;
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("stovsg shader"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shader.wgsl").into()),
        });
        let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("globals"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("globals"),
            layout: &bgl,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: globals.as_entire_binding(),
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("stovsg"),
            bind_group_layouts: &[Some(&bgl)],
            immediate_size: 0,
        });
        let vertex_attrs = wgpu::vertex_attr_array![0 => Float32x3];
        let instance_attrs = wgpu::vertex_attr_array![
            1 => Float32x4, 2 => Float32x4, 3 => Float32x4, 4 => Float32x4,
            5 => Float32x4, 6 => Float32x4, 7 => Float32x4, 8 => Uint32x2
        ];
        let buffers = [
            Some(wgpu::VertexBufferLayout {
                array_stride: 12,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &vertex_attrs,
            }),
            Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<InstanceRaw>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &instance_attrs,
            }),
        ];
        let targets = [
            Some(wgpu::ColorTargetState {
                format: COLOR_FORMAT,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            }),
            Some(wgpu::ColorTargetState {
                format: U32_FORMAT,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            }),
            Some(wgpu::ColorTargetState {
                format: U32_FORMAT,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            }),
        ];
        let make = |entry: &str, cull: Option<wgpu::Face>| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(entry),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers: &buffers,
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    front_face: wgpu::FrontFace::Ccw,
                    cull_mode: cull,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    targets: &targets,
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        // Meshes are drawn two-sided (imported files do not always wind consistently); analytic
        // proxies draw their back faces, which exist whether the camera is outside the proxy or in it.
        // The optical frame's y points down while clip space's points up, which mirrors the winding:
        // faces turned away from the camera come out counter-clockwise ("front" to wgpu), so culling
        // wgpu's `Back` keeps the far faces of the proxy.
        let mesh_pipeline = make("fs_mesh", None);
        let analytic_pipeline = make("fs_analytic", Some(wgpu::Face::Back));
        let instances = Self::instance_buffer(device, 64);
        let targets = Self::make_targets(device, intrinsics);
        let composite = composites(&gpu.adapter);
        if !composite {
            tracing::info!(
                backend = %gpu.adapter.backend,
                "renderer draws every frame whole: this backend cannot copy a depth texture"
            );
        }
        let mut r = Renderer {
            gpu,
            mesh_pipeline,
            analytic_pipeline,
            globals,
            bind_group,
            instances,
            instance_capacity: 64,
            meshes: Vec::new(),
            items: Vec::new(),
            synced: 0,
            targets,
            lighting: Lighting::default(),
            raw: Vec::new(),
            composite,
            background: None,
            history: Vec::new(),
            stats: CompositeStats::default(),
            item_rects: Vec::new(),
            last_dynamic: Rect::EMPTY,
            ideal: RenderOutput::default(),
        };
        // Mesh 0: the unit-cube proxy of analytic shapes.
        r.upload_mesh(&TriMesh::cuboid(Vec3::ONE));
        Ok(r)
    }

    fn instance_buffer(device: &wgpu::Device, n: usize) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("instances"),
            size: (n * std::mem::size_of::<InstanceRaw>()) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    fn make_targets(device: &wgpu::Device, k: Intrinsics) -> Targets {
        let size = wgpu::Extent3d {
            width: k.width,
            height: k.height,
            depth_or_array_layers: 1,
        };
        let tex = |label: &str, format| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                    | wgpu::TextureUsages::COPY_SRC
                    | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            })
        };
        let color = tex("color", COLOR_FORMAT);
        let depth_out = tex("linear depth", U32_FORMAT);
        let ids = tex("ids", U32_FORMAT);
        let depth_texture = tex("depth test", DEPTH_FORMAT);
        let depth = depth_texture.create_view(&Default::default());
        let views = [&color, &depth_out, &ids].map(|t| t.create_view(&Default::default()));
        let padded_row = (k.width * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
            * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let readback = ["color readback", "depth readback", "ids readback"].map(|label| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: padded_row as u64 * k.height as u64,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        });
        Targets {
            intrinsics: k,
            color,
            depth_out,
            ids,
            depth_texture,
            depth,
            views,
            readback,
        }
    }

    fn make_background(
        device: &wgpu::Device,
        k: Intrinsics,
        camera: Pose,
        lighting: Lighting,
        drawn: Vec<Option<Pose>>,
    ) -> Background {
        // The same four images as a frame's targets, without the readback buffers.
        let t = Self::make_targets(device, k);
        Background {
            color: t.color,
            depth_out: t.depth_out,
            ids: t.ids,
            depth_texture: t.depth_texture,
            views: t.views,
            depth: t.depth,
            camera,
            lighting,
            intrinsics: k,
            drawn,
        }
    }

    /// Changes the output image size and intrinsics (reallocates the targets).
    pub fn set_intrinsics(&mut self, k: Intrinsics) -> SimResult<()> {
        k.validate().map_err(|e| SimError::Render(e.to_string()))?;
        check_size(&self.gpu.device, &k)?;
        if k.width != self.targets.intrinsics.width || k.height != self.targets.intrinsics.height {
            self.targets = Self::make_targets(&self.gpu.device, k);
        }
        self.targets.intrinsics = k;
        Ok(())
    }

    /// The intrinsics images are rendered with.
    pub fn intrinsics(&self) -> Intrinsics {
        self.targets.intrinsics
    }

    /// The adapter in use.
    pub fn adapter(&self) -> &AdapterDescription {
        &self.gpu.adapter
    }

    /// Sets the lighting.
    pub fn set_lighting(&mut self, lighting: Lighting) {
        self.lighting = lighting;
    }

    /// Turns compositing on (the default) or off. On, the instances that stand still are drawn
    /// once into a background per camera pose, and each frame copies it and draws only what
    /// moved since; off, every frame draws everything. Both give the same images, pixel for
    /// pixel (`tests/tests/e2e/render_truth.rs` compares them over a whole episode). On a
    /// backend that cannot copy a depth texture (see [`composites`]) it stays off.
    pub fn set_compositing(&mut self, on: bool) {
        self.composite = on && composites(&self.gpu.adapter);
        if !on {
            self.background = None;
        }
    }

    /// Whether frames are composited (on unless turned off or the backend cannot, see
    /// [`composites`]).
    pub fn composites(&self) -> bool {
        self.composite
    }

    /// How often frames reused the background.
    pub fn composite_stats(&self) -> CompositeStats {
        self.stats
    }

    fn upload_mesh(&mut self, mesh: &TriMesh) -> usize {
        use wgpu::util::DeviceExt;
        let (v, i) = mesh_bytes(mesh);
        let device = &self.gpu.device;
        let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("vertices"),
            contents: &v,
            usage: wgpu::BufferUsages::VERTEX,
        });
        let indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("indices"),
            contents: &i,
            usage: wgpu::BufferUsages::INDEX,
        });
        self.meshes.push(GpuMesh {
            vertices,
            indices,
            index_count: (mesh.indices.len() * 3) as u32,
        });
        self.meshes.len() - 1
    }

    /// Forgets all uploaded geometry, so the renderer can draw a different world (the next
    /// episode) without creating a new device.
    pub fn clear_geometry(&mut self) {
        // Mesh 0 is the unit cube every analytic primitive is drawn on: it stays.
        self.meshes.truncate(1);
        self.items.clear();
        self.synced = 0;
        self.background = None;
        self.history.clear();
        self.stats = CompositeStats::default();
    }

    /// Uploads the geometry of instances the renderer has not seen yet (all of them the first
    /// time). Called by [`Renderer::render`]; geometry of known instances is never re-uploaded.
    pub fn sync(&mut self, world: &SimWorld) {
        let instances = world.instances();
        for (index, inst) in instances.iter().enumerate().skip(self.synced) {
            match &inst.shape {
                Shape::Compound(parts) => {
                    for (pose, shape) in parts {
                        self.push_item(index, Some(*pose), shape);
                    }
                }
                shape => self.push_item(index, None, shape),
            }
        }
        self.synced = instances.len();
    }

    fn push_item(&mut self, instance: usize, local: Option<Pose>, shape: &Shape) {
        let item = |mesh, bounds| DrawItem {
            instance,
            local,
            mesh,
            kind: 0,
            params: [0.0; 4],
            half_height: 0.0,
            bounds,
        };
        let it = match shape {
            Shape::Cuboid { half } => {
                item(self.upload_mesh(&TriMesh::cuboid(*half)), (-*half, *half))
            }
            Shape::Mesh(m) => {
                let lo = m.positions.iter().copied().fold(Vec3::INFINITY, Vec3::min);
                let hi = m
                    .positions
                    .iter()
                    .copied()
                    .fold(Vec3::NEG_INFINITY, Vec3::max);
                item(self.upload_mesh(m), (lo, hi))
            }
            Shape::Sphere { radius } => {
                analytic(instance, local, 1, Vec3::splat(*radius), *radius, 0.0)
            }
            Shape::Cylinder {
                radius,
                half_height,
            } => analytic(
                instance,
                local,
                2,
                Vec3::new(*radius, *radius, *half_height),
                *radius,
                *half_height,
            ),
            Shape::Capsule {
                radius,
                half_height,
            } => analytic(
                instance,
                local,
                3,
                Vec3::new(*radius, *radius, *half_height),
                *radius,
                *half_height,
            ),
            // Nested compounds are refused when the collider is built; draw nothing for them.
            Shape::Compound(_) => return,
        };
        self.items.push(it);
    }

    /// The projection from the optical frame to wgpu clip space for intrinsics `k`.
    ///
    /// Pixel index i has its centre at u = i (OpenCV), which is framebuffer x = i + 0.5.
    pub fn projection(k: &Intrinsics) -> Mat4 {
        let (w, h) = (k.width as f32, k.height as f32);
        let (n, f) = (CLIP_NEAR, CLIP_FAR);
        Mat4::from_cols(
            glam::Vec4::new(2.0 * k.fx / w, 0.0, 0.0, 0.0),
            glam::Vec4::new(0.0, -2.0 * k.fy / h, 0.0, 0.0),
            glam::Vec4::new(
                2.0 * (k.cx + 0.5) / w - 1.0,
                1.0 - 2.0 * (k.cy + 0.5) / h,
                f / (f - n),
                1.0,
            ),
            glam::Vec4::new(0.0, 0.0, -f * n / (f - n), 0.0),
        )
    }

    /// Renders the world as seen from `world_from_camera` (optical frame) and reads all three
    /// images back.
    pub fn render(
        &mut self,
        world: &SimWorld,
        world_from_camera: &Pose,
    ) -> SimResult<RenderOutput> {
        let mut out = RenderOutput::default();
        self.render_into(world, world_from_camera, &mut out)?;
        Ok(out)
    }

    /// Like [`Renderer::render`], but reuses the buffers of `out` (no allocation after the first
    /// frame), for streaming consumers.
    pub fn render_into(
        &mut self,
        world: &SimWorld,
        world_from_camera: &Pose,
        out: &mut RenderOutput,
    ) -> SimResult<()> {
        if self.draw(world, world_from_camera)? {
            out.clone_from(&self.ideal);
        } else {
            // Drawn whole and not kept: read straight into `out`.
            let region = self.whole();
            Self::read_back(&self.gpu, &self.targets, region, out)?;
        }
        Ok(())
    }

    /// Like [`Renderer::render`], but lends the renderer's own copy of the images (valid until
    /// the next frame), for a consumer that reads them once (the sensor model) and would
    /// otherwise copy them.
    pub fn render_view(
        &mut self,
        world: &SimWorld,
        world_from_camera: &Pose,
    ) -> SimResult<&RenderOutput> {
        if !self.draw(world, world_from_camera)? {
            let region = self.whole();
            Self::read_back(&self.gpu, &self.targets, region, &mut self.ideal)?;
        }
        Ok(&self.ideal)
    }

    /// The whole image as a region.
    fn whole(&self) -> Rect {
        let k = self.targets.intrinsics;
        Rect {
            x: 0,
            y: 0,
            w: k.width,
            h: k.height,
        }
    }

    /// Draws a frame. Composited, it also reads back the pixels that can have changed into
    /// [`Self::ideal`] and returns true; drawn whole (compositing off), it leaves the images in
    /// the readback buffers for the caller to read and returns false.
    fn draw(&mut self, world: &SimWorld, world_from_camera: &Pose) -> SimResult<bool> {
        self.sync(world);
        let poses: Vec<Pose> = world
            .instances()
            .iter()
            .map(|i| world.pose(i.id).unwrap_or_default())
            .collect();
        self.write_frame(world, &poses, world_from_camera);
        let plan = self.plan_frame(&poses, world_from_camera);
        let region = match plan {
            Plan::Reuse(r) => r,
            Plan::Full | Plan::Rebuild => self.whole(),
        };
        if plan == Plan::Full {
            self.encode_and_submit(plan, region);
            return Ok(false);
        }
        if !region.is_empty() {
            self.encode_and_submit(plan, region);
            Self::read_back(&self.gpu, &self.targets, region, &mut self.ideal)?;
        }
        Ok(true)
    }

    /// Updates each instance's stillness and decides how this frame is drawn.
    fn plan_frame(&mut self, poses: &[Pose], camera: &Pose) -> Plan {
        self.history.truncate(poses.len());
        for (i, pose) in poses.iter().enumerate() {
            match self.history.get_mut(i) {
                Some((last, still)) if last == pose => *still = still.saturating_add(1),
                Some(h) => *h = (*pose, 0),
                // First seen: taken as still, so the first frame draws it into the background.
                None => self.history.push((*pose, STILL_FRAMES)),
            }
        }
        if !self.composite {
            self.stats.full += 1;
            return Plan::Full;
        }
        let reusable = self.background.as_ref().is_some_and(|b| {
            b.camera == *camera
                && b.lighting == self.lighting
                && b.intrinsics == self.targets.intrinsics
                && b.drawn.len() <= poses.len()
                && b.drawn
                    .iter()
                    .zip(poses)
                    .all(|(d, p)| d.is_none_or(|d| d == *p))
        });
        if reusable {
            self.stats.reused += 1;
            let now = self.dynamic_rect();
            let region = now.union(self.last_dynamic);
            self.last_dynamic = now;
            self.stats.reused_pixels += region.w as u64 * region.h as u64;
            let k = self.targets.intrinsics;
            self.stats.reused_image_pixels += k.width as u64 * k.height as u64;
            return Plan::Reuse(region);
        }
        let drawn = self
            .history
            .iter()
            .map(|(pose, still)| (*still >= STILL_FRAMES).then_some(*pose))
            .collect();
        let k = self.targets.intrinsics;
        match self.background.as_mut() {
            // Same size: keep the textures, replace what they hold.
            Some(b) if b.intrinsics == k => {
                b.camera = *camera;
                b.lighting = self.lighting;
                b.drawn = drawn;
            }
            _ => {
                self.background = Some(Self::make_background(
                    &self.gpu.device,
                    k,
                    *camera,
                    self.lighting,
                    drawn,
                ));
            }
        }
        self.stats.rebuilt += 1;
        self.last_dynamic = self.dynamic_rect();
        Plan::Rebuild
    }

    /// The pixels the items outside the background can cover in this frame.
    fn dynamic_rect(&self) -> Rect {
        let Some(b) = &self.background else {
            return Rect::EMPTY;
        };
        self.items
            .iter()
            .zip(&self.item_rects)
            .filter(|(item, _)| !b.drawn.get(item.instance).is_some_and(|d| d.is_some()))
            .fold(Rect::EMPTY, |acc, (_, r)| acc.union(*r))
    }

    fn write_frame(&mut self, world: &SimWorld, poses: &[Pose], world_from_camera: &Pose) {
        let cam = dpose(world_from_camera);
        let cam_from_world = cam.inverse();
        self.raw.clear();
        let instances = world.instances();
        let body_poses: Vec<DMat4> = poses.iter().map(dpose).collect();
        self.item_rects.clear();
        let k = self.targets.intrinsics;
        for item in &self.items {
            let inst = &instances[item.instance];
            let body = body_poses[item.instance];
            let world_from_part = match &item.local {
                Some(local) => body * dpose(local),
                None => body,
            };
            let m = cam_from_world * world_from_part;
            self.item_rects.push(screen_rect(&k, &m, item.bounds));
            let cam_local = m.inverse().transform_point3(DVec3::ZERO);
            let c = inst.colour;
            self.raw.push(InstanceRaw {
                cam_from_local: m.as_mat4().to_cols_array_2d(),
                colour: [c[0], c[1], c[2], 1.0],
                params: item.params,
                cam_local: [
                    cam_local.x as f32,
                    cam_local.y as f32,
                    cam_local.z as f32,
                    item.half_height,
                ],
                kind_id: [item.kind, inst.id.0],
                _pad: [0; 2],
            });
        }
        if self.raw.len() > self.instance_capacity {
            self.instance_capacity = self.raw.len().next_power_of_two();
            self.instances = Self::instance_buffer(&self.gpu.device, self.instance_capacity);
        }
        let light =
            (world_from_camera.rotation.inverse() * self.lighting.towards_light).normalize();
        let globals = Globals {
            proj: Self::projection(&self.targets.intrinsics).to_cols_array_2d(),
            light: [light.x, light.y, light.z, 0.0],
            shade: [self.lighting.ambient, self.lighting.diffuse, 0.0, 0.0],
        };
        let q = &self.gpu.queue;
        q.write_buffer(&self.globals, 0, bytemuck::bytes_of(&globals));
        q.write_buffer(&self.instances, 0, bytemuck::cast_slice(&self.raw));
    }

    /// One render pass into `views` and `depth` (cleared first, or loaded; the depth kept after
    /// the pass only when `store_depth`), drawing the items
    /// whose instance `draw` accepts: meshes first (early depth test applies), then the analytic
    /// shapes, each in the order of `items`, as a full frame draws them.
    fn pass(
        &self,
        enc: &mut wgpu::CommandEncoder,
        views: [&wgpu::TextureView; 3],
        depth: &wgpu::TextureView,
        clear: bool,
        store_depth: bool,
        draw: impl Fn(usize) -> bool,
    ) {
        let attachment = |c: wgpu::Color, view| {
            Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: if clear {
                        wgpu::LoadOp::Clear(c)
                    } else {
                        wgpu::LoadOp::Load
                    },
                    store: wgpu::StoreOp::Store,
                },
            })
        };
        let bg = wgpu::Color {
            r: BACKGROUND[0],
            g: BACKGROUND[1],
            b: BACKGROUND[2],
            a: 1.0,
        };
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("rgbd"),
            color_attachments: &[
                attachment(bg, views[0]),
                attachment(wgpu::Color::TRANSPARENT, views[1]),
                attachment(wgpu::Color::TRANSPARENT, views[2]),
            ],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: depth,
                depth_ops: Some(wgpu::Operations {
                    load: if clear {
                        wgpu::LoadOp::Clear(1.0)
                    } else {
                        wgpu::LoadOp::Load
                    },
                    store: if store_depth {
                        wgpu::StoreOp::Store
                    } else {
                        wgpu::StoreOp::Discard
                    },
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, &self.bind_group, &[]);
        let stride = std::mem::size_of::<InstanceRaw>() as u64;
        for analytic in [false, true] {
            pass.set_pipeline(if analytic {
                &self.analytic_pipeline
            } else {
                &self.mesh_pipeline
            });
            for (k, item) in self.items.iter().enumerate().take(self.raw.len()) {
                if (item.kind != 0) != analytic || !draw(item.instance) {
                    continue;
                }
                let mesh = &self.meshes[item.mesh];
                pass.set_vertex_buffer(0, mesh.vertices.slice(..));
                pass.set_vertex_buffer(
                    1,
                    self.instances
                        .slice(k as u64 * stride..(k as u64 + 1) * stride),
                );
                pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..mesh.index_count, 0, 0..1);
            }
        }
    }

    /// Draws the frame as `plan` says and copies `region` of its images to the readback buffers
    /// (rows `bytes_per_row(region)` apart).
    fn encode_and_submit(&mut self, plan: Plan, region: Rect) {
        let t = &self.targets;
        let mut enc = self
            .gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("frame"),
            });
        let size = wgpu::Extent3d {
            width: t.intrinsics.width,
            height: t.intrinsics.height,
            depth_or_array_layers: 1,
        };
        let frame_views = [&t.views[0], &t.views[1], &t.views[2]];
        let origin = wgpu::Origin3d {
            x: region.x,
            y: region.y,
            z: 0,
        };
        let region_size = wgpu::Extent3d {
            width: region.w,
            height: region.h,
            depth_or_array_layers: 1,
        };
        let at = |texture| wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: 0,
            origin,
            aspect: wgpu::TextureAspect::All,
        };
        match (plan, &self.background) {
            (Plan::Rebuild | Plan::Reuse(_), Some(b)) => {
                let in_background = |i: usize| b.drawn.get(i).is_some_and(|d| d.is_some());
                if plan == Plan::Rebuild {
                    let views = [&b.views[0], &b.views[1], &b.views[2]];
                    self.pass(&mut enc, views, &b.depth, true, true, in_background);
                }
                // Outside `region` the targets already hold the background: only the pixels the
                // moving instances covered last frame or can cover now are restored. Depth
                // textures are copied whole (a depth copy must be).
                for (from, to) in [
                    (&b.color, &t.color),
                    (&b.depth_out, &t.depth_out),
                    (&b.ids, &t.ids),
                ] {
                    enc.copy_texture_to_texture(at(from), at(to), region_size);
                }
                enc.copy_texture_to_texture(
                    b.depth_texture.as_image_copy(),
                    t.depth_texture.as_image_copy(),
                    size,
                );
                self.pass(&mut enc, frame_views, &t.depth, false, false, |i| {
                    !in_background(i)
                });
            }
            _ => self.pass(&mut enc, frame_views, &t.depth, true, false, |_| true),
        }
        for (tex, buf) in [&t.color, &t.depth_out, &t.ids]
            .into_iter()
            .zip(&t.readback)
        {
            enc.copy_texture_to_buffer(
                at(tex),
                wgpu::TexelCopyBufferInfo {
                    buffer: buf,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(bytes_per_row(region)),
                        rows_per_image: None,
                    },
                },
                region_size,
            );
        }
        self.gpu.queue.submit([enc.finish()]);
    }

    /// Maps the readback buffers of `t` and writes `region` of them into `out` (resized to the
    /// image first; outside `region` it keeps what it held).
    fn read_back(gpu: &Gpu, t: &Targets, region: Rect, out: &mut RenderOutput) -> SimResult<()> {
        let (w, h) = (t.intrinsics.width as usize, t.intrinsics.height as usize);
        for buf in &t.readback {
            buf.slice(..).map_async(wgpu::MapMode::Read, |_| {});
        }
        gpu.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| SimError::Render(format!("device poll failed: {e}")))?;
        out.width = w as u32;
        out.height = h as u32;
        out.color.resize(w * h * 3, 0);
        out.depth.resize(w * h, 0.0);
        out.ids.resize(w * h, 0);
        let row = bytes_per_row(region) as usize;
        let (x0, rw) = (region.x as usize, region.w as usize);
        {
            let maps: Vec<_> = t
                .readback
                .iter()
                .map(|b| b.slice(..).get_mapped_range())
                .collect::<Result<_, _>>()
                .map_err(|e| SimError::Render(format!("readback failed: {e}")))?;
            for r in 0..region.h as usize {
                let y = region.y as usize + r;
                let src = &maps[0][r * row..r * row + rw * 4];
                let dst = &mut out.color[(y * w + x0) * 3..(y * w + x0 + rw) * 3];
                for (d, s) in dst.chunks_exact_mut(3).zip(src.chunks_exact(4)) {
                    d.copy_from_slice(&s[..3]);
                }
                // Depth was written as the bits of an f32 (GL cannot render to float targets).
                let d: &[f32] = bytemuck::cast_slice(&maps[1][r * row..r * row + rw * 4]);
                out.depth[y * w + x0..y * w + x0 + rw].copy_from_slice(d);
                let i: &[u32] = bytemuck::cast_slice(&maps[2][r * row..r * row + rw * 4]);
                out.ids[y * w + x0..y * w + x0 + rw].copy_from_slice(i);
            }
        }
        for buf in &t.readback {
            buf.unmap();
        }
        Ok(())
    }
}

/// Whether frames can be composited on `adapter`: compositing copies the background's
/// depth-test buffer into the frame's, and wgpu's OpenGL backend (30.0) copies textures by
/// attaching the source as a colour attachment, which a depth texture cannot be. Composited
/// frames on it came out wrong (Mesa llvmpipe: the standing instances missing), so there every
/// frame is drawn whole. Vulkan, Metal and DX12 copy depth textures as WebGPU specifies.
pub(super) fn composites(adapter: &AdapterDescription) -> bool {
    !adapter.backend.eq_ignore_ascii_case("gl")
}

/// Bytes between rows of `region` in a readback buffer (wgpu's copy alignment).
fn bytes_per_row(region: Rect) -> u32 {
    (region.w * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT
}

/// The pixels an item can cover: the projection of the corners of its box `bounds` (in its own
/// frame, `cam_from_part` taking it to the optical frame), a pixel wider on every side, clipped
/// to the image; the whole image when a corner is not in front of the camera. (The projection of
/// a convex body in front of the camera lies within that of its corners.)
fn screen_rect(k: &Intrinsics, cam_from_part: &DMat4, (lo, hi): (Vec3, Vec3)) -> Rect {
    let whole = Rect {
        x: 0,
        y: 0,
        w: k.width,
        h: k.height,
    };
    let (mut u0, mut v0, mut u1, mut v1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for c in 0..8 {
        let corner = DVec3::new(
            if c & 1 == 0 { lo.x } else { hi.x } as f64,
            if c & 2 == 0 { lo.y } else { hi.y } as f64,
            if c & 4 == 0 { lo.z } else { hi.z } as f64,
        );
        let p = cam_from_part.transform_point3(corner);
        // Also a NaN pose: draw-anywhere.
        if p.z.partial_cmp(&(CLIP_NEAR as f64)) != Some(std::cmp::Ordering::Greater) {
            return whole;
        }
        let (u, v) = (
            k.fx as f64 * p.x / p.z + k.cx as f64,
            k.fy as f64 * p.y / p.z + k.cy as f64,
        );
        u0 = u0.min(u);
        u1 = u1.max(u);
        v0 = v0.min(v);
        v1 = v1.max(v);
    }
    // Pixel i spans u in [i − ½, i + ½); one more pixel each way for rounding.
    let clamp = |x: f64, n: u32| x.clamp(0.0, n as f64) as u32;
    let (x0, x1) = (
        clamp((u0 - 0.5).floor() - 1.0, k.width),
        clamp((u1 + 0.5).ceil() + 2.0, k.width),
    );
    let (y0, y1) = (
        clamp((v0 - 0.5).floor() - 1.0, k.height),
        clamp((v1 + 0.5).ceil() + 2.0, k.height),
    );
    if x1 <= x0 || y1 <= y0 {
        return Rect::EMPTY;
    }
    Rect {
        x: x0,
        y: y0,
        w: x1 - x0,
        h: y1 - y0,
    }
}

/// How one frame is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Plan {
    /// Everything, on cleared targets.
    Full,
    /// The still instances into the background first, then as [`Plan::Reuse`].
    Rebuild,
    /// The background copied into the targets where the moving instances were or can be (the
    /// region), the moving instances drawn over it, the region read back.
    Reuse(Rect),
}

/// Refuses image sizes the device cannot render to (instead of a wgpu validation panic).
fn check_size(device: &wgpu::Device, k: &Intrinsics) -> SimResult<()> {
    let max = device.limits().max_texture_dimension_2d;
    if k.width > max || k.height > max {
        return Err(SimError::Render(format!(
            "image size {}x{} exceeds this adapter's largest texture side, {max} pixels",
            k.width, k.height
        )));
    }
    Ok(())
}

fn analytic(
    instance: usize,
    local: Option<Pose>,
    kind: u32,
    half: Vec3,
    radius: f32,
    half_height: f32,
) -> DrawItem {
    let h = half * PROXY_MARGIN;
    DrawItem {
        instance,
        local,
        mesh: 0,
        kind,
        params: [h.x, h.y, h.z, radius],
        half_height,
        bounds: (-h, h),
    }
}

fn dpose(p: &Pose) -> DMat4 {
    DMat4::from_rotation_translation(p.rotation.as_dquat().normalize(), p.translation.as_dvec3())
}
