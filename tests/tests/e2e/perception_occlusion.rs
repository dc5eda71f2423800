//! A recorded sequence (rendered, written to a recording folder and read back) through detection, lifting, features and temporal association:
//! an object hidden by an occluder that slides past, and seen again within the grace period, keeps
//! its track id. Sensor noise and the detector's noise model are on.

use std::collections::BTreeSet;

use stovsg_perception::recording::RecordingReader;
use stovsg_perception::spatial::Relation;
use stovsg_perception::tracking::TemporalLabel;
use stovsg_sim::{RecordingWriter, Renderer, RgbdSensor, Scene, SensorNoise, SimWorld};
use stovsg_tests::{gt_pipeline, temp_scene};

const SCENE: &str = r#"
[scene]
name = "occlusion"
seed = 17
libraries = ["@LIB@"]
[table]
size = [1.2, 1.2, 0.04]
centre = [0.45, 0.0]
[camera]
position = [1.3, 0.0, 0.28]
look_at = [0.45, 0.0, 0.05]
[[object]]
name = "red_mug"
kind = "mug_red"
position = [0.45, 0.0]
[[object]]
name = "blue_mug"
kind = "mug_blue"
position = [0.45, 0.22]
[[object]]
name = "occluder"
kind = "cracker_box"
position = [0.85, -0.45]
body = "kinematic"
motion = [{ t = 0.6, position = [0.85, -0.45] }, { t = 3.6, position = [0.85, 0.45] }]
"#;

#[test]
fn an_object_hidden_and_seen_again_within_the_grace_period_keeps_its_track() {
    let (_dir, path) = temp_scene(SCENE);
    let scene = Scene::load(&path).unwrap();
    let mut world = SimWorld::from_scene(&scene).unwrap();
    // Ignore the table (id 1).
    let mut pipeline = gt_pipeline(&world, scene.seed);
    let sensor = RgbdSensor::new(scene.camera, SensorNoise::default(), scene.seed);
    let mut renderer = Renderer::new(scene.camera.intrinsics).unwrap();
    let red = world.find("red_mug").unwrap().id;
    let blue = world.find("blue_mug").unwrap().id;
    // Record the sequence to a folder, as `stovsg render` does, then process it from there.
    let rec_dir = tempfile::tempdir().unwrap();
    let mut writer = RecordingWriter::create(rec_dir.path(), &scene.name, &sensor).unwrap();
    for n in 0..130 {
        world.step_until(scene.camera.frame_time(n));
        let frame = sensor.capture(&mut renderer, &world, n).unwrap();
        writer.write_with_truth(&frame, &world).unwrap();
    }
    writer.finish(&world).unwrap();
    let rec = RecordingReader::open(rec_dir.path()).unwrap();
    let mut red_seen = Vec::new();
    for k in 0..rec.len() {
        let frame = rec.frame(k).unwrap();
        // Ground truth: how much of the red mug the camera sees.
        let visible = frame
            .ids
            .as_ref()
            .unwrap()
            .iter()
            .filter(|i| **i == red.0)
            .count();
        let g = pipeline.process(&frame).unwrap();
        red_seen.push((
            visible,
            g.nodes
                .iter()
                .find(|x| x.gt_id == Some(red))
                .map(|x| x.track),
        ));
    }
    // The occluder really hid the mug for a while, and it was visible before and after.
    let hidden = red_seen.iter().filter(|(v, _)| *v == 0).count();
    assert!(hidden >= 3, "the red mug was never fully hidden");
    assert!(
        red_seen[..10].iter().all(|(v, _)| *v > 500)
            && red_seen[120..].iter().all(|(v, _)| *v > 500)
    );
    // One track for the red mug over the whole sequence, another for the blue one.
    let red_tracks: BTreeSet<_> = red_seen.iter().filter_map(|(_, t)| *t).collect();
    assert_eq!(red_tracks.len(), 1, "red mug tracks: {red_tracks:?}");
    let blue_tracks: BTreeSet<_> = pipeline
        .graphs()
        .iter()
        .flat_map(|g| {
            g.nodes
                .iter()
                .filter(|x| x.gt_id == Some(blue))
                .map(|x| x.track)
        })
        .collect();
    assert_eq!(blue_tracks.len(), 1, "blue mug tracks: {blue_tracks:?}");
    assert!(red_tracks.is_disjoint(&blue_tracks));
    // The gap produced disappeared and reappeared edges on that track.
    let track = *red_tracks.iter().next().unwrap();
    let labels: Vec<TemporalLabel> = pipeline
        .graphs()
        .iter()
        .flat_map(|g| {
            g.temporal
                .iter()
                .filter(|e| e.track == track)
                .map(|e| e.label)
        })
        .collect();
    assert!(
        labels.contains(&TemporalLabel::Disappeared) && labels.contains(&TemporalLabel::Reappeared)
    );
    // Spatial edges: from this camera (looking along −x) the blue mug, at larger y, is to the right.
    let blue_track = *blue_tracks.iter().next().unwrap();
    let g = &pipeline.graphs()[5];
    assert!(
        g.spatial.iter().any(|e| e.subject == blue_track
            && e.relation == Relation::RightOf
            && e.object == track),
        "{:?}",
        g.spatial
    );
    // Latency tags: every graph carries (τ_n, Δt_n) and nodes their observation time.
    let g = &pipeline.graphs()[40];
    assert!((g.capture_time - 40.0 / 30.0).abs() < 1e-9);
    assert!(
        g.nodes
            .iter()
            .all(|x| x.observed_at == g.capture_time + g.latency)
    );
}
