//! Our xArm driver against our emulator, over TCP on the loopback interface: the robot issue's
//! pick-and-place trials end to end with the same outcomes as on the simulated arm directly, and
//! the failure cases: partial frames, wrong lengths, unknown registers, a client that disconnects
//! mid-move, a controller that stops answering.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use stovsg_robot::trajectory::joint_move;
use stovsg_robot::xarm::command::Command;
use stovsg_robot::xarm::driver::{DriverConfig, MotionMode, XArmDriver, XArmError};
use stovsg_robot::xarm::wire::{FrameReader, RawFrame, Response, STATUS_INVALID};
use stovsg_robot::{Arm, Gripper, Limited, RobotError, RobotModel};
use stovsg_robot_sim::pick_bench;
use stovsg_robot_sim::xarm::Controller;
use stovsg_robot_sim::xarm::emulator::{Emulator, EmulatorConfig};
use stovsg_robot_sim::xarm::pick::trial_through_emulator;

fn assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets")
}

fn config(scale: f64) -> EmulatorConfig {
    EmulatorConfig {
        port: 0,
        report_port: 0,
        time_scale: scale,
        ..EmulatorConfig::default()
    }
}

fn driver_config(em: &Emulator) -> DriverConfig {
    DriverConfig {
        port: em.command_addr.port(),
        report_port: em.report_addr.port(),
        ..DriverConfig::new("127.0.0.1")
    }
}

fn tabletop_emulator(scale: f64) -> (Emulator, RobotModel) {
    let c = Controller::from_scene(&assets().join("scenes/tabletop.toml")).unwrap();
    let model = RobotModel::xarm6(&assets()).unwrap();
    (Emulator::start(c, &config(scale)).unwrap(), model)
}

#[test]
fn pick_and_place_through_tcp_matches_the_direct_sim_backend() {
    let trials = 6;
    let direct = pick_bench::run(&assets(), trials, 1, |_| {}).unwrap();
    let tcp = pick_bench::run_with(
        &assets(),
        trials,
        1,
        |_| {},
        |trial, model| trial_through_emulator(trial, model, 4.0, MotionMode::PointToPoint),
    )
    .unwrap();
    let show = |r: &pick_bench::PickReport| {
        r.results
            .iter()
            .map(|t| format!("{} {}", t.object, t.failure.as_deref().unwrap_or("ok")))
            .collect::<Vec<_>>()
    };
    eprintln!("direct: {:?}\ntcp:    {:?}", show(&direct), show(&tcp));
    assert!(direct.successes >= trials - 1, "{:?}", show(&direct));
    assert_eq!(
        tcp.successes, direct.successes,
        "same success rate through TCP"
    );
}

/// A raw client of the emulator's command port.
struct Raw {
    s: TcpStream,
    reader: FrameReader,
    tid: u16,
}

impl Raw {
    fn new(em: &Emulator) -> Self {
        let s = TcpStream::connect(em.command_addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(3))).unwrap();
        Self {
            s,
            reader: FrameReader::new(),
            tid: 0,
        }
    }

    fn frame(&mut self, cmd: &Command) -> Vec<u8> {
        self.tid += 1;
        let mut body = vec![cmd.register()];
        body.extend(cmd.params());
        RawFrame {
            transaction: self.tid,
            protocol: 3,
            body,
        }
        .encode()
    }

    fn read(&mut self) -> Option<Response> {
        let mut buf = [0u8; 1024];
        loop {
            if let Some(f) = self.reader.next_frame().unwrap() {
                return Some(Response::from_raw(&f).unwrap());
            }
            match self.s.read(&mut buf) {
                Ok(0) | Err(_) => return None,
                Ok(n) => self.reader.push(&buf[..n]),
            }
        }
    }

    fn call(&mut self, cmd: &Command) -> Response {
        let f = self.frame(cmd);
        self.s.write_all(&f).unwrap();
        self.read().expect("an answer")
    }
}

fn deg(d: [f32; 6]) -> [f32; 7] {
    let mut j = [0.0; 7];
    for (a, b) in j.iter_mut().zip(d) {
        *a = b.to_radians();
    }
    j
}

#[test]
fn partial_frames_wrong_lengths_and_unknown_registers() {
    let (em, _) = tabletop_emulator(2.0);
    let mut a = Raw::new(&em);
    // A request written one byte at a time is answered once whole.
    let f = a.frame(&Command::GetVersion);
    for b in &f {
        a.s.write_all(&[*b]).unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
    let r = a.read().unwrap();
    assert_eq!((r.transaction, r.register), (1, 1));
    assert!(String::from_utf8_lossy(&r.data).starts_with("6,6,XI1304,AC1304,v2.3.0"));
    // An unknown register is answered, flagged invalid, and the connection stays usable.
    let r = a.call(&Command::Other {
        register: 200,
        params: vec![1, 2, 3],
    });
    assert_eq!(r.register, 200);
    assert_ne!(r.status & STATUS_INVALID, 0);
    // A known register with parameters it never takes: invalid, no data.
    let mut bad = a.frame(&Command::SetState(0));
    bad.push(9);
    bad[5] += 1;
    a.s.write_all(&bad).unwrap();
    let r = a.read().unwrap();
    assert_ne!(r.status & STATUS_INVALID, 0);
    assert_eq!(a.call(&Command::GetState).data, vec![4]);
    // A zero length field cannot be re-synchronised: that client is closed ...
    let mut b = Raw::new(&em);
    b.s.write_all(&[0, 1, 0, 3, 0, 0, 13]).unwrap();
    assert!(
        b.read().is_none(),
        "the emulator closes a client it cannot frame"
    );
    // ... and the other client is not disturbed.
    assert_eq!(a.call(&Command::GetState).data, vec![4]);
    // Clients beyond the bound are closed at once; the others stay.
    let extra: Vec<Raw> = (0..4).map(|_| Raw::new(&em)).collect();
    std::thread::sleep(Duration::from_millis(100));
    let mut last = extra.into_iter().last().unwrap();
    assert!(last.read().is_none(), "a fifth client is refused");
    assert_eq!(a.call(&Command::GetState).data, vec![4]);
}

#[test]
fn a_client_that_disconnects_mid_move_leaves_the_move_to_finish() {
    let (em, _) = tabletop_emulator(4.0);
    // A free move (the soak's driver target, which touches nothing in the scene).
    let goal = crate::tabletop_moves().soak.driver.map(|d| d as f32);
    {
        let mut a = Raw::new(&em);
        a.call(&Command::MotionEnable {
            servo: 8,
            enable: true,
        });
        a.call(&Command::SetMode {
            mode: 0,
            detection: Some(0),
        });
        a.call(&Command::SetState(0));
        let r = a.call(&Command::MoveJoint {
            joints: deg(goal),
            speed: 0.5,
            accel: 5.0,
            mvtime: 0.0,
            check: None,
        });
        assert_eq!(r.status, 0);
        assert_eq!(a.call(&Command::GetState).data, vec![1]);
        // Gone without a word.
    }
    let mut b = Raw::new(&em);
    let t = Instant::now();
    while b.call(&Command::GetState).data != vec![2] {
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "the move never finished"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let q = stovsg_robot::xarm::wire::f32s(&b.call(&Command::GetJointPos(None)).data);
    for (got, want) in q.iter().zip(goal) {
        assert!((got.to_degrees() - want).abs() < 0.5, "{q:?}");
    }
}

#[test]
fn the_driver_moves_streams_reads_back_and_refuses_limits_before_sending() {
    let (em, model) = tabletop_emulator(4.0);
    for motion in [MotionMode::PointToPoint, MotionMode::Servo] {
        // The controller's caps, checked by the limits wrapper every executor puts around an arm.
        let caps = stovsg_robot::skills::joint_limits(
            &model,
            stovsg_robot::xarm::command::MAX_JOINT_SPEED,
            stovsg_robot::xarm::command::MAX_JOINT_ACCEL,
        );
        let driver = XArmDriver::connect(
            DriverConfig {
                motion,
                ..driver_config(&em)
            },
            &model,
        )
        .unwrap();
        let mut d = Limited::new(driver, caps);
        assert_eq!(d.version.firmware, (2, 3, 0));
        let q0 = d.current_joint_positions().unwrap();
        let mut goal = q0.clone();
        goal[0] += 0.3;
        goal[4] -= 0.2;
        let limits = stovsg_robot::skills::joint_limits(&model, 1.0, 4.0);
        let traj = joint_move(&d.joint_names(), &limits, &q0, &goal, 0.01);
        let m = d.send_joint_trajectory(traj).unwrap();
        d.wait_until_reached(m, 0.01, 10.0).unwrap();
        let q = d.current_joint_positions().unwrap();
        assert!((q[0] - goal[0]).abs() < 0.01, "{motion:?}: {q:?}");
        let (p, _) = d.tcp_pose().unwrap();
        assert!(p[0].abs() < 1.0 && p[2] > 0.0, "{p:?}");
        // Back, then a goal past J2's limit: refused before anything is sent.
        let back = joint_move(&d.joint_names(), &limits, &q, &q0, 0.01);
        let m = d.send_joint_trajectory(back).unwrap();
        d.wait_until_reached(m, 0.01, 10.0).unwrap();
        let mut beyond = q0.clone();
        beyond[1] = 3.0;
        let traj = joint_move(&d.joint_names(), &limits, &q0, &beyond, 0.01);
        assert!(matches!(
            d.send_joint_trajectory(traj),
            Err(RobotError::Trajectory(_))
        ));
        assert_eq!(em.with_controller(|c| c.state()), 2, "nothing was queued");
    }
    // The gripper: open, close on nothing, read back.
    let mut d = XArmDriver::connect(driver_config(&em), &model).unwrap();
    let open = d.gripper_open(15.0, 10.0).unwrap();
    assert!(
        (open.width - d.gripper_max_width()).abs() < 2e-3,
        "{open:?}"
    );
    let closed = d.gripper_close(15.0, 10.0).unwrap();
    assert!(closed.width < 2e-3 && !closed.holding, "{closed:?}");
}

#[test]
fn a_controller_that_stops_answering_is_a_typed_error_and_the_arm_is_told_to_stop() {
    // A fake controller: answers `answer_first` requests through a real controller model,
    // then reads and ignores everything; its report port streams idle frames.
    fn fake(answer_first: usize) -> (u16, u16, std::sync::Arc<std::sync::Mutex<Vec<u8>>>) {
        let cmd = TcpListener::bind("127.0.0.1:0").unwrap();
        let rep = TcpListener::bind("127.0.0.1:0").unwrap();
        let ports = (
            cmd.local_addr().unwrap().port(),
            rep.local_addr().unwrap().port(),
        );
        let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let log = seen.clone();
        std::thread::spawn(move || {
            let (mut s, _) = cmd.accept().unwrap();
            let mut c = Controller::from_scene(&assets().join("scenes/tabletop.toml")).unwrap();
            let mut reader = FrameReader::new();
            let mut buf = [0u8; 1024];
            let mut n_answered = 0;
            while let Ok(n) = s.read(&mut buf) {
                if n == 0 {
                    return;
                }
                reader.push(&buf[..n]);
                while let Ok(Some(f)) = reader.next_frame() {
                    log.lock().unwrap().push(f.register());
                    if n_answered < answer_first {
                        n_answered += 1;
                        if let Some(r) = stovsg_robot_sim::xarm::emulator::answer(&mut c, &f) {
                            let _ = s.write_all(&r.to_raw().encode());
                        }
                    }
                }
            }
        });
        std::thread::spawn(move || {
            let (mut s, _) = rep.accept().unwrap();
            let frame =
                stovsg_robot::xarm::Report::new(stovsg_robot::xarm::ReportKind::Rich).encode();
            while s.write_all(&frame).is_ok() {
                std::thread::sleep(Duration::from_millis(100));
            }
        });
        (ports.0, ports.1, seen)
    }
    let model = RobotModel::xarm6(&assets()).unwrap();
    let cfg = |(port, report_port): (u16, u16)| DriverConfig {
        port,
        report_port,
        timeout: Duration::from_millis(300),
        ..DriverConfig::new("127.0.0.1")
    };
    // Silent from the start: connect fails on GET_VERSION.
    let (p, r, _) = fake(0);
    match XArmDriver::connect(cfg((p, r)), &model) {
        Err(XArmError::Timeout { register, .. }) => assert_eq!(register, 1),
        other => panic!("expected a timeout, got {:?}", other.map(|_| ())),
    }
    // Silent after the set-up (version, clean error and warning, enable, mode, state): the next
    // request times out, the driver tries to stop the arm, the caller gets a typed error.
    let (p, r, seen) = fake(6);
    let mut d = XArmDriver::connect(cfg((p, r)), &model).unwrap();
    match d.current_joint_positions() {
        Err(RobotError::Controller(msg)) => assert!(msg.contains("no answer"), "{msg}"),
        other => panic!("expected a controller error, got {other:?}"),
    }
    std::thread::sleep(Duration::from_millis(50));
    let regs = seen.lock().unwrap().clone();
    assert_eq!(
        regs.last(),
        Some(&12),
        "a SET_STATE (stop) after the timeout: {regs:?}"
    );
}

#[test]
fn a_move_into_the_table_is_a_typed_collision_for_the_driver() {
    let (em, model) = tabletop_emulator(4.0);
    let driver = XArmDriver::connect(driver_config(&em), &model).unwrap();
    let mut d = driver;
    let q0 = d.current_joint_positions().unwrap();
    // Link6 3 cm below the table top (robot ik 0.4 0 -0.03 1 0 0 0).
    let into_table = vec![0.0, 0.866003, -0.851783, -0.000514, -0.01422, 0.000417];
    let limits = stovsg_robot::skills::joint_limits(&model, 1.0, 10.0);
    let traj = joint_move(&d.joint_names(), &limits, &q0, &into_table, 0.01);
    let res = d
        .send_joint_trajectory(traj)
        .and_then(|m| d.wait_until_reached(m, 0.01, 20.0));
    match res {
        Err(RobotError::Collision(why)) => assert!(why.contains("C31"), "{why}"),
        other => panic!("expected a collision, got {other:?}"),
    }
    // Refused while the fault stands; moves again once it is cleared.
    let q1 = d.current_joint_positions().unwrap();
    let back = joint_move(&d.joint_names(), &limits, &q1, &q0, 0.01);
    let refused = d
        .send_joint_trajectory(back.clone())
        .and_then(|m| d.wait_until_reached(m, 0.01, 20.0));
    assert!(refused.is_err(), "moved with C31 standing: {refused:?}");
    d.clear_fault().unwrap();
    let q1 = d.current_joint_positions().unwrap();
    let back = joint_move(&d.joint_names(), &limits, &q1, &q0, 0.01);
    d.send_joint_trajectory(back)
        .and_then(|m| d.wait_until_reached(m, 0.01, 20.0))
        .unwrap();
}
