//! Shared helpers for the end-to-end tests: an independent f64 ray caster for the analytic
//! reference, and small scenes written to temporary folders.

use std::path::{Path, PathBuf};

use glam::DVec3;
use stovsg_perception::{Intrinsics, Pose};

pub mod chat_server;
pub mod mutate;
pub mod schema;

/// The repository root (the tests crate sits one level below it).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// The standard scene shipped in `assets/scenes/tabletop.toml`.
pub fn tabletop() -> PathBuf {
    repo_root().join("assets/scenes/tabletop.toml")
}

/// A primitive of the analytic reference, posed in the world.
#[derive(Clone, Copy, Debug)]
pub enum Primitive {
    /// Box with half extents.
    Cuboid(DVec3),
    /// Sphere with radius.
    Sphere(f64),
    /// Cylinder along local z: radius, half height.
    Cylinder(f64, f64),
    /// Capsule along local z: radius, half of the tip-to-tip length.
    Capsule(f64, f64),
}

fn hit_sphere_local(o: DVec3, d: DVec3, r: f64) -> Option<f64> {
    let a = d.dot(d);
    let b = o.dot(d);
    let c = o.dot(o) - r * r;
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / a;
    (t > 0.0).then_some(t)
}

/// Nearest t > 0 of the ray with the infinite cylinder x² + y² = r² where |z| ≤ zmax.
fn hit_side_local(o: DVec3, d: DVec3, r: f64, zmax: f64) -> Option<f64> {
    let a = d.x * d.x + d.y * d.y;
    if a < 1e-18 {
        return None;
    }
    let b = o.x * d.x + o.y * d.y;
    let c = o.x * o.x + o.y * o.y - r * r;
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / a;
    (t > 0.0 && (o.z + t * d.z).abs() <= zmax).then_some(t)
}

/// Ray parameter of the first hit of `o + t·d` (t > 0) with a primitive at `pose`.
pub fn hit(prim: Primitive, pose: &Pose, o: DVec3, d: DVec3) -> Option<f64> {
    let q = pose.rotation.as_dquat().normalize();
    let c = pose.translation.as_dvec3();
    let lo = q.inverse() * (o - c);
    let ld = q.inverse() * d;
    let min = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(x), Some(y)) => Some(x.min(y)),
        (x, None) => x,
        (None, y) => y,
    };
    match prim {
        Primitive::Sphere(r) => hit_sphere_local(lo, ld, r),
        Primitive::Cylinder(r, hh) => {
            let side = hit_side_local(lo, ld, r, hh);
            let cap = [hh, -hh].into_iter().fold(None, |best, zc| {
                if ld.z.abs() < 1e-18 {
                    return best;
                }
                let t = (zc - lo.z) / ld.z;
                let p = lo + ld * t;
                let hit = (t > 0.0 && p.x * p.x + p.y * p.y <= r * r).then_some(t);
                min(best, hit)
            });
            min(side, cap)
        }
        Primitive::Capsule(r, hh) => {
            let s = hh - r;
            let side = hit_side_local(lo, ld, r, s);
            let caps = [s, -s].into_iter().fold(None, |best, zc| {
                min(best, hit_sphere_local(lo - DVec3::new(0.0, 0.0, zc), ld, r))
            });
            min(side, caps)
        }
        Primitive::Cuboid(h) => {
            // Slab method.
            let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
            for k in 0..3 {
                if ld[k].abs() < 1e-15 {
                    if lo[k].abs() > h[k] {
                        return None;
                    }
                    continue;
                }
                let a = (-h[k] - lo[k]) / ld[k];
                let b = (h[k] - lo[k]) / ld[k];
                t0 = t0.max(a.min(b));
                t1 = t1.min(a.max(b));
            }
            (t0 <= t1 && t0 > 0.0).then_some(t0)
        }
    }
}

/// The ray through the centre of pixel `(i, j)` in the world: origin and a direction whose
/// optical-frame z component is 1, so the ray parameter of a hit is its depth.
pub fn pixel_ray(k: &Intrinsics, cam: &Pose, i: u32, j: u32) -> (DVec3, DVec3) {
    let q = cam.rotation.as_dquat().normalize();
    let d = DVec3::new(
        (i as f64 - k.cx as f64) / k.fx as f64,
        (j as f64 - k.cy as f64) / k.fy as f64,
        1.0,
    );
    (cam.translation.as_dvec3(), q * d)
}

/// Writes `text` as `scene.toml` next to the project's object library (so its relative paths
/// work) in a fresh temporary folder, and returns the folder guard and the scene path.
pub fn temp_scene(text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("temp dir");
    let lib = repo_root().join("assets/objects/everyday.toml");
    let text = text.replace("@LIB@", &lib.display().to_string().replace('\\', "/"));
    let path = dir.path().join("scene.toml");
    std::fs::write(&path, text).expect("write scene");
    (dir, path)
}

/// Ray parameter of the first hit with a triangle mesh (local vertices) at `pose`
/// (Möller–Trumbore, f64).
pub fn hit_mesh(mesh: &stovsg_sim::TriMesh, pose: &Pose, o: DVec3, d: DVec3) -> Option<f64> {
    let q = pose.rotation.as_dquat().normalize();
    let c = pose.translation.as_dvec3();
    let lo = q.inverse() * (o - c);
    let ld = q.inverse() * d;
    let mut best: Option<f64> = None;
    for t in &mesh.indices {
        let [a, b, cc] = t.map(|i| mesh.positions[i as usize].as_dvec3());
        let (e1, e2) = (b - a, cc - a);
        let p = ld.cross(e2);
        let det = e1.dot(p);
        if det.abs() < 1e-18 {
            continue;
        }
        let inv = 1.0 / det;
        let s = lo - a;
        let u = s.dot(p) * inv;
        if !(0.0..=1.0).contains(&u) {
            continue;
        }
        let qv = s.cross(e1);
        let v = ld.dot(qv) * inv;
        if v < 0.0 || u + v > 1.0 {
            continue;
        }
        let tt = e2.dot(qv) * inv;
        if tt > 0.0 && best.is_none_or(|b| tt < b) {
            best = Some(tt);
        }
    }
    best
}

/// The first instance hit by a ray in the world, with exact (f64) geometry of every shape as it
/// is rendered: analytic primitives and the meshes' own triangles.
pub fn cast_exact(
    world: &stovsg_sim::SimWorld,
    o: DVec3,
    d: DVec3,
) -> Option<(stovsg_sim::InstanceId, f64)> {
    use stovsg_sim::Shape;
    fn shape_hit(shape: &Shape, pose: &Pose, o: DVec3, d: DVec3) -> Option<f64> {
        match shape {
            Shape::Cuboid { half } => hit(Primitive::Cuboid(half.as_dvec3()), pose, o, d),
            Shape::Sphere { radius } => hit(Primitive::Sphere(*radius as f64), pose, o, d),
            Shape::Cylinder {
                radius,
                half_height,
            } => hit(
                Primitive::Cylinder(*radius as f64, *half_height as f64),
                pose,
                o,
                d,
            ),
            Shape::Capsule {
                radius,
                half_height,
            } => hit(
                Primitive::Capsule(*radius as f64, *half_height as f64),
                pose,
                o,
                d,
            ),
            Shape::Mesh(m) => hit_mesh(m, pose, o, d),
            Shape::Compound(parts) => parts
                .iter()
                .filter_map(|(p, s)| shape_hit(s, &pose.compose(p), o, d))
                .min_by(f64::total_cmp),
        }
    }
    world
        .instances()
        .iter()
        .filter_map(|i| {
            let pose = world.pose(i.id)?;
            shape_hit(&i.shape, &pose, o, d).map(|t| (i.id, t))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// A small scene (1 m table, a camera looking at it) named `name` with the given `[[object]]`
/// TOML appended, for [`temp_scene`].
pub fn small_scene(name: &str, objects: &str) -> String {
    format!(
        r#"
[scene]
name = "{name}"
libraries = ["@LIB@"]
[table]
size = [1.0, 1.0, 0.04]
[camera]
position = [1.0, 0.0, 0.5]
look_at = [0.0, 0.0, 0.0]
{objects}
"#
    )
}

/// The ST-OVSG pipeline over the ground-truth detector (noise model on) for the objects of
/// `world` (the table and the robot are not objects), with the default colour-histogram and
/// lexical encoders.
pub fn gt_pipeline(
    world: &stovsg_sim::SimWorld,
    seed: u64,
) -> stovsg_perception::pipeline::Pipeline {
    use stovsg_perception::features::{ColourHistogram, LexicalEncoder};
    let detector = stovsg_episode::ground_truth_detector(world, true, seed);
    stovsg_perception::pipeline::Pipeline::new(
        Box::new(detector),
        Box::new(ColourHistogram::default()),
        Box::new(LexicalEncoder::default()),
        stovsg_perception::config::GraphConfig::default(),
    )
}

/// Runs one episode of `scenario` with `planner`, as a sweep would at the scenario's own link,
/// with the lexical encoder (so a test does not depend on the fetched models); its metrics.
pub fn run_scenario(
    scenario: stovsg_scenario::Scenario,
    planner: stovsg_episode::PlannerChoice,
) -> stovsg_episode::EpisodeMetrics {
    stovsg_episode::run_episode(&stovsg_episode::EpisodeSpec {
        scenario: std::sync::Arc::new(scenario),
        planner,
        latency: None,
        seed: None,
        index: 0,
        record: None,
        encoders: stovsg_perception::learned::Encoders::lexical(),
        detector: Default::default(),
        rerun: None,
        bag: None,
        full_frames: false,
    })
    .record
    .metrics
}

/// Writes `body` (a scenario file without its `[scenario]` table) under a header naming `name`,
/// family `test`, the scene file `scene` and `seed`, loads it and runs it ([`run_scenario`]).
pub fn run_scenario_body(
    scene: &Path,
    name: &str,
    seed: u64,
    body: &str,
    planner: stovsg_episode::PlannerChoice,
) -> stovsg_episode::EpisodeMetrics {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(format!("{name}.toml"));
    let text = format!(
        "[scenario]\nname = \"{name}\"\nfamily = \"test\"\nscene = \"{}\"\nseed = {seed}\n{body}",
        scene.display().to_string().replace('\\', "/")
    );
    std::fs::write(&p, text).unwrap();
    let s = stovsg_scenario::Scenario::load(&p).unwrap_or_else(|e| panic!("{e}"));
    run_scenario(s, planner)
}
