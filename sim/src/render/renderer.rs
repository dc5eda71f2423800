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
    depth: wgpu::TextureView,
    views: [wgpu::TextureView; 3],
    readback: [wgpu::Buffer; 3],
    padded_row: u32,
}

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
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            })
        };
        let color = tex("color", COLOR_FORMAT);
        let depth_out = tex("linear depth", U32_FORMAT);
        let ids = tex("ids", U32_FORMAT);
        let depth = tex("depth test", DEPTH_FORMAT).create_view(&Default::default());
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
            depth,
            views,
            readback,
            padded_row,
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
        let item = |mesh, kind, params, half_height| DrawItem {
            instance,
            local,
            mesh,
            kind,
            params,
            half_height,
        };
        let it = match shape {
            Shape::Cuboid { half } => {
                item(self.upload_mesh(&TriMesh::cuboid(*half)), 0, [0.0; 4], 0.0)
            }
            Shape::Mesh(m) => item(self.upload_mesh(m), 0, [0.0; 4], 0.0),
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
        self.sync(world);
        self.write_frame(world, world_from_camera);
        self.encode_and_submit();
        self.read_back_into(out)
    }

    fn write_frame(&mut self, world: &SimWorld, world_from_camera: &Pose) {
        let cam = dpose(world_from_camera);
        let cam_from_world = cam.inverse();
        self.raw.clear();
        let instances = world.instances();
        let body_poses: Vec<DMat4> = instances
            .iter()
            .map(|i| dpose(&world.pose(i.id).unwrap_or_default()))
            .collect();
        for item in &self.items {
            let inst = &instances[item.instance];
            let body = body_poses[item.instance];
            let world_from_part = match &item.local {
                Some(local) => body * dpose(local),
                None => body,
            };
            let m = cam_from_world * world_from_part;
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

    fn encode_and_submit(&mut self) {
        let t = &self.targets;
        let mut enc = self
            .gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("frame"),
            });
        {
            fn clear(
                c: wgpu::Color,
                view: &wgpu::TextureView,
            ) -> Option<wgpu::RenderPassColorAttachment<'_>> {
                Some(wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(c),
                        store: wgpu::StoreOp::Store,
                    },
                })
            }
            let bg = wgpu::Color {
                r: BACKGROUND[0],
                g: BACKGROUND[1],
                b: BACKGROUND[2],
                a: 1.0,
            };
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("rgbd"),
                color_attachments: &[
                    clear(bg, &t.views[0]),
                    clear(wgpu::Color::TRANSPARENT, &t.views[1]),
                    clear(wgpu::Color::TRANSPARENT, &t.views[2]),
                ],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &t.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.bind_group, &[]);
            let stride = std::mem::size_of::<InstanceRaw>() as u64;
            // Meshes first (early depth test applies), then the analytic shapes.
            for analytic in [false, true] {
                pass.set_pipeline(if analytic {
                    &self.analytic_pipeline
                } else {
                    &self.mesh_pipeline
                });
                for (k, item) in self.items.iter().enumerate().take(self.raw.len()) {
                    if (item.kind != 0) != analytic {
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
        let size = wgpu::Extent3d {
            width: t.intrinsics.width,
            height: t.intrinsics.height,
            depth_or_array_layers: 1,
        };
        for (tex, buf) in [&t.color, &t.depth_out, &t.ids]
            .into_iter()
            .zip(&t.readback)
        {
            enc.copy_texture_to_buffer(
                tex.as_image_copy(),
                wgpu::TexelCopyBufferInfo {
                    buffer: buf,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(t.padded_row),
                        rows_per_image: None,
                    },
                },
                size,
            );
        }
        self.gpu.queue.submit([enc.finish()]);
    }

    fn read_back_into(&mut self, out: &mut RenderOutput) -> SimResult<()> {
        let t = &self.targets;
        let (w, h) = (t.intrinsics.width as usize, t.intrinsics.height as usize);
        for buf in &t.readback {
            buf.slice(..).map_async(wgpu::MapMode::Read, |_| {});
        }
        self.gpu
            .device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| SimError::Render(format!("device poll failed: {e}")))?;
        out.width = w as u32;
        out.height = h as u32;
        out.color.resize(w * h * 3, 0);
        out.depth.clear();
        out.ids.clear();
        let row = t.padded_row as usize;
        {
            let maps: Vec<_> = t
                .readback
                .iter()
                .map(|b| b.slice(..).get_mapped_range())
                .collect::<Result<_, _>>()
                .map_err(|e| SimError::Render(format!("readback failed: {e}")))?;
            for (y, dst) in out.color.chunks_exact_mut(w * 3).enumerate() {
                let src = &maps[0][y * row..y * row + w * 4];
                for (d, s) in dst.chunks_exact_mut(3).zip(src.chunks_exact(4)) {
                    d.copy_from_slice(&s[..3]);
                }
                // Depth was written as the bits of an f32 (GL cannot render to float targets).
                let d: &[f32] = bytemuck::cast_slice(&maps[1][y * row..y * row + w * 4]);
                out.depth.extend_from_slice(d);
                let i: &[u32] = bytemuck::cast_slice(&maps[2][y * row..y * row + w * 4]);
                out.ids.extend_from_slice(i);
            }
        }
        for buf in &t.readback {
            buf.unmap();
        }
        Ok(())
    }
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
    }
}

fn dpose(p: &Pose) -> DMat4 {
    DMat4::from_rotation_translation(p.rotation.as_dquat().normalize(), p.translation.as_dvec3())
}
