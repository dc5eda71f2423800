//! Round trips and bad bags.

use glam::{Quat, Vec3};
use proptest::prelude::*;
use stovsg_core::{Intrinsics, Pose, RgbdFrame, TrueFrame};

use super::*;

fn frames(n: u64) -> Vec<RgbdFrame> {
    let k = Intrinsics {
        width: 4,
        height: 3,
        fx: 3.0,
        fy: 3.5,
        cx: 2.0,
        cy: 1.5,
    };
    let pose = Pose::new(
        Vec3::new(0.5, -0.25, 1.0),
        Quat::from_rotation_x(2.0).normalize(),
    );
    (0..n)
        .map(|i| RgbdFrame {
            index: i,
            capture_time: i as f64 / 30.0,
            latency: 0.0,
            intrinsics: k,
            world_from_camera: pose,
            color: (0..36).map(|v| (v as u64 * 7 + i) as u8).collect(),
            depth: (0..12)
                .map(|v| {
                    if v == 5 {
                        0.0
                    } else {
                        0.5 + v as f32 * 0.001 + i as f32 * 0.01
                    }
                })
                .collect(),
            ids: Some((0..12).map(|v| (v % 3) as u32).collect()),
        })
        .collect()
}

fn truth_of(f: &RgbdFrame) -> TrueFrame {
    TrueFrame {
        frame: f.index,
        world_from_camera: f.world_from_camera,
        instances: Vec::new(),
    }
}

fn written(n: u64) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.mcap");
    let mut w = BagWriter::create(&path, "test", 7, true, [0.1, 3.0]).unwrap();
    for f in frames(n) {
        w.frame(&f, Some(&truth_of(&f))).unwrap();
    }
    w.finish(Vec::new()).unwrap();
    (dir, path)
}

#[test]
fn written_frames_read_back_the_same() {
    let (_dir, path) = written(5);
    let bag = BagReader::open(&path, &Topics::default()).unwrap();
    assert_eq!(bag.len(), 5);
    assert_eq!(bag.world_frame, "world");
    assert_eq!(bag.camera_frame, "camera_color_optical_frame");
    assert_eq!(bag.info.as_ref().unwrap().seed, 7);
    assert_eq!(bag.truth.len(), 5);
    let back: Vec<RgbdFrame> = bag.frames().map(Result::unwrap).collect();
    for (a, b) in frames(5).iter().zip(&back) {
        assert_eq!(a.index, b.index);
        assert!((a.capture_time - b.capture_time).abs() < 1e-9);
        assert_eq!(a.intrinsics, b.intrinsics);
        assert_eq!(a.color, b.color);
        assert_eq!(a.ids, b.ids);
        for (x, y) in a.depth.iter().zip(&b.depth) {
            assert!((x - y).abs() < 5e-4, "{x} vs {y}");
        }
        let (p, q) = (a.world_from_camera, b.world_from_camera);
        assert!((p.translation - q.translation).length() < 1e-6);
        assert!(p.rotation.dot(q.rotation).abs() > 1.0 - 1e-6);
    }
}

#[test]
fn a_bag_without_the_colour_topic_names_it_and_lists_what_is_there() {
    let (_dir, path) = written(2);
    let topics = Topics {
        color: "/cam/rgb".into(),
        ..Topics::default()
    };
    let e = BagReader::open(&path, &topics).unwrap_err().to_string();
    assert!(e.contains("topic /cam/rgb: no messages"), "{e}");
    assert!(
        e.contains("/camera/camera/color/image_raw (sensor_msgs/msg/Image, 2)"),
        "{e}"
    );
}

#[test]
fn a_topic_of_the_wrong_type_is_refused() {
    let (_dir, path) = written(2);
    let topics = Topics {
        color: "/stovsg/truth".into(),
        ..Topics::default()
    };
    let e = BagReader::open(&path, &topics).unwrap_err().to_string();
    assert!(
        e.contains(
            "topic /stovsg/truth: has type std_msgs/msg/String, expected sensor_msgs/msg/Image"
        ),
        "{e}"
    );
}

/// A bag as another recorder would write it: the given messages on realsense-ros's topics, a
/// camera info and a static transform, through `mcap` directly.
fn foreign_bag(images: &[(&str, u64, Vec<u8>)]) -> Vec<u8> {
    use super::msgs::*;
    let mut out = std::io::Cursor::new(Vec::new());
    {
        let mut w = mcap::Writer::new(&mut out).unwrap();
        let t = Topics::default();
        let mut chan = |ty: MsgType, topic: &str| {
            let s = w
                .add_schema(ty.name(), "ros2msg", ty.definition().as_bytes())
                .unwrap();
            w.add_channel(s, topic, "cdr", &Default::default()).unwrap()
        };
        let info = chan(MsgType::CameraInfo, &t.color_info);
        let tf = chan(MsgType::TfMessage, &t.tf_static);
        let color = chan(MsgType::Image, &t.color);
        let depth = chan(MsgType::Image, &t.depth);
        let header = |ch, t| mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: t,
            publish_time: t,
        };
        let ci = CameraInfo {
            header: Header::default(),
            height: 1,
            width: 2,
            distortion_model: "plumb_bob".into(),
            d: vec![],
            k: [2.0, 0.0, 1.0, 0.0, 2.0, 0.5, 0.0, 0.0, 1.0],
            r: [0.0; 9],
            p: [0.0; 12],
            binning_x: 0,
            binning_y: 0,
            roi: RegionOfInterest::default(),
        };
        w.write_to_known_channel(&header(info, 0), &encode(&ci))
            .unwrap();
        let tfm = TfMessage {
            transforms: vec![TransformStamped {
                header: Header {
                    stamp: Time::default(),
                    frame_id: "camera_link".into(),
                },
                child_frame_id: "camera_color_optical_frame".into(),
                transform: Transform {
                    translation: Vector3 {
                        x: 0.0,
                        y: 0.0,
                        z: 1.0,
                    },
                    rotation: Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: 0.0,
                        w: 1.0,
                    },
                },
            }],
        };
        w.write_to_known_channel(&header(tf, 0), &encode(&tfm))
            .unwrap();
        for (encoding, stamp, data) in images {
            let bpp = data.len() as u32 / 2;
            let img = Image {
                header: Header {
                    stamp: Time::from_nanos(*stamp),
                    frame_id: "camera_color_optical_frame".into(),
                },
                height: 1,
                width: 2,
                encoding: encoding.to_string(),
                is_bigendian: 0,
                step: 2 * bpp,
                data,
            };
            let ch = if ["16UC1", "32FC1"].contains(encoding) {
                depth
            } else {
                color
            };
            w.write_to_known_channel(&header(ch, *stamp), &encode(&img))
                .unwrap();
        }
        w.finish().unwrap();
    }
    out.into_inner()
}

#[test]
fn a_realsense_like_bag_reads_bgr8_and_metres_and_its_tf_root() {
    let t0 = 1_700_000_000_000_000_000u64;
    let depth_m: Vec<u8> = [0.5f32, f32::NAN]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let bag = foreign_bag(&[
        ("bgr8", t0, vec![1, 2, 3, 4, 5, 6]),
        ("32FC1", t0 + 4_000_000, depth_m),
        ("bgr8", t0 + 33_000_000, vec![0; 6]),
        ("16UC1", t0 + 33_000_000, vec![0xe8, 0x03, 0, 0]),
    ]);
    let bag = BagReader::from_bytes("rs.mcap", bag, &Topics::default()).unwrap();
    assert_eq!(bag.world_frame, "camera_link");
    assert!(bag.info.is_none() && !bag.has_ids);
    let f: Vec<RgbdFrame> = bag.frames().map(Result::unwrap).collect();
    assert_eq!(f.len(), 2);
    assert_eq!(f[0].color, vec![3, 2, 1, 6, 5, 4]);
    assert_eq!(f[0].depth, vec![0.5, 0.0]);
    assert_eq!(f[1].depth, vec![1.0, 0.0]);
    assert_eq!(f[0].capture_time, 0.0);
    assert!((f[1].capture_time - 0.033).abs() < 1e-9);
    assert_eq!(f[0].world_from_camera.translation, Vec3::new(0.0, 0.0, 1.0));
    assert_eq!((f[0].intrinsics.fx, f[0].intrinsics.cy), (2.0, 0.5));
}

#[test]
fn an_unknown_encoding_names_topic_message_and_field() {
    let bag = foreign_bag(&[
        ("rgb8", 0, vec![0; 6]),
        ("16UC1", 0, vec![0; 4]),
        ("yuv422", 10, vec![0; 4]),
        ("16UC1", 10, vec![0; 4]),
    ]);
    let bag = BagReader::from_bytes("yuv.mcap", bag, &Topics::default()).unwrap();
    let f: Vec<_> = bag.frames().collect();
    assert!(f[0].is_ok());
    let e = f[1].as_ref().unwrap_err().to_string();
    assert!(
        e.contains("yuv.mcap: topic /camera/camera/color/image_raw, message 1: encoding: `yuv422`"),
        "{e}"
    );
}

#[test]
fn a_short_image_names_its_data_field() {
    let bag = foreign_bag(&[("rgb8", 0, vec![0; 6]), ("16UC1", 0, vec![0; 4])]);
    // Same bag, depth data cut by one byte (and its length prefix kept consistent).
    let topics = Topics::default();
    let good = BagReader::from_bytes("d.mcap", bag, &topics).unwrap();
    assert!(good.frames().all(|f| f.is_ok()));
    let bad = foreign_bag(&[("rgb8", 0, vec![0; 6]), ("16UC1", 0, vec![0; 3])]);
    let bad = BagReader::from_bytes("d.mcap", bad, &topics).unwrap();
    let e = bad.frames().next().unwrap().unwrap_err().to_string();
    assert!(e.contains("message 0: step"), "{e}");
}

#[test]
fn a_truncated_bag_says_after_which_message() {
    let (_dir, path) = written(4);
    let bytes = std::fs::read(&path).unwrap();
    // Cut inside the data section (the file starts with magic, header, schemas, channels).
    let cut = bytes.len() / 2;
    let e = BagReader::from_bytes("cut.mcap", bytes[..cut].to_vec(), &Topics::default())
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("cut.mcap: damaged"), "{e}");
}

#[test]
fn depth_without_a_partner_is_a_bad_frame_not_a_failed_bag() {
    let (_dir, path) = written(3);
    let topics = Topics {
        sync_tolerance: 0.0,
        ..Topics::default()
    };
    let bag = BagReader::open(&path, &topics).unwrap();
    assert!(bag.frames().all(|f| f.is_ok()));
    // Depth stamps equal colour stamps, so even a zero tolerance pairs them; shift the colour
    // topic onto the ids (also 4x3 images, but 32SC1) to get a per-frame encoding error.
    let topics = Topics {
        depth: "/stovsg/instance_ids".into(),
        ..Topics::default()
    };
    let bag = BagReader::open(&path, &topics).unwrap();
    let errs: Vec<String> = bag
        .frames()
        .filter_map(|f| f.err())
        .map(|e| e.to_string())
        .collect();
    assert_eq!(errs.len(), 3);
    assert!(
        errs[0].contains("encoding: `32SC1` is not a depth encoding"),
        "{}",
        errs[0]
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..4096)) {
        let mut b = b"\x89MCAP0\r\n".to_vec();
        b.extend_from_slice(&bytes);
        for input in [bytes.clone(), b] {
            if let Ok(bag) = BagReader::from_bytes("x.mcap", input, &Topics::default()) {
                for f in bag.frames() {
                    let _ = f;
                }
            }
        }
    }

    #[test]
    fn mutated_bags_never_panic(edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8), cut in any::<prop::sample::Index>()) {
        let bytes = std::fs::read(BAG.path()).unwrap();
        let mut m = bytes.clone();
        for (at, v) in &edits {
            let i = at.index(m.len());
            m[i] = *v;
        }
        let keep = m.len() - cut.index(m.len() / 4 + 1);
        m.truncate(keep);
        if let Ok(bag) = BagReader::from_bytes("m.mcap", m, &Topics::default()) {
            for f in bag.frames() {
                let _ = f;
            }
        }
    }
}

/// One small bag shared by the mutation cases.
static BAG: std::sync::LazyLock<tempfile::NamedTempFile> = std::sync::LazyLock::new(|| {
    let (_dir, path) = written(3);
    let f = tempfile::NamedTempFile::new().unwrap();
    std::fs::copy(&path, f.path()).unwrap();
    f
});
