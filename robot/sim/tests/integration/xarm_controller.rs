//! The emulator's controller answering a recorded SDK session (`robot/tests/data/xarm-vectors.json`)
//! byte for byte where the answer does not depend on the arm's pose, and any request without a
//! panic.

use std::path::Path;

use proptest::prelude::*;
use stovsg_robot::xarm::command::Command;
use stovsg_robot::xarm::wire::{FrameReader, RawFrame};
use stovsg_robot_sim::xarm::controller::Controller;
use stovsg_robot_sim::xarm::emulator::answer;

fn vectors() -> Vec<serde_json::Value> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/xarm-vectors.json");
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

/// The registers whose recorded answer does not depend on the arm's pose or on timing.
const POSE_FREE: &[&str] = &[
    "GET_VERSION",
    "GET_ROBOT_SN",
    "GET_ERROR",
    "GET_CMDNUM",
    "CLEAN_ERR",
    "CLEAN_WAR",
    "MOTION_EN",
    "SET_MODE",
    "SET_STATE",
    "SET_TCP_MAXACC",
    "SET_TCP_JERK",
    "SET_JOINT_MAXACC",
    "SET_FEEDBACK_TYPE",
    "TGPIO_R16B",
];

#[test]
fn the_emulated_controller_answers_a_recorded_sdk_session_like_the_capture() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/tabletop.toml");
    let mut c = Controller::from_scene(&scene).unwrap();
    let mut compared = 0;
    // Up to the first move (after it, state and cmdnum depend on timing).
    for x in vectors()
        .iter()
        .filter(|x| x["session"] == "modern_fw_v2.3.0")
        .take_while(|x| x["register_name"] != "MOVE_JOINT")
    {
        let Some(req) = x["request_hex"].as_str().filter(|s| !s.is_empty()) else {
            continue;
        };
        let reply = answer(&mut c, &one_frame(&hex(req)));
        let name = x["register_name"].as_str().unwrap();
        let want = x["response_hex"].as_str().unwrap();
        match reply {
            None => assert_eq!(name, "HEARTBEAT"),
            Some(r) => {
                let got = r.to_raw().encode();
                if POSE_FREE.contains(&name) || name == "GET_STATE" {
                    assert_eq!(got, hex(want), "{}: {}", x["command"], name);
                    compared += 1;
                }
            }
        }
    }
    eprintln!("compared {compared} answers byte for byte");
    assert!(compared >= 15, "compared {compared}");
    // Two states a session starts from: stopped with motors off, idle once enabled and started.
    assert_eq!(c.state(), 2);
}

fn shared_controller() -> &'static std::sync::Mutex<Controller> {
    static C: std::sync::OnceLock<std::sync::Mutex<Controller>> = std::sync::OnceLock::new();
    C.get_or_init(|| std::sync::Mutex::new(crate::ready_tabletop_controller()))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    /// Any register with any parameters (NaN, infinities, huge joint targets, odd lengths) is
    /// answered without a panic, echoing the register, and the controller keeps stepping.
    #[test]
    fn the_controller_answers_any_request_without_panicking(
        register in any::<u8>(),
        params in proptest::collection::vec(any::<u8>(), 0..64),
        floats in proptest::collection::vec(any::<f32>(), 10),
        as_move in any::<bool>(),
    ) {
        let mut c = shared_controller().lock().unwrap_or_else(|p| p.into_inner());
        let body = if as_move {
            // A well-formed MOVE_JOINT or MOVE_SERVOJ with arbitrary floats.
            let mut b = vec![if register % 2 == 0 { 23 } else { 29 }];
            b.extend(stovsg_robot::xarm::wire::f32_bytes(&floats));
            b
        } else {
            let mut b = vec![register];
            b.extend(&params);
            b
        };
        let f = RawFrame { transaction: 7, protocol: 3, body: body.clone() };
        let r = answer(&mut c, &f).expect("protocol 3 is answered");
        prop_assert_eq!(r.register, body[0]);
        prop_assert_eq!(r.transaction, 7);
        for _ in 0..3 {
            c.tick();
        }
        // Recover from whatever the request did, for the next case.
        c.handle(&Command::CleanError);
        c.handle(&Command::CleanWarning);
        c.handle(&Command::SetMode { mode: 0, detection: Some(0) });
        c.handle(&Command::MotionEnable { servo: 8, enable: true });
        c.handle(&Command::SetState(0));
    }
}
