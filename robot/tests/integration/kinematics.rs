//! FK against the reference poses (pybullet on UFACTORY's URDF) and IK over random reachable poses.

use std::path::{Path, PathBuf};
use std::time::Instant;

use k::nalgebra as na;
use rand::{RngExt, SeedableRng};
use stovsg_robot::{Kinematics, KinematicsError, RobotModel, pose_error};

fn assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .join("assets")
}

fn reference() -> serde_json::Value {
    // A copy of shared/reference/xarm6-fk.json (pybullet FK of UFACTORY's URDF).
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/xarm6-fk.json");
    serde_json::from_str(&std::fs::read_to_string(p).expect("tests/data/xarm6-fk.json")).unwrap()
}

fn iso(v: &serde_json::Value) -> na::Isometry3<f64> {
    let p: Vec<f64> = serde_json::from_value(v["position"].clone()).unwrap();
    let q: Vec<f64> = serde_json::from_value(v["quaternion_xyzw"].clone()).unwrap();
    na::Isometry3::from_parts(
        na::Translation3::new(p[0], p[1], p[2]),
        na::UnitQuaternion::from_quaternion(na::Quaternion::new(q[3], q[0], q[1], q[2])),
    )
}

#[test]
fn fk_reproduces_every_reference_link_frame() {
    let model = RobotModel::xarm6(&assets()).unwrap();
    // The reference ends at the flange: use the arm up to link6.
    let flange = RobotModel::load(
        &assets().join("robots/xarm6/xarm6.urdf"),
        &assets(),
        Some("link6"),
    )
    .unwrap();
    let kin = Kinematics::new(&flange);
    let reference = reference();
    let configs = reference["configs"].as_array().unwrap();
    assert_eq!(configs.len(), 10);
    let mut checked = 0;
    for c in configs {
        let q: Vec<f64> = serde_json::from_value(c["joints"].clone()).unwrap();
        let (dp, da) = pose_error(&kin.fk(&q).unwrap(), &iso(c));
        assert!(
            dp < 1e-6 && da < 1e-6,
            "flange off by {dp} m, {da} rad for {q:?}"
        );
        let links = kin.fk_links(&q).unwrap();
        for (name, want) in c["all_link_frames"].as_object().unwrap() {
            let got = links
                .iter()
                .find(|(n, _)| n == name)
                .unwrap_or_else(|| panic!("no link {name}"))
                .1;
            let (dp, da) = pose_error(&got, &iso(want));
            // The reference link frames are float32 (about 4e-8 m rounding).
            assert!(dp < 1e-6 && da < 1e-6, "{name} off by {dp} m, {da} rad");
            checked += 1;
        }
    }
    assert_eq!(checked, 70);
    // The tool frame sits 0.172 m beyond the flange along its z axis.
    let q = [0.0; 6];
    let tcp = Kinematics::new(&model).fk(&q).unwrap();
    let fl = kin.fk(&q).unwrap();
    let d = fl.inverse() * tcp;
    assert!((d.translation.vector - na::Vector3::new(0.0, 0.0, 0.172)).norm() < 1e-9);
}

#[test]
fn ik_solves_random_reachable_poses_to_tolerance() {
    let model = RobotModel::xarm6(&assets()).unwrap();
    let kin = Kinematics::new(&model);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    let current = vec![0.0, -0.3, -0.8, 0.0, 1.1, 0.0];
    let (mut solved, mut times) = (0, Vec::new());
    let n = 1000;
    for _ in 0..n {
        let q: Vec<f64> = kin
            .joints()
            .iter()
            .map(|j| rng.random_range(j.lower.max(-3.1)..j.upper.min(3.1)))
            .collect();
        let target = kin.fk(&q).unwrap();
        let t = Instant::now();
        let r = kin.ik(&target, &current);
        times.push(t.elapsed().as_secs_f64());
        if let Ok(sol) = r {
            kin.check(&sol).unwrap();
            let (dp, da) = pose_error(&kin.fk(&sol).unwrap(), &target);
            assert!(
                dp <= 1e-4 && da <= 1e-3,
                "returned a solution off by {dp} m, {da} rad"
            );
            solved += 1;
        }
    }
    times.sort_by(f64::total_cmp);
    eprintln!(
        "IK solved {solved}/{n}; median {:.0} µs",
        times[n / 2] * 1e6
    );
    assert!(solved * 1000 >= 995 * n, "solved only {solved} of {n}");
}

#[test]
fn bad_input_gives_clear_errors() {
    let model = RobotModel::xarm6(&assets()).unwrap();
    let kin = Kinematics::new(&model);
    let far = na::Isometry3::translation(2.0, 0.0, 0.3);
    assert!(matches!(
        kin.ik(&far, &[0.0; 6]),
        Err(KinematicsError::Unreachable { .. })
    ));
    let e = kin.fk(&[0.0, 3.0, 0.0, 0.0, 0.0, 0.0]).unwrap_err();
    assert!(e.to_string().contains("joint2"), "{e}");
    assert!(matches!(
        kin.fk(&[0.0; 5]),
        Err(KinematicsError::JointCount {
            expected: 6,
            got: 5
        })
    ));
    assert!(kin.fk(&[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]).is_err());

    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.urdf");
    std::fs::write(&bad, "<robot name=\"x\"><link name=\"a\"></robot>").unwrap();
    let e = RobotModel::load(&bad, dir.path(), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.urdf") && e.contains("malformed"), "{e}");
    let e = RobotModel::load(&dir.path().join("none.urdf"), dir.path(), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("none.urdf"), "{e}");
    let two = r#"<robot name="x"><link name="a"/><link name="b"/>
      <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
      <limit lower="0" upper="1" velocity="1" effort="1"/></joint></robot>"#;
    std::fs::write(&bad, two).unwrap();
    let e = RobotModel::load(&bad, dir.path(), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("6-DoF"), "{e}");
}
