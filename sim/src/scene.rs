//! Scene files: the table, objects from the library with poses and scripted motion, the camera.
//!
//! A scene is TOML written by hand (see `assets/scenes/tabletop.toml` and the README). Every error
//! names the file and the field; parse errors also carry the line and column.
//!
//! World frame (REP-103): x forward from the robot base, y left, z up, origin on the table top at
//! the robot's base, so the table's top surface is the plane z = 0.

use std::path::{Path, PathBuf};

use glam::Vec3;
use serde::{Deserialize, Serialize};
use stovsg_core::{Intrinsics, Pose};

use crate::camera::SimCamera;
use crate::error::{SimError, SimResult};
use crate::library::{ObjectKind, ObjectLibrary, parse_toml, read_file};
use crate::motion::PoseTrack;
use crate::shape::Shape;

/// How a body moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum BodyKind {
    /// Moved by physics (gravity, contacts, the gripper).
    #[default]
    Dynamic,
    /// Moved only by a script; pushes dynamic bodies but is not pushed.
    Kinematic,
    /// Never moves.
    Fixed,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    scene: SceneHeader,
    #[serde(default)]
    physics: PhysicsSpec,
    table: TableSpec,
    camera: CameraSpec,
    #[serde(default)]
    object: Vec<PlacementSpec>,
    robot: Option<RobotSpec>,
}

/// A robot to place in the scene (spawned by the robot crate; the simulator only carries it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// URDF file, relative to the scene file (resolved to a full path on load).
    pub urdf: PathBuf,
    /// Folder that `package://` mesh paths resolve against (default: the URDF's folder).
    pub package_root: Option<PathBuf>,
    /// Base position in the world (m).
    #[serde(default)]
    pub base: [f32; 3],
    /// Base orientation, roll-pitch-yaw (rad).
    #[serde(default)]
    pub base_rpy: [f32; 3],
    /// Initial arm joint positions (rad); default: the robot crate's home pose.
    pub joints: Option<Vec<f64>>,
    /// Link the arm's tool frame is (default `tcp` if the URDF has one).
    pub tool_link: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneHeader {
    name: String,
    #[serde(default)]
    seed: u64,
    libraries: Vec<PathBuf>,
}

/// Physics settings of a scene.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsSpec {
    /// Fixed step (s), default 1/240. The clock runs in f64 (`steps × timestep`).
    #[serde(default = "default_dt")]
    pub timestep: f64,
    /// Gravity (m/s²), default (0, 0, −9.81).
    #[serde(default = "default_gravity")]
    pub gravity: [f32; 3],
    /// Velocity-solver iterations per step (default 4, as Rapier's): Rapier's substeps, each
    /// 1/`solver_iterations` of the step. Every body in contact (or in a chain of contacts and
    /// joints with one that is) gets this many.
    #[serde(default = "default_iterations")]
    pub solver_iterations: usize,
    /// Substeps for an articulated chain (the arm's multibody) while none of its links is near
    /// anything (default [`DEFAULT_FREE_CHAIN_ITERATIONS`], at most `solver_iterations`; see
    /// [`PhysicsSpec::free_chain_substeps`]). Once a link has a contact point or comes within
    /// [`crate::world::CHAIN_NEAR`] of a collider, or while any other body is awake, the chain
    /// gets `solver_iterations` again; other bodies always get `solver_iterations`.
    /// `free_chain_iterations = solver_iterations` gives every body the same count. Must be in
    /// `1..=solver_iterations`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub free_chain_iterations: Option<usize>,
}

/// Substeps of an articulated chain near nothing when a scene does not say (capped at its
/// `solver_iterations`). On one, with the trajectory sampled for the substep count, the arm's
/// free path stays within 1.1 mrad of the one on 4 (issue 19's eleventh pass in
/// BENCHMARKS.md).
pub const DEFAULT_FREE_CHAIN_ITERATIONS: usize = 1;

impl PhysicsSpec {
    /// Substeps of an articulated chain near nothing: `free_chain_iterations`, or
    /// [`DEFAULT_FREE_CHAIN_ITERATIONS`] capped at `solver_iterations` when unset.
    pub fn free_chain_substeps(&self) -> usize {
        self.free_chain_iterations
            .unwrap_or(DEFAULT_FREE_CHAIN_ITERATIONS.min(self.solver_iterations))
    }
}

fn default_iterations() -> usize {
    4
}

fn default_dt() -> f64 {
    1.0 / 240.0
}
fn default_gravity() -> [f32; 3] {
    [0.0, 0.0, -9.81]
}

impl Default for PhysicsSpec {
    fn default() -> Self {
        Self {
            timestep: default_dt(),
            gravity: default_gravity(),
            solver_iterations: default_iterations(),
            free_chain_iterations: None,
        }
    }
}

/// The table: a fixed box whose top surface is the plane z = 0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// Full extents of the table top slab (m).
    pub size: [f32; 3],
    /// x, y of the top's centre (m).
    #[serde(default)]
    pub centre: [f32; 2],
    /// Linear RGB colour.
    #[serde(default = "default_table_colour")]
    pub colour: [f32; 3],
    /// Friction coefficient.
    #[serde(default = "default_table_friction")]
    pub friction: f32,
}

fn default_table_colour() -> [f32; 3] {
    [0.55, 0.45, 0.35]
}
fn default_table_friction() -> f32 {
    0.8
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraSpec {
    #[serde(default)]
    resolution: Option<String>,
    fx: Option<f32>,
    fy: Option<f32>,
    cx: Option<f32>,
    cy: Option<f32>,
    position: [f32; 3],
    look_at: Option<[f32; 3]>,
    rpy: Option<[f32; 3]>,
    #[serde(default = "default_up")]
    up: [f32; 3],
    #[serde(default = "default_rate")]
    rate: f32,
    #[serde(default = "default_depth_min")]
    depth_min: f32,
    #[serde(default = "default_depth_max")]
    depth_max: f32,
}

fn default_up() -> [f32; 3] {
    [0.0, 0.0, 1.0]
}
fn default_rate() -> f32 {
    30.0
}
fn default_depth_min() -> f32 {
    SimCamera::D435I_RANGE.0
}
fn default_depth_max() -> f32 {
    SimCamera::D435I_RANGE.1
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PlacementSpec {
    name: String,
    kind: String,
    position: Vec<f32>,
    #[serde(default)]
    rpy: [f32; 3],
    #[serde(default)]
    body: BodyKind,
    #[serde(default)]
    motion: Vec<KeySpec>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct KeySpec {
    t: f64,
    position: Vec<f32>,
    #[serde(default)]
    rpy: [f32; 3],
}

/// An object to add to a scene: library kind, `position` `[x, y]` (resting on the table) or
/// `[x, y, z]` (body centre), roll-pitch-yaw, body kind.
#[derive(Clone, Copy, Debug)]
pub struct NewObject<'a> {
    /// Unique instance name.
    pub name: &'a str,
    /// Library kind.
    pub kind: &'a str,
    /// `[x, y]` or `[x, y, z]` (m).
    pub position: &'a [f32],
    /// Roll, pitch, yaw (rad).
    pub rpy: [f32; 3],
    /// Body kind.
    pub body: BodyKind,
}

/// An object instance placed in a scene.
#[derive(Clone, Debug)]
pub struct PlacedObject {
    /// Unique instance name in the scene.
    pub name: String,
    /// The library kind.
    pub kind: ObjectKind,
    /// Initial pose of the body (world frame).
    pub pose: Pose,
    /// How the body moves.
    pub body: BodyKind,
    /// Scripted motion. A kinematic body follows it for ever; a dynamic body is carried along it
    /// and handed to physics (at rest) after its last keyframe, so a moved object can be grasped.
    pub motion: Option<PoseTrack>,
    /// Sudden pushes (a bump from a person) a dynamic body gets, in time order.
    pub pushes: Vec<Push>,
}

/// A sudden push: at `at` (s) a dynamic body's velocity gains `velocity` (m/s, world frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Push {
    /// When (s).
    pub at: f64,
    /// The velocity change (m/s).
    pub velocity: Vec3,
}

/// A validated scene, ready to build a [`crate::SimWorld`].
#[derive(Clone, Debug)]
pub struct Scene {
    /// Scene name.
    pub name: String,
    /// Seed for every random draw of an episode in this scene (sensor noise and later scenarios).
    pub seed: u64,
    /// The file it was loaded from.
    pub source: PathBuf,
    /// Physics settings.
    pub physics: PhysicsSpec,
    /// The table.
    pub table: TableSpec,
    /// The camera.
    pub camera: SimCamera,
    /// Objects in file order (their instance ids follow this order, after the table's).
    pub objects: Vec<PlacedObject>,
    /// The robot, if the scene has one (its links get ids after the objects').
    pub robot: Option<RobotSpec>,
    /// The object kinds of the scene's libraries (for adding objects to it).
    pub library: ObjectLibrary,
}

impl Scene {
    /// Loads and validates a scene file and the libraries it names (paths relative to the file).
    pub fn load(path: &Path) -> SimResult<Scene> {
        let text = read_file(path)?;
        Self::from_toml(path, &text)
    }

    /// Parses a scene from TOML text; `path` names it in errors and anchors relative paths.
    pub fn from_toml(path: &Path, text: &str) -> SimResult<Scene> {
        let file: SceneFile = parse_toml(path, text)?;
        let base = path.parent().unwrap_or(Path::new("."));
        let mut library = ObjectLibrary::new();
        for (k, lib) in file.scene.libraries.iter().enumerate() {
            let full = base.join(lib);
            if !full.is_file() {
                return Err(SimError::invalid(
                    path,
                    format!("scene.libraries[{k}]"),
                    format!("library file {} not found", full.display()),
                ));
            }
            library.load(&full)?;
        }
        Self::build(path, file, &library)
    }

    fn build(path: &Path, file: SceneFile, library: &ObjectLibrary) -> SimResult<Scene> {
        let inv = |field: &str, msg: String| SimError::invalid(path, field, msg);
        let p = file.physics;
        if !(p.timestep.is_finite() && p.timestep > 0.0 && p.timestep <= 0.05) {
            return Err(inv(
                "physics.timestep",
                format!("must be in (0, 0.05] s, got {}", p.timestep),
            ));
        }
        if !(1..=100).contains(&p.solver_iterations) {
            return Err(inv(
                "physics.solver_iterations",
                format!("must be in 1..=100, got {}", p.solver_iterations),
            ));
        }
        if let Some(n) = p.free_chain_iterations
            && !(1..=p.solver_iterations).contains(&n)
        {
            return Err(inv(
                "physics.free_chain_iterations",
                format!(
                    "must be in 1..=solver_iterations ({}), got {n}",
                    p.solver_iterations
                ),
            ));
        }
        if !p.gravity.iter().all(|g| g.is_finite()) {
            return Err(inv("physics.gravity", "must be finite".into()));
        }
        let t = &file.table;
        for (k, v) in t.size.iter().enumerate() {
            if !(v.is_finite() && *v > 0.0) {
                return Err(inv(
                    &format!("table.size[{k}]"),
                    format!("must be > 0 m, got {v}"),
                ));
            }
        }
        if !t.centre.iter().all(|v| v.is_finite()) {
            return Err(inv("table.centre", "must be finite".into()));
        }
        let camera = camera(path, &file.camera)?;
        let mut objects = Vec::with_capacity(file.object.len());
        for (k, o) in file.object.into_iter().enumerate() {
            let field = format!("object[{k}]");
            if objects.iter().any(|p: &PlacedObject| p.name == o.name) {
                return Err(inv(
                    &format!("{field}.name"),
                    format!("instance name `{}` is used twice", o.name),
                ));
            }
            let kind = library.get(&o.kind).cloned().ok_or_else(|| {
                let known: Vec<&str> = library.iter().map(|k| k.name.as_str()).collect();
                inv(
                    &format!("{field}.kind"),
                    format!(
                        "no object `{}` in the libraries (known: {})",
                        o.kind,
                        known.join(", ")
                    ),
                )
            })?;
            let pose = place(
                path,
                &format!("{field}.position"),
                &o.position,
                o.rpy,
                &kind.shape,
            )?;
            let motion = if o.motion.is_empty() {
                None
            } else {
                if o.body == BodyKind::Fixed {
                    return Err(inv(
                        &format!("{field}.motion"),
                        "a body = \"fixed\" object cannot follow a scripted motion".into(),
                    ));
                }
                let mut keys = Vec::with_capacity(o.motion.len() + 1);
                if o.motion[0].t > 0.0 {
                    keys.push((0.0, pose));
                }
                for (j, key) in o.motion.iter().enumerate() {
                    let f = format!("{field}.motion[{j}].position");
                    keys.push((key.t, place(path, &f, &key.position, key.rpy, &kind.shape)?));
                }
                Some(
                    PoseTrack::new(keys)
                        .map_err(|e| inv(&format!("{field}.motion"), e.to_string()))?,
                )
            };
            objects.push(PlacedObject {
                name: o.name,
                kind,
                pose,
                body: o.body,
                motion,
                pushes: Vec::new(),
            });
        }
        let base = path.parent().unwrap_or(Path::new("."));
        let robot = match file.robot {
            None => None,
            Some(mut r) => {
                r.urdf = base.join(&r.urdf);
                if !r.urdf.is_file() {
                    return Err(inv(
                        "robot.urdf",
                        format!("URDF file {} not found", r.urdf.display()),
                    ));
                }
                r.package_root = r.package_root.map(|p| base.join(p));
                if !r
                    .base
                    .iter()
                    .chain(r.base_rpy.iter())
                    .all(|v| v.is_finite())
                {
                    return Err(inv("robot.base", "must be finite".into()));
                }
                if r.joints
                    .as_ref()
                    .is_some_and(|q| !q.iter().all(|v| v.is_finite()))
                {
                    return Err(inv("robot.joints", "must be finite".into()));
                }
                Some(r)
            }
        };
        Ok(Scene {
            name: file.scene.name,
            seed: file.scene.seed,
            source: path.to_path_buf(),
            physics: p,
            table: file.table,
            camera,
            objects,
            robot,
            library: library.clone(),
        })
    }

    /// An object placed as a scene file would place it (see [`NewObject`]). Errors name `field` of
    /// `file`.
    pub fn place_object(&self, file: &Path, field: &str, o: &NewObject) -> SimResult<PlacedObject> {
        let NewObject {
            name,
            kind,
            position,
            rpy,
            body,
        } = *o;
        let kind = self.library.get(kind).cloned().ok_or_else(|| {
            let known: Vec<&str> = self.library.iter().map(|k| k.name.as_str()).collect();
            SimError::invalid(
                file,
                format!("{field}.kind"),
                format!(
                    "no object `{kind}` in the libraries (known: {})",
                    known.join(", ")
                ),
            )
        })?;
        let pose = place(
            file,
            &format!("{field}.position"),
            position,
            rpy,
            &kind.shape,
        )?;
        Ok(PlacedObject {
            name: name.to_string(),
            kind,
            pose,
            body,
            motion: None,
            pushes: Vec::new(),
        })
    }
}

/// The height of the centre of `shape` turned by `rotation` when it rests on the table top
/// (z = 0): the lowest point of its rotated bounding box on the table.
pub fn resting_height(shape: &Shape, rotation: glam::Quat) -> f32 {
    let m = glam::Mat3::from_quat(rotation);
    m.row(2).abs().dot(shape.half_extents())
}

/// A pose from a `position` of `[x, y]` (resting on the table top) or `[x, y, z]` (body centre).
fn place(
    path: &Path,
    field: &str,
    position: &[f32],
    rpy: [f32; 3],
    shape: &Shape,
) -> SimResult<Pose> {
    if !position.iter().chain(rpy.iter()).all(|v| v.is_finite()) {
        return Err(SimError::invalid(path, field, "values must be finite"));
    }
    let rot = Pose::from_xyz_rpy([0.0; 3], rpy);
    match *position {
        [x, y] => Ok(Pose::new(
            Vec3::new(x, y, resting_height(shape, rot.rotation)),
            rot.rotation,
        )),
        [x, y, z] => Ok(Pose::new(Vec3::new(x, y, z), rot.rotation)),
        _ => Err(SimError::invalid(
            path,
            field,
            format!(
                "expected [x, y] (resting on the table) or [x, y, z], got {} values",
                position.len()
            ),
        )),
    }
}

fn camera(path: &Path, c: &CameraSpec) -> SimResult<SimCamera> {
    let inv = |field: &str, msg: String| SimError::invalid(path, format!("camera.{field}"), msg);
    let mut k = match &c.resolution {
        None => Intrinsics::default(),
        Some(r) => {
            let (w, h) =
                Intrinsics::parse_resolution(r).map_err(|e| inv("resolution", e.to_string()))?;
            Intrinsics::d435i_like(w, h).map_err(|e| inv("resolution", e.to_string()))?
        }
    };
    if let Some(v) = c.fx {
        k.fx = v;
    }
    if let Some(v) = c.fy {
        k.fy = v;
    }
    if let Some(v) = c.cx {
        k.cx = v;
    }
    if let Some(v) = c.cy {
        k.cy = v;
    }
    k.validate().map_err(|e| inv("fx", e.to_string()))?;
    let eye = Vec3::from(c.position);
    if !eye.is_finite() {
        return Err(inv("position", "must be finite".into()));
    }
    let pose = match (c.look_at, c.rpy) {
        (Some(target), None) => Pose::look_at(eye, Vec3::from(target), Vec3::from(c.up))
            .ok_or_else(|| {
                inv(
                    "look_at",
                    "must differ from the position and not lie straight along `up`".into(),
                )
            })?,
        (None, Some(rpy)) => Pose::from_xyz_rpy(c.position, rpy),
        _ => {
            return Err(inv(
                "look_at",
                "give exactly one of `look_at` (a world point) or `rpy` (optical frame orientation)".into(),
            ));
        }
    };
    if !(c.depth_min.is_finite()
        && c.depth_min > 0.0
        && c.depth_max > c.depth_min
        && c.depth_max.is_finite())
    {
        return Err(inv(
            "depth_min",
            format!(
                "need 0 < depth_min < depth_max, got {} and {}",
                c.depth_min, c.depth_max
            ),
        ));
    }
    if !(c.rate.is_finite() && c.rate > 0.0 && c.rate <= 1000.0) {
        return Err(inv(
            "rate",
            format!("must be in (0, 1000] Hz, got {}", c.rate),
        ));
    }
    Ok(SimCamera {
        intrinsics: k,
        world_from_camera: pose,
        depth_min: c.depth_min,
        depth_max: c.depth_max,
        rate_hz: c.rate,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn lib_text() -> &'static str {
        r#"
[[object]]
name = "ball"
label = "ball"
shape = { type = "sphere", radius = 0.05 }
mass = 0.1
colour = [0.2, 0.3, 0.9]
"#
    }

    fn scene_text(objects: &str) -> String {
        format!(
            r#"
[scene]
name = "t"
libraries = ["lib.toml"]
[table]
size = [1.0, 1.0, 0.04]
[camera]
position = [1.0, 0.0, 0.5]
look_at = [0.0, 0.0, 0.0]
{objects}
"#
        )
    }

    fn load(objects: &str) -> SimResult<Scene> {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("lib.toml"), lib_text()).unwrap();
        let p = dir.path().join("scene.toml");
        std::fs::write(&p, scene_text(objects)).unwrap();
        Scene::load(&p)
    }

    #[test]
    fn objects_rest_on_the_table_and_follow_keyframes() {
        let s = load(
            r#"
[[object]]
name = "b1"
kind = "ball"
position = [0.1, 0.2]
body = "kinematic"
motion = [{ t = 1.0, position = [0.3, 0.2] }]
"#,
        )
        .unwrap();
        let o = &s.objects[0];
        assert!((o.pose.translation - Vec3::new(0.1, 0.2, 0.05)).length() < 1e-6);
        let tr = o.motion.as_ref().unwrap();
        assert_eq!(tr.keys().len(), 2);
        assert!((tr.sample(0.5).translation.x - 0.2).abs() < 1e-6);
        assert_eq!(s.camera.intrinsics, Intrinsics::default());
    }

    #[test]
    fn bad_scenes_name_file_and_field() {
        let cases = [
            (
                "[[object]]\nname = \"b\"\nkind = \"nope\"\nposition = [0, 0]\n",
                "object[0].kind",
            ),
            (
                "[[object]]\nname = \"b\"\nkind = \"ball\"\nposition = [0]\n",
                "object[0].position",
            ),
            ("[[object]]\nname = \"b\"\nkind = \"ball\"\n", "position"),
            (
                "[[object]]\nname = \"b\"\nkind = \"ball\"\nposition = [0, 0]\nbody = \"fixed\"\nmotion = [{ t = 1.0, position = [0, 0] }]\n",
                "object[0].motion",
            ),
            (
                "[[object]]\nname = \"b\"\nkind = \"ball\"\nposition = [0, 0]\nbody = \"floating\"\n",
                "floating",
            ),
            (
                "[physics]\nfree_chain_iterations = 0\n",
                "physics.free_chain_iterations",
            ),
            (
                "[physics]\nsolver_iterations = 2\nfree_chain_iterations = 3\n",
                "physics.free_chain_iterations",
            ),
        ];
        for (objects, needle) in cases {
            let err = load(objects).unwrap_err().to_string();
            assert!(err.contains("scene.toml"), "{err}");
            assert!(err.contains(needle), "expected `{needle}` in: {err}");
        }
    }

    #[test]
    fn the_free_chain_default_is_capped_at_the_scenes_substeps() {
        let s = load("").unwrap();
        assert_eq!(
            s.physics.free_chain_substeps(),
            DEFAULT_FREE_CHAIN_ITERATIONS
        );
        let s = load("[physics]\nsolver_iterations = 1\n").unwrap();
        assert_eq!(s.physics.free_chain_substeps(), 1);
        let s = load("[physics]\nfree_chain_iterations = 4\n").unwrap();
        assert_eq!(s.physics.free_chain_substeps(), 4);
    }

    #[test]
    fn missing_library_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("scene.toml");
        std::fs::write(&p, scene_text("")).unwrap();
        let err = Scene::load(&p).unwrap_err().to_string();
        assert!(
            err.contains("scene.libraries[0]") && err.contains("lib.toml"),
            "{err}"
        );
    }
}
