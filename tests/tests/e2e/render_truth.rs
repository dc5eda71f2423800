//! The renderer against independent references: an f64 analytic ray caster and Rapier's ray casts.

use std::collections::BTreeSet;

use glam::Vec3;
use stovsg_sim::{InstanceId, Renderer, RgbdSensor, Scene, SensorNoise, SimWorld};
use stovsg_tests::{Primitive, cast_exact, hit, pixel_ray, small_scene, tabletop, temp_scene};

const ANALYTIC_SCENE: &str = r#"
[scene]
name = "analytic"
libraries = ["@LIB@"]
[table]
size = [1.0, 1.0, 0.04]
centre = [0.5, 0.0]
[camera]
position = [1.2, 0.25, 0.6]
look_at = [0.5, 0.0, 0.05]
[[object]]
name = "box"
kind = "cracker_box"
position = [0.45, -0.12]
rpy = [0.0, 0.0, 0.6]
body = "fixed"
[[object]]
name = "ball"
kind = "apple"
position = [0.55, 0.15]
body = "fixed"
[[object]]
name = "floating_box"
kind = "block_green"
position = [0.7, 0.0, 0.2]
rpy = [0.3, 0.5, 0.9]
body = "fixed"
"#;

#[test]
fn rendered_depth_matches_an_analytic_ray_cast() {
    let (_dir, path) = temp_scene(ANALYTIC_SCENE);
    let scene = Scene::load(&path).unwrap();
    let world = SimWorld::from_scene(&scene).unwrap();
    let cam = scene.camera;
    let k = cam.intrinsics;
    let mut renderer = Renderer::new(k).unwrap();
    let out = renderer.render(&world, &cam.world_from_camera).unwrap();

    // The reference in f64: table top (a plane) slab, a rotated box, a sphere, a tilted cube, an
    // upright cylinder and a tilted capsule.
    let prims: Vec<(InstanceId, Primitive)> = world
        .instances()
        .iter()
        .map(|inst| {
            let p = match &inst.shape {
                stovsg_sim::Shape::Cuboid { half } => Primitive::Cuboid(half.as_dvec3()),
                stovsg_sim::Shape::Sphere { radius } => Primitive::Sphere(*radius as f64),
                stovsg_sim::Shape::Cylinder {
                    radius,
                    half_height,
                } => Primitive::Cylinder(*radius as f64, *half_height as f64),
                stovsg_sim::Shape::Capsule {
                    radius,
                    half_height,
                } => Primitive::Capsule(*radius as f64, *half_height as f64),
                s => panic!("unexpected shape {s:?}"),
            };
            (inst.id, p)
        })
        .collect();
    let mut covered = vec![0usize; prims.len() + 1];
    let (mut agree, mut max_err) = (0usize, 0.0f64);
    for j in 0..k.height {
        for i in 0..k.width {
            let (o, d) = pixel_ray(&k, &cam.world_from_camera, i, j);
            let best = prims
                .iter()
                .filter_map(|(id, p)| hit(*p, &world.pose(*id).unwrap(), o, d).map(|t| (t, *id)))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let px = (j * k.width + i) as usize;
            let (ref_id, ref_z) = best.map(|(t, id)| (id.0, t)).unwrap_or((0, 0.0));
            if ref_id == out.ids[px] {
                agree += 1;
                if ref_id != 0 {
                    covered[ref_id as usize] += 1;
                    let err = (out.depth[px] as f64 - ref_z).abs();
                    max_err = max_err.max(err);
                    assert!(
                        err < 1e-4,
                        "pixel ({i}, {j}) id {ref_id}: rendered {} m, ray cast {ref_z} m",
                        out.depth[px]
                    );
                } else {
                    assert_eq!(out.depth[px], 0.0, "background pixel ({i}, {j}) has depth");
                }
            }
        }
    }
    // Every primitive is well covered, and the two images agree on all but edge pixels.
    for (id, n) in covered.iter().enumerate().skip(1) {
        assert!(*n > 500, "instance {id} covers only {n} pixels");
    }
    let total = k.pixel_count();
    assert!(
        agree as f64 > 0.995 * total as f64,
        "ids agree on {agree} of {total} pixels"
    );
    eprintln!(
        "max depth error {max_err:e} m over {} covered pixels",
        covered.iter().sum::<usize>()
    );
}

/// The standard scene after letting it settle, rendered ideally, with Rapier's ray cast per pixel.
fn settled_tabletop() -> (SimWorld, stovsg_sim::SimCamera, stovsg_sim::RenderOutput) {
    let scene = Scene::load(&tabletop()).unwrap();
    let mut world = SimWorld::from_scene(&scene).unwrap();
    world.step_until(0.5);
    let cam = scene.camera;
    let mut renderer = Renderer::new(cam.intrinsics).unwrap();
    let out = renderer.render(&world, &cam.world_from_camera).unwrap();
    (world, cam, out)
}

fn raycast_image(world: &SimWorld, cam: &stovsg_sim::SimCamera) -> Vec<Option<(InstanceId, f32)>> {
    let k = cam.intrinsics;
    let mut v = Vec::with_capacity(k.pixel_count());
    for j in 0..k.height {
        for i in 0..k.width {
            let (o, d) = pixel_ray(&k, &cam.world_from_camera, i, j);
            v.push(world.cast_ray(o.as_vec3(), d.as_vec3(), 100.0));
        }
    }
    v
}

#[test]
fn ids_in_the_image_are_the_bodies_a_ray_cast_finds_visible() {
    let (world, cam, out) = settled_tabletop();
    let rays = raycast_image(&world, &cam);
    let rendered: BTreeSet<u32> = out.ids.iter().copied().filter(|i| *i != 0).collect();
    let cast: BTreeSet<u32> = rays.iter().flatten().map(|(id, _)| id.0).collect();
    assert_eq!(rendered, cast);
    // All 20 objects and the table are in view of the standard camera.
    assert_eq!(rendered.len(), world.instances().len());
    let agree = rays
        .iter()
        .zip(&out.ids)
        .filter(|(r, id)| r.map(|(i, _)| i.0).unwrap_or(0) == **id)
        .count();
    assert!(
        agree as f64 > 0.99 * out.ids.len() as f64,
        "per-pixel agreement {agree}"
    );
}

#[test]
fn back_projected_pixels_of_an_id_recover_its_visible_surface() {
    let (world, cam, mut out) = settled_tabletop();
    // Back-project exactly what a consumer gets: the sensor model with noise off (1 mm z16).
    RgbdSensor::new(cam, SensorNoise::off(), 0).apply(&mut out, 0);
    let k = cam.intrinsics;
    // The reference surface: an exact f64 ray cast of every shape as drawn (Rapier's own ray casts
    // against cylinders go through GJK and are off by up to a millimetre at rims, and its hammer
    // collider is the convex hull of the mesh).
    let rays: Vec<Option<(InstanceId, f64)>> = (0..k.pixel_count())
        .map(|px| {
            let (o, d) = pixel_ray(
                &k,
                &cam.world_from_camera,
                px as u32 % k.width,
                px as u32 / k.width,
            );
            cast_exact(&world, o, d)
        })
        .collect();
    let frame = stovsg_perception::RgbdFrame {
        index: 0,
        capture_time: world.time(),
        latency: 0.0,
        intrinsics: k,
        world_from_camera: cam.world_from_camera,
        color: out.color.clone(),
        depth: out.depth.clone(),
        ids: Some(out.ids.clone()),
    };
    for inst in world.instances() {
        let pts = frame.points_of_instance(inst.id.0);
        let hits: Vec<Vec3> = rays
            .iter()
            .enumerate()
            .filter_map(|(px, r)| {
                let (id, t) = (*r)?;
                (id == inst.id).then(|| {
                    let (o, d) = pixel_ray(
                        &k,
                        &cam.world_from_camera,
                        px as u32 % k.width,
                        px as u32 / k.width,
                    );
                    (o + d * t).as_vec3()
                })
            })
            .collect();
        assert!(
            pts.len() > 30 && hits.len() > 30,
            "{} barely visible",
            inst.name
        );
        let mean = |v: &[Vec3]| v.iter().copied().sum::<Vec3>() / v.len() as f32;
        let err = mean(&pts).distance(mean(&hits));
        assert!(
            err < 0.002,
            "{}: centroid off by {err} m ({} vs {} points)",
            inst.name,
            pts.len(),
            hits.len()
        );
    }
}

#[test]
fn a_renderer_cleared_for_another_world_draws_it_as_a_fresh_one_does() {
    let world_of = |objects: &str| {
        let (_dir, path) = temp_scene(&small_scene("reuse", objects));
        let scene = Scene::load(&path).unwrap();
        (SimWorld::from_scene(&scene).unwrap(), scene.camera)
    };
    let (first, _) =
        world_of("[[object]]\nname = \"b\"\nkind = \"cracker_box\"\nposition = [0.1, 0.1]\n");
    // Round shapes are ray-cast on a shared proxy mesh: the case a reset must not break.
    let (second, cam) = world_of(
        "[[object]]\nname = \"ball\"\nkind = \"orange\"\nposition = [0.0, -0.1]\n\
         [[object]]\nname = \"can\"\nkind = \"soda_can\"\nposition = [0.1, 0.15]\n",
    );
    let mut reused = Renderer::new(cam.intrinsics).unwrap();
    reused.render(&first, &cam.world_from_camera).unwrap();
    reused.clear_geometry();
    let a = reused.render(&second, &cam.world_from_camera).unwrap();
    let b = Renderer::new(cam.intrinsics)
        .unwrap()
        .render(&second, &cam.world_from_camera)
        .unwrap();
    assert!(a.ids.contains(&2) && a.ids.contains(&3));
    assert_eq!(a.ids, b.ids);
    assert_eq!(a.depth, b.depth);
    assert_eq!(a.color, b.color);
}

/// Compositing over the cached static background gives the frames a full render gives, pixel for
/// pixel, over a whole episode: the arm moving, the target carried, a board moved in front of it.
#[test]
fn composited_frames_equal_full_renders_over_a_whole_episode() {
    use std::sync::Arc;
    use stovsg_episode::{EpisodeSpec, PlannerChoice, run_episode};
    use stovsg_scenario::Scenario;
    let path = stovsg_tests::repo_root().join("assets/scenarios/occlusion_after_command.toml");
    let s = Arc::new(Scenario::load(&path).unwrap());
    let dirs = [tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap()];
    let run = |full_frames: bool, dir: &std::path::Path| {
        run_episode(&EpisodeSpec {
            scenario: s.clone(),
            planner: PlannerChoice::Grounded,
            latency: None,
            seed: None,
            index: 0,
            record: Some(dir.to_path_buf()),
            encoders: stovsg_perception::learned::Encoders::lexical(),
            detector: Default::default(),
            rerun: None,
            bag: None,
            full_frames,
        })
    };
    let composited = run(false, dirs[0].path());
    let full = run(true, dirs[1].path());
    // The composited run did reuse its background, on most frames and reading back part of
    // the image, where the adapter composites at all (not on OpenGL: there both runs draw every
    // frame whole); the other drew every frame whole.
    let (c, f) = (composited.profile.frames, full.profile.frames);
    let k = stovsg_core::Intrinsics::d435i_like(64, 48).unwrap();
    if Renderer::new(k).unwrap().composites() {
        assert!(c.full == 0 && c.reused > 5 * c.rebuilt, "{c:?}");
        assert!(c.reused_pixels < c.reused_image_pixels, "{c:?}");
        assert_eq!(c.rebuilt + c.reused, f.full);
    } else {
        assert!(c.full == f.full && c.reused == 0, "{c:?}");
    }
    assert!(f.full > 100 && f.reused == 0 && f.rebuilt == 0, "{f:?}");
    // Every file of the recordings (colour PNGs, depth, ids, truth) is the same, byte for byte.
    let names = |d: &std::path::Path| {
        let mut v: Vec<_> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        v.sort();
        v
    };
    let files = names(dirs[0].path());
    assert_eq!(files, names(dirs[1].path()));
    assert!(files.len() > 100, "{} files", files.len());
    for name in files {
        let (a, b) = (dirs[0].path().join(&name), dirs[1].path().join(&name));
        assert!(
            std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(),
            "{name:?} differs"
        );
    }
    assert_eq!(
        serde_json::to_string(&composited.record).unwrap(),
        serde_json::to_string(&full.record).unwrap()
    );
}
