//! The xArm protocol codec against every frame in `tests/data/xarm-vectors.json` (a copy of
//! `shared/reference/xarm-vectors.json`, captured from UFACTORY's Python SDK 1.18.4), and a
//! decoder that never panics on arbitrary bytes. (The emulated controller's answers to the same
//! session are tested in `robot/sim`.)

use std::path::Path;

use proptest::prelude::*;
use stovsg_robot::xarm::command::{Command, VersionInfo};
use stovsg_robot::xarm::gripper::ModbusRequest;
use stovsg_robot::xarm::report::{Report, ReportKind};
use stovsg_robot::xarm::wire::{Feedback, FrameReader, RawFrame, Response, f32s};

fn vectors() -> Vec<serde_json::Value> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/xarm-vectors.json");
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn hex(s: &str) -> Vec<u8> {
    (0..s.len() / 2)
        .map(|i| u8::from_str_radix(&s[2 * i..2 * i + 2], 16).unwrap())
        .collect()
}

/// The single frame in `bytes` (all bytes consumed).
fn one_frame(bytes: &[u8]) -> RawFrame {
    let mut r = FrameReader::new();
    r.push(bytes);
    let f = r.next_frame().unwrap().expect("a whole frame");
    assert_eq!(r.pending(), 0, "bytes left after the frame");
    f
}

#[test]
fn every_captured_frame_decodes_and_encodes_back_to_the_same_bytes() {
    let v = vectors();
    assert_eq!(v.len(), 104);
    let (mut requests, mut responses, mut feedback, mut reports) = (0, 0, 0, 0);
    for x in &v {
        let name = x["register_name"].as_str().unwrap();
        let what = format!("{} / {}", x["session"], x["command"]);
        if let Some(req) = x["request_hex"].as_str().filter(|s| !s.is_empty()) {
            let bytes = hex(req);
            let f = one_frame(&bytes);
            assert_eq!(f.encode(), bytes, "{what}");
            if f.protocol != 1 {
                let cmd = Command::decode(f.register(), &f.body[1..])
                    .unwrap_or_else(|e| panic!("{what}: {e}"));
                assert!(
                    !matches!(cmd, Command::Other { .. }),
                    "{what}: register {} is not typed",
                    f.register()
                );
                let mut body = vec![cmd.register()];
                body.extend(cmd.params());
                assert_eq!(body, f.body, "{what}: typed re-encoding");
                if let Command::Rs485 { pdu, .. } = &cmd {
                    let m = ModbusRequest::decode(pdu).unwrap();
                    assert_eq!(&m.encode(), pdu, "{what}");
                }
            }
            requests += 1;
        }
        let Some(resp) = x["response_hex"].as_str().filter(|s| !s.is_empty()) else {
            continue;
        };
        let bytes = hex(resp);
        if name == "REPORT" {
            let r = Report::decode(&bytes).unwrap_or_else(|e| panic!("{what}: {e}"));
            assert_eq!(r.encode(), bytes, "{what}");
            assert_eq!(r.kind.frame_len(), bytes.len(), "{what}");
            reports += 1;
            continue;
        }
        let f = one_frame(&bytes);
        if f.register() == 0xFF {
            let fb = Feedback::from_raw(&f).unwrap();
            assert_eq!(fb.to_raw().encode(), bytes, "{what}");
            assert_eq!(
                fb.kind, 2,
                "{what}: the captured feedback frames are 'finished'"
            );
            feedback += 1;
        } else {
            let r = Response::from_raw(&f).unwrap();
            assert_eq!(r.to_raw().encode(), bytes, "{what}");
            responses += 1;
        }
    }
    assert_eq!((requests, responses, feedback, reports), (90, 89, 6, 8));
}

#[test]
fn typed_fields_read_as_the_sdk_reads_them() {
    let v = vectors();
    let find = |session: &str, name: &str| {
        v.iter()
            .find(|x| x["session"] == session && x["register_name"] == name)
            .unwrap()
    };
    // GET_VERSION: "6,6,XI1304,AC1304,v2.3.0".
    let r = Response::from_raw(&one_frame(&hex(
        find("modern_fw_v2.3.0", "GET_VERSION")["response_hex"]
            .as_str()
            .unwrap(),
    )))
    .unwrap();
    let ver = VersionInfo::parse(&r.data).unwrap();
    assert_eq!((ver.axes, ver.robot_type, ver.firmware), (6, 6, (2, 3, 0)));
    assert_eq!(ver.encode(), r.data);
    // MOVE_JOINT to [10, -10, -20, 0, 30, 0]° at 60°/s, 500°/s².
    let f = one_frame(&hex(find("modern_fw_v2.3.0", "MOVE_JOINT")["request_hex"]
        .as_str()
        .unwrap()));
    let Command::MoveJoint {
        joints,
        speed,
        accel,
        ..
    } = Command::decode(f.register(), &f.body[1..]).unwrap()
    else {
        panic!("not a MOVE_JOINT")
    };
    let deg: Vec<f32> = joints.iter().map(|j| j.to_degrees()).collect();
    for (a, b) in deg.iter().zip([10.0, -10.0, -20.0, 0.0, 30.0, 0.0, 0.0]) {
        assert!((a - b).abs() < 1e-3, "{deg:?}");
    }
    assert!((speed.to_degrees() - 60.0).abs() < 1e-3 && (accel.to_degrees() - 500.0).abs() < 1e-2);
    // The legacy 9-float MOVE_LINE and the ≥ 1.11.100 10-float + 3-byte one.
    for (session, extended) in [("legacy_fw_v1.8.0", false), ("modern_fw_v2.3.0", true)] {
        let f = one_frame(&hex(find(session, "MOVE_LINE")["request_hex"]
            .as_str()
            .unwrap()));
        match Command::decode(f.register(), &f.body[1..]).unwrap() {
            Command::MoveLine {
                pose, extended: e, ..
            } => {
                assert!(
                    (pose[0] - 300.0).abs() < 1e-3 && (pose[3] - std::f32::consts::PI).abs() < 1e-5
                );
                assert_eq!(e.is_some(), extended, "{session}");
            }
            other => panic!("{other:?}"),
        }
    }
    // The synthetic report frames: idle, position mode, motors 1–6 on, the same joints.
    for x in v.iter().filter(|x| x["session"] == "synthetic") {
        let r = Report::decode(&hex(x["response_hex"].as_str().unwrap())).unwrap();
        assert_eq!((r.state, r.mode, r.cmdnum), (2, 0, 0));
        assert!((r.joints[4].to_degrees() - 30.0).abs() < 1e-3);
        if r.kind != ReportKind::Real {
            assert_eq!((r.enabled, r.error, r.warn), (0x3F, 0, 0));
            assert_eq!(r.gravity, [0.0, 0.0, -1.0]);
        }
        if r.kind == ReportKind::Rich {
            assert_eq!(
                (r.robot_type, r.axes, r.firmware.as_str()),
                (6, 6, "v2.3.0")
            );
            assert!(!r.is_simulation);
            assert!((r.joint_limits[4] - std::f32::consts::PI).abs() < 1e-6);
        }
    }
    // A fresh report of each kind has the length and field ranges the SDK checks.
    for kind in [ReportKind::Normal, ReportKind::Rich, ReportKind::Real] {
        let bytes = Report::new(kind).encode();
        assert_eq!(bytes.len(), kind.frame_len());
        assert_eq!(Report::decode(&bytes).unwrap().encode(), bytes);
    }
    // GET_JOINT_POS answers 7 floats.
    let r = Response::from_raw(&one_frame(&hex(find("modern_fw_v2.3.0", "GET_JOINT_POS")
        ["response_hex"]
        .as_str()
        .unwrap())))
    .unwrap();
    assert_eq!(f32s(&r.data).len(), 7);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    /// Arbitrary bytes, fed in arbitrary pieces: frames, errors or "need more", never a panic;
    /// every frame decodes to a command, a response, a feedback frame or a typed error.
    #[test]
    fn the_decoders_never_panic_on_arbitrary_bytes(
        bytes in proptest::collection::vec(any::<u8>(), 0..600),
        cut in 0usize..600,
    ) {
        let mut r = FrameReader::new();
        let cut = cut.min(bytes.len());
        r.push(&bytes[..cut]);
        let mut first = r.next_frame();
        r.push(&bytes[cut..]);
        while let Ok(Some(f)) = first {
            let _ = Command::decode(f.register(), f.body.get(1..).unwrap_or(&[]));
            let _ = Response::from_raw(&f);
            let _ = Feedback::from_raw(&f);
            first = r.next_frame();
        }
        let _ = Report::decode(&bytes);
        let _ = VersionInfo::parse(&bytes);
        let _ = ModbusRequest::decode(&bytes);
        if bytes.len() > 4 {
            // A report-sized buffer with a valid length field and random contents.
            let mut rep = bytes.clone();
            rep.resize(587, 0);
            rep[..4].copy_from_slice(&587u32.to_be_bytes());
            let _ = Report::decode(&rep);
        }
    }
}
