//! A rendered recording written as a ROS 2 bag reads back into the same frames, and its graph
//! scores the same as the folder's.

use stovsg_formats::bag::{BagReader, Topics};
use stovsg_formats::recording_graph::{self as graph, Input};
use stovsg_formats::render_scene::{RenderJob, run};
use stovsg_perception::learned::Encoders;
use stovsg_perception::recording::RecordingReader;

#[test]
fn a_rendered_bag_reads_back_as_its_folder_and_scores_the_same() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec");
    let bag_path = dir.path().join("rec.mcap");
    let job = RenderJob {
        scene: stovsg_tests::repo_root().join("assets/scenes/tabletop.toml"),
        out: out.clone(),
        frames: 6,
        size: None,
        noise: true,
        seed: None,
        bag: Some(bag_path.clone()),
    };
    run(&job, |_, _| {}).unwrap();
    let rec = RecordingReader::open(&out).unwrap();
    let bag = BagReader::open(&bag_path, &Topics::default()).unwrap();
    assert_eq!(bag.len(), rec.len());
    assert_eq!(bag.intrinsics, rec.manifest.intrinsics);
    let info = bag.info.as_ref().unwrap();
    assert_eq!((info.seed, info.noise), (rec.manifest.seed, true));
    assert_eq!(info.instances, rec.instances);
    assert_eq!(bag.truth.len(), rec.len());
    for (k, f) in bag.frames().enumerate() {
        let f = f.unwrap();
        let g = rec.frame(k).unwrap();
        assert_eq!(f.index, g.index);
        assert!((f.capture_time - g.capture_time).abs() < 1e-9);
        assert_eq!(f.color, g.color, "frame {k} colour");
        assert_eq!(
            f.depth, g.depth,
            "frame {k} depth (whole millimetres both ways)"
        );
        assert_eq!(f.ids, g.ids, "frame {k} ids");
        let (p, q) = (f.world_from_camera, g.world_from_camera);
        assert!((p.translation - q.translation).length() < 1e-6);
        assert!(p.rotation.dot(q.rotation).abs() > 1.0 - 1e-6);
    }

    let enc = Encoders::lexical();
    let from_folder = graph::eval(&Input::Folder(out), &enc, None).unwrap();
    let from_bag = graph::eval(&Input::Bag(bag_path, Box::default()), &enc, None).unwrap();
    assert!(from_folder.report.scored());
    assert_eq!(
        serde_json::to_value(&from_folder.report).unwrap(),
        serde_json::to_value(&from_bag.report).unwrap()
    );
    assert_eq!(from_bag.frames, 6);
    assert!(from_bag.bad_frames.is_empty());
}
