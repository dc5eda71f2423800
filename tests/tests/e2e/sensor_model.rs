//! The sensor model's noise level and the byte-for-byte determinism of rendered episodes.

use std::path::Path;

use stovsg_formats::render_scene::{RenderJob, run};
use stovsg_sim::{Renderer, RgbdSensor, Scene, SensorNoise, SimWorld};
use stovsg_tests::{tabletop, temp_scene};

/// A camera looking straight down at a large table from `height` metres.
fn plane_scene(height: f32) -> String {
    format!(
        r#"
[scene]
name = "plane"
libraries = ["@LIB@"]
[table]
size = [4.0, 4.0, 0.04]
[camera]
position = [0.0, 0.0, {height}]
rpy = [3.14159265, 0.0, 0.0]
"#
    )
}

#[test]
fn depth_noise_rms_at_1_m_and_2_m_is_within_20_percent_of_spec() {
    let model = SensorNoise::default();
    for z in [1.0f32, 2.0] {
        let (_dir, path) = temp_scene(&plane_scene(z));
        let scene = Scene::load(&path).unwrap();
        let world = SimWorld::from_scene(&scene).unwrap();
        let mut renderer = Renderer::new(scene.camera.intrinsics).unwrap();
        let ideal = renderer
            .render(&world, &scene.camera.world_from_camera)
            .unwrap();
        assert!(
            ideal.depth.iter().all(|d| (d - z).abs() < 1e-5),
            "plane not at {z} m"
        );
        let mut noisy = ideal.clone();
        RgbdSensor::new(scene.camera, model, 11).apply(&mut noisy, 0);
        let diffs: Vec<f64> = noisy
            .depth
            .iter()
            .zip(&ideal.depth)
            .filter(|(n, _)| **n > 0.0)
            .map(|(n, i)| (*n - *i) as f64)
            .collect();
        assert!(
            diffs.len() > ideal.depth.len() * 9 / 10,
            "too many invalid pixels"
        );
        let rms = (diffs.iter().map(|d| d * d).sum::<f64>() / diffs.len() as f64).sqrt();
        let spec = model.depth_rms(z) as f64;
        assert!(
            (rms - spec).abs() < 0.2 * spec,
            "RMS at {z} m is {rms} m, spec {spec} m"
        );
        // 2 % of distance at 2 m, as the D435i datasheet gives.
        if z == 2.0 {
            assert!((spec - 0.04).abs() < 1e-6);
        }
    }
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn the_same_seed_gives_byte_identical_frames() {
    let out = tempfile::tempdir().unwrap();
    let job = |name: &str, seed| RenderJob {
        scene: tabletop(),
        out: out.path().join(name),
        frames: 4,
        size: None,
        noise: true,
        seed: Some(seed),
        bag: None,
    };
    run(&job("a", 5), |_, _| {}).unwrap();
    run(&job("b", 5), |_, _| {}).unwrap();
    run(&job("c", 6), |_, _| {}).unwrap();
    let (a, b, c) = (
        files(&out.path().join("a")),
        files(&out.path().join("b")),
        files(&out.path().join("c")),
    );
    // 4 frames × (colour, depth, ids png, ids npy) + camera.json + instances.json + truth.json.
    assert_eq!(a.len(), 19);
    assert_eq!(a, b, "same seed, different bytes");
    let differing: Vec<&str> = a
        .iter()
        .zip(&c)
        .filter(|(x, y)| x.1 != y.1)
        .map(|(x, _)| x.0.as_str())
        .collect();
    // Another seed changes the noisy images (and the seed in camera.json), never the ids or the
    // ground truth.
    assert!(differing.contains(&"color_000003.png") && differing.contains(&"depth_000003.png"));
    assert!(
        differing
            .iter()
            .all(|f| !f.starts_with("ids_") && *f != "truth.json"),
        "{differing:?}"
    );
}

#[test]
fn a_world_stepped_twice_renders_the_same_frames() {
    let scene = Scene::load(&tabletop()).unwrap();
    let frames = || {
        let mut world = SimWorld::from_scene(&scene).unwrap();
        let mut r = Renderer::new(scene.camera.intrinsics).unwrap();
        let sensor = RgbdSensor::new(scene.camera, SensorNoise::default(), scene.seed);
        (0..3)
            .map(|n| {
                world.step_until(scene.camera.frame_time(n * 5));
                sensor.capture(&mut r, &world, n).unwrap()
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(frames(), frames());
}
