//! Shared helpers for the end-to-end tests: an independent f64 ray caster for the analytic
//! reference, and small scenes written to temporary folders.

use std::path::{Path, PathBuf};

use glam::DVec3;
use stovsg_perception::{Intrinsics, Pose};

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
}

/// Ray parameter of the first hit of `o + t·d` (t > 0) with a primitive at `pose`.
pub fn hit(prim: Primitive, pose: &Pose, o: DVec3, d: DVec3) -> Option<f64> {
    let q = pose.rotation.as_dquat().normalize();
    let c = pose.translation.as_dvec3();
    let lo = q.inverse() * (o - c);
    let ld = q.inverse() * d;
    match prim {
        Primitive::Sphere(r) => {
            let a = ld.dot(ld);
            let b = lo.dot(ld);
            let cc = lo.dot(lo) - r * r;
            let disc = b * b - a * cc;
            if disc < 0.0 {
                return None;
            }
            let t = (-b - disc.sqrt()) / a;
            (t > 0.0).then_some(t)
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
