//! Object shapes as written in the object library, and their collision shapes.
//!
//! Every shape is expressed in the object's body frame with its centre at the origin and, for
//! the round shapes, its axis along body z (upright on the table when the body is not rotated).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::Vec3;
use rapier3d::prelude::{ColliderBuilder, SharedShape};
use serde::{Deserialize, Serialize};

use crate::error::{SimError, SimResult};
use crate::mesh::TriMesh;
use stovsg_core::Pose;

/// A shape as written in TOML: `shape = { type = "cylinder", radius = 0.04, height = 0.1 }`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ShapeSpec {
    /// A box with full extents `size = [x, y, z]` (m).
    Box {
        /// Full extents along body x, y, z (m).
        size: [f32; 3],
    },
    /// A solid cylinder along body z.
    Cylinder {
        /// Radius (m).
        radius: f32,
        /// Full height (m).
        height: f32,
    },
    /// A sphere.
    Sphere {
        /// Radius (m).
        radius: f32,
    },
    /// A capsule along body z; `height` is the full length from tip to tip (≥ 2·radius).
    Capsule {
        /// Radius (m).
        radius: f32,
        /// Full length, tip to tip (m).
        height: f32,
    },
    /// A hollow round container (a bowl): a floor disc and a ring of `segments` wall slabs, open at
    /// the top, so objects can be placed inside it.
    Bowl {
        /// Outer radius (m).
        radius: f32,
        /// Full height, floor bottom to rim (m).
        height: f32,
        /// Wall thickness (m), default 6 mm.
        #[serde(default = "default_wall")]
        wall: f32,
        /// Floor thickness (m), default 6 mm.
        #[serde(default = "default_wall")]
        floor: f32,
        /// Wall slabs around the rim (default 12, at least 6).
        #[serde(default = "default_segments")]
        segments: u32,
    },
    /// A hollow box open at the top (a crate, a cupped hand): a floor and four walls.
    OpenBox {
        /// Outer extents along body x, y, z (m).
        size: [f32; 3],
        /// Wall thickness (m), default 6 mm.
        #[serde(default = "default_wall")]
        wall: f32,
        /// Floor thickness (m), default 6 mm.
        #[serde(default = "default_wall")]
        floor: f32,
    },
    /// A triangle mesh from an STL or OBJ file, in metres unless scaled, re-centred on its bounding
    /// box. Dynamic and kinematic bodies collide with the mesh's convex hull, fixed bodies with the
    /// mesh itself.
    Mesh {
        /// Path of the `.stl` or `.obj` file, relative to the file that names it.
        path: PathBuf,
        /// Scale applied to the file's coordinates, per axis (default 1).
        #[serde(default = "unit_scale")]
        scale: [f32; 3],
    },
}

fn default_wall() -> f32 {
    0.006
}

fn default_segments() -> u32 {
    12
}

fn unit_scale() -> [f32; 3] {
    [1.0; 3]
}

/// A validated shape, ready for physics and rendering (meshes loaded).
#[derive(Clone, Debug)]
pub enum Shape {
    /// Box with half extents (m).
    Cuboid {
        /// Half extents (m).
        half: Vec3,
    },
    /// Cylinder along z.
    Cylinder {
        /// Radius (m).
        radius: f32,
        /// Half height (m).
        half_height: f32,
    },
    /// Sphere.
    Sphere {
        /// Radius (m).
        radius: f32,
    },
    /// Capsule along z.
    Capsule {
        /// Radius (m).
        radius: f32,
        /// Half of the full tip-to-tip length (m).
        half_height: f32,
    },
    /// Triangle mesh centred on its bounding box.
    Mesh(Arc<TriMesh>),
    /// Several of the shapes above, each at a pose in the body frame (robot links). Parts must not
    /// be compounds themselves.
    Compound(Vec<(Pose, Shape)>),
}

fn positive(file: &Path, field: &str, v: f32) -> SimResult<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(SimError::invalid(
            file,
            field,
            format!("must be a finite length > 0 m, got {v}"),
        ))
    }
}

/// The open interior of a container (a bowl or an open box), in the body frame: what "inside it"
/// means for ground truth.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interior {
    /// The horizontal section.
    pub section: Section,
    /// Height of the floor's top face (m, body frame).
    pub floor: f32,
    /// Height of the rim (m, body frame).
    pub rim: f32,
}

/// The horizontal section of an [`Interior`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Section {
    /// A disc of this radius about the body z axis (m).
    Round {
        /// Inner radius (m).
        radius: f32,
    },
    /// A rectangle of these half extents along body x and y (m).
    Rect {
        /// Inner half extents (m).
        half: [f32; 2],
    },
}

impl Interior {
    /// Whether `p` (body frame) lies inside.
    pub fn contains(&self, p: Vec3) -> bool {
        let across = match self.section {
            Section::Round { radius } => p.x.hypot(p.y) <= radius,
            Section::Rect { half } => p.x.abs() <= half[0] && p.y.abs() <= half[1],
        };
        across && p.z >= self.floor && p.z <= self.rim
    }
}

impl ShapeSpec {
    /// The interior of a container shape (bowls and open boxes), none for solids. Only meaningful
    /// for a spec that [`ShapeSpec::resolve`] accepts.
    pub fn interior(&self) -> Option<Interior> {
        match *self {
            ShapeSpec::Bowl {
                radius,
                height,
                wall,
                floor,
                ..
            } => Some(Interior {
                section: Section::Round {
                    radius: radius - wall,
                },
                floor: -height / 2.0 + floor,
                rim: height / 2.0,
            }),
            ShapeSpec::OpenBox { size, wall, floor } => Some(Interior {
                section: Section::Rect {
                    half: [size[0] / 2.0 - wall, size[1] / 2.0 - wall],
                },
                floor: -size[2] / 2.0 + floor,
                rim: size[2] / 2.0,
            }),
            _ => None,
        }
    }

    /// Validates the spec and loads any mesh. `file` is the file that holds the spec (mesh paths
    /// are relative to its folder) and `field` the spec's dotted path in it, for error messages.
    pub fn resolve(&self, file: &Path, field: &str) -> SimResult<Shape> {
        match self {
            ShapeSpec::Box { size } => {
                for (k, v) in size.iter().enumerate() {
                    positive(file, &format!("{field}.size[{k}]"), *v)?;
                }
                Ok(Shape::Cuboid {
                    half: Vec3::from(*size) / 2.0,
                })
            }
            ShapeSpec::Cylinder { radius, height } => {
                positive(file, &format!("{field}.radius"), *radius)?;
                positive(file, &format!("{field}.height"), *height)?;
                Ok(Shape::Cylinder {
                    radius: *radius,
                    half_height: height / 2.0,
                })
            }
            ShapeSpec::Sphere { radius } => {
                positive(file, &format!("{field}.radius"), *radius)?;
                Ok(Shape::Sphere { radius: *radius })
            }
            ShapeSpec::Capsule { radius, height } => {
                positive(file, &format!("{field}.radius"), *radius)?;
                positive(file, &format!("{field}.height"), *height)?;
                if *height < 2.0 * radius {
                    return Err(SimError::invalid(
                        file,
                        format!("{field}.height"),
                        format!(
                            "a capsule's full height {height} m must be at least twice its radius {radius} m"
                        ),
                    ));
                }
                Ok(Shape::Capsule {
                    radius: *radius,
                    half_height: height / 2.0,
                })
            }
            ShapeSpec::Bowl {
                radius,
                height,
                wall,
                floor,
                segments,
            } => {
                for (name, v) in [
                    ("radius", radius),
                    ("height", height),
                    ("wall", wall),
                    ("floor", floor),
                ] {
                    positive(file, &format!("{field}.{name}"), *v)?;
                }
                if *wall >= 0.5 * radius || *floor >= 0.5 * height || *segments < 6 {
                    return Err(SimError::invalid(
                        file,
                        field,
                        format!(
                            "a bowl needs wall < radius/2, floor < height/2 and segments ≥ 6 \
                             (got wall {wall}, floor {floor}, segments {segments})"
                        ),
                    ));
                }
                Ok(Shape::hollow_cylinder(
                    *radius, *height, *wall, *floor, *segments,
                ))
            }
            ShapeSpec::OpenBox { size, wall, floor } => {
                for (k, v) in size.iter().enumerate() {
                    positive(file, &format!("{field}.size[{k}]"), *v)?;
                }
                positive(file, &format!("{field}.wall"), *wall)?;
                positive(file, &format!("{field}.floor"), *floor)?;
                if 2.0 * wall >= size[0].min(size[1]) || *floor >= size[2] {
                    return Err(SimError::invalid(
                        file,
                        field,
                        format!(
                            "an open box needs 2·wall < its width and floor < its height \
                             (got wall {wall}, floor {floor}, size {size:?})"
                        ),
                    ));
                }
                Ok(Shape::open_box(Vec3::from(*size), *wall, *floor))
            }
            ShapeSpec::Mesh { path, scale } => {
                for (k, v) in scale.iter().enumerate() {
                    positive(file, &format!("{field}.scale[{k}]"), *v)?;
                }
                let base = file.parent().unwrap_or(Path::new("."));
                let full = base.join(path);
                let mesh =
                    TriMesh::load(&full, Vec3::from(*scale)).map_err(|message| SimError::Mesh {
                        file: file.to_path_buf(),
                        field: format!("{field}.path"),
                        mesh: full.clone(),
                        message,
                    })?;
                Ok(Shape::Mesh(Arc::new(mesh.centred())))
            }
        }
    }
}

impl Shape {
    /// A bowl: floor disc plus `segments` wall slabs on a ring, centred on its bounding box.
    pub fn hollow_cylinder(
        radius: f32,
        height: f32,
        wall: f32,
        floor: f32,
        segments: u32,
    ) -> Shape {
        let half_h = height / 2.0;
        let mut parts = vec![(
            Pose::new(
                Vec3::new(0.0, 0.0, -half_h + floor / 2.0),
                glam::Quat::IDENTITY,
            ),
            Shape::Cylinder {
                radius: radius - wall / 2.0,
                half_height: floor / 2.0,
            },
        )];
        let ring = radius - wall / 2.0;
        let step = std::f32::consts::TAU / segments as f32;
        // Each slab spans its sector's chord on the outer radius, so neighbours close the ring.
        let half_len = radius * (step / 2.0).tan();
        for k in 0..segments {
            let a = k as f32 * step;
            parts.push((
                Pose::new(
                    Vec3::new(ring * a.cos(), ring * a.sin(), 0.0),
                    glam::Quat::from_rotation_z(a),
                ),
                Shape::Cuboid {
                    half: Vec3::new(wall / 2.0, half_len, half_h),
                },
            ));
        }
        Shape::Compound(parts)
    }

    /// An open-topped box: a floor slab and four walls, centred on its bounding box.
    pub fn open_box(size: Vec3, wall: f32, floor: f32) -> Shape {
        let h = size / 2.0;
        let slab =
            |c: Vec3, half: Vec3| (Pose::new(c, glam::Quat::IDENTITY), Shape::Cuboid { half });
        Shape::Compound(vec![
            slab(
                Vec3::new(0.0, 0.0, -h.z + floor / 2.0),
                Vec3::new(h.x, h.y, floor / 2.0),
            ),
            slab(
                Vec3::new(h.x - wall / 2.0, 0.0, 0.0),
                Vec3::new(wall / 2.0, h.y, h.z),
            ),
            slab(
                Vec3::new(-h.x + wall / 2.0, 0.0, 0.0),
                Vec3::new(wall / 2.0, h.y, h.z),
            ),
            slab(
                Vec3::new(0.0, h.y - wall / 2.0, 0.0),
                Vec3::new(h.x - wall, wall / 2.0, h.z),
            ),
            slab(
                Vec3::new(0.0, -h.y + wall / 2.0, 0.0),
                Vec3::new(h.x - wall, wall / 2.0, h.z),
            ),
        ])
    }

    /// Half extents of the shape's axis-aligned bounding box in its own frame (m).
    pub fn half_extents(&self) -> Vec3 {
        match self {
            Shape::Cuboid { half } => *half,
            Shape::Cylinder {
                radius,
                half_height,
            } => Vec3::new(*radius, *radius, *half_height),
            Shape::Sphere { radius } => Vec3::splat(*radius),
            Shape::Capsule {
                radius,
                half_height,
            } => Vec3::new(*radius, *radius, *half_height),
            Shape::Mesh(m) => m.half_extents(),
            Shape::Compound(parts) => {
                let (lo, hi) = self.local_bounds_of(parts);
                lo.abs().max(hi.abs())
            }
        }
    }

    fn local_bounds_of(&self, parts: &[(Pose, Shape)]) -> (Vec3, Vec3) {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for (pose, shape) in parts {
            let h = shape.half_extents();
            let m = glam::Mat3::from_quat(pose.rotation);
            let e = Vec3::new(
                m.row(0).abs().dot(h),
                m.row(1).abs().dot(h),
                m.row(2).abs().dot(h),
            );
            lo = lo.min(pose.translation - e);
            hi = hi.max(pose.translation + e);
        }
        (lo, hi)
    }

    /// Volume in m³ (a mesh's convex hull is not computed: its bounding box volume is used only as
    /// a fallback when the mesh is not closed).
    pub fn volume(&self) -> f32 {
        use std::f32::consts::PI;
        match self {
            Shape::Cuboid { half } => 8.0 * half.x * half.y * half.z,
            Shape::Cylinder {
                radius,
                half_height,
            } => PI * radius * radius * 2.0 * half_height,
            Shape::Sphere { radius } => 4.0 / 3.0 * PI * radius.powi(3),
            Shape::Capsule {
                radius,
                half_height,
            } => {
                let cyl = 2.0 * (half_height - radius);
                PI * radius * radius * cyl + 4.0 / 3.0 * PI * radius.powi(3)
            }
            Shape::Mesh(m) => m.volume().unwrap_or_else(|| {
                let h = m.half_extents();
                8.0 * h.x * h.y * h.z
            }),
            Shape::Compound(parts) => parts.iter().map(|(_, s)| s.volume()).sum(),
        }
    }

    /// The Rapier collision shape. `solid_mesh` selects the mesh itself (for fixed bodies) rather
    /// than its convex hull (for moving bodies, where Rapier's triangle-mesh contacts are poor).
    pub fn collider(&self, solid_mesh: bool) -> Result<ColliderBuilder, String> {
        let mut parts = self.shared_parts(solid_mesh)?;
        // A single part is a plain shape at a pose relative to the body: Rapier's compound-shape
        // contacts report touching pairs well before they touch (observed: 14 mm), which pushes
        // neighbours away.
        Ok(match parts.len() {
            1 => {
                let (pose, shape) = parts.pop().expect("one part");
                ColliderBuilder::new(shape).position(pose)
            }
            _ => ColliderBuilder::new(SharedShape::compound(parts)),
        })
    }

    /// The shape as Rapier shapes at poses in the body frame (one for a primitive).
    fn shared_parts(
        &self,
        solid_mesh: bool,
    ) -> Result<Vec<(rapier3d::math::Pose, SharedShape)>, String> {
        use rapier3d::math::{Pose as RPose, Rotation, Vector};
        let id = RPose::IDENTITY;
        Ok(match self {
            Shape::Cuboid { half } => vec![(id, SharedShape::cuboid(half.x, half.y, half.z))],
            Shape::Cylinder {
                radius,
                half_height,
            } => {
                // Rapier's cylinders run along y; ours along z.
                let rot = Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2);
                vec![(
                    RPose::from_parts(Vector::ZERO, rot),
                    SharedShape::cylinder(*half_height, *radius),
                )]
            }
            Shape::Sphere { radius } => vec![(id, SharedShape::ball(*radius))],
            Shape::Capsule {
                radius,
                half_height,
            } => vec![(id, SharedShape::capsule_z(half_height - radius, *radius))],
            Shape::Mesh(m) => {
                let verts: Vec<Vector> = m.positions.clone();
                let shape = if solid_mesh {
                    SharedShape::trimesh(verts, m.indices.clone())
                        .map_err(|e| format!("not a valid triangle mesh: {e}"))?
                } else {
                    SharedShape::convex_hull(&verts).ok_or_else(|| {
                        "its convex hull is degenerate (flat or too few points)".to_string()
                    })?
                };
                vec![(id, shape)]
            }
            Shape::Compound(parts) => {
                let mut out = Vec::new();
                for (pose, shape) in parts {
                    if matches!(shape, Shape::Compound(_)) {
                        return Err("a compound part cannot itself be a compound".into());
                    }
                    let outer = RPose::from_parts(pose.translation, pose.rotation);
                    for (inner, s) in shape.shared_parts(solid_mesh)? {
                        out.push((outer * inner, s));
                    }
                }
                out
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negative_and_degenerate_sizes_name_the_field() {
        let f = Path::new("lib.toml");
        let err = ShapeSpec::Sphere { radius: -0.1 }
            .resolve(f, "object[2].shape")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("lib.toml") && err.contains("object[2].shape.radius"),
            "{err}"
        );
        let err = ShapeSpec::Capsule {
            radius: 0.05,
            height: 0.05,
        }
        .resolve(f, "s")
        .unwrap_err()
        .to_string();
        assert!(err.contains("s.height"), "{err}");
        let err = ShapeSpec::Box {
            size: [0.1, f32::NAN, 0.1],
        }
        .resolve(f, "s")
        .unwrap_err()
        .to_string();
        assert!(err.contains("s.size[1]"), "{err}");
    }

    #[test]
    fn missing_mesh_names_file_field_and_path() {
        let err = ShapeSpec::Mesh {
            path: "nope/missing.stl".into(),
            scale: [1.0; 3],
        }
        .resolve(Path::new("/tmp/lib.toml"), "object[0].shape")
        .unwrap_err()
        .to_string();
        assert!(err.contains("/tmp/lib.toml"), "{err}");
        assert!(err.contains("object[0].shape.path"), "{err}");
        assert!(err.contains("missing.stl"), "{err}");
    }

    #[test]
    fn unknown_shape_type_is_a_parse_error() {
        #[derive(Deserialize, Debug)]
        #[allow(dead_code)]
        struct W {
            shape: ShapeSpec,
        }
        let e = toml::from_str::<W>("shape = { type = \"cone\", radius = 1.0 }").unwrap_err();
        assert!(e.to_string().contains("cone"), "{e}");
        let e = toml::from_str::<W>("shape = { type = \"sphere\" }").unwrap_err();
        assert!(e.to_string().contains("radius"), "{e}");
        let e = toml::from_str::<W>("shape = { type = \"sphere\", radius = 1.0, colour = 2 }")
            .unwrap_err();
        assert!(e.to_string().contains("colour"), "{e}");
    }

    #[test]
    fn volumes_are_those_of_the_solids() {
        let s = Shape::Capsule {
            radius: 0.1,
            half_height: 0.1,
        };
        let sphere = Shape::Sphere { radius: 0.1 };
        assert!((s.volume() - sphere.volume()).abs() < 1e-7);
    }
}
