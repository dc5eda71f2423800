//! A recording written by `stovsg render` reads back as the frames that were captured, and a
//! damaged recording is reported file by file.

use stovsg_formats::render_scene::{RenderJob, run};
use stovsg_perception::recording::RecordingReader;
use stovsg_robot_sim::SimScene;
use stovsg_sim::{Renderer, RgbdSensor, Scene, SensorNoise};
use stovsg_tests::tabletop;

#[test]
fn recordings_read_back_as_captured_and_damage_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec");
    let job = RenderJob {
        scene: tabletop(),
        out: out.clone(),
        frames: 3,
        size: None,
        noise: true,
        seed: None,
        bag: None,
    };
    run(&job, |_, _| {}).unwrap();
    // The same frames captured directly.
    let scene = Scene::load(&tabletop()).unwrap();
    let mut sim = SimScene::new(&scene).unwrap();
    let sensor = RgbdSensor::new(scene.camera, SensorNoise::default(), scene.seed);
    let mut r = Renderer::new(scene.camera.intrinsics).unwrap();
    let rec = RecordingReader::open(&out).unwrap();
    assert_eq!(rec.len(), 3);
    assert_eq!(rec.instances.len(), 31);
    for n in 0..3u64 {
        sim.step_until(scene.camera.frame_time(n));
        let want = sensor.capture(&mut r, &sim.world, n).unwrap();
        let got = rec.frame(n as usize).unwrap();
        assert_eq!(got.color, want.color);
        assert_eq!(got.ids, want.ids);
        assert_eq!(got.capture_time, want.capture_time);
        let worst = got
            .depth
            .iter()
            .zip(&want.depth)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(worst < 1e-6, "depth differs by {worst}");
    }
    // Damage: a missing depth image, a truncated id file, a broken manifest.
    std::fs::remove_file(out.join("depth_000001.png")).unwrap();
    let e = rec.frame(1).unwrap_err().to_string();
    assert!(e.contains("depth_000001.png"), "{e}");
    let ids = out.join("ids_000002.npy");
    let bytes = std::fs::read(&ids).unwrap();
    std::fs::write(&ids, &bytes[..bytes.len() / 2]).unwrap();
    let e = rec.frame(2).unwrap_err().to_string();
    assert!(e.contains("ids_000002.npy") && e.contains("byte"), "{e}");
    assert!(rec.frame(7).is_err());
    std::fs::write(out.join("camera.json"), "{ \"format\": 3 }").unwrap();
    let e = RecordingReader::open(&out).unwrap_err().to_string();
    assert!(e.contains("camera.json"), "{e}");
}
