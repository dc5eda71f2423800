use k::nalgebra as na;
use std::path::Path;
use stovsg_perception::Pose;
use stovsg_robot::*;
use stovsg_sim::*;

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let scene = Scene::load(&root.join("assets/scenes/tabletop.toml")).unwrap();
    let mut world = SimWorld::from_scene(&scene).unwrap();
    let model = RobotModel::xarm6(&root.join("assets")).unwrap();
    let kin = Kinematics::new(&model);
    let down = na::UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
    let home_t = na::Isometry3::from_parts(na::Translation3::new(0.3, 0.0, 0.35), down);
    let q0 = kin.ik(&home_t, &[0.0, -0.5, -1.0, 0.0, 1.5, 0.0]).unwrap();
    println!("home q {q0:?}");
    let mut arm = SimArm::spawn(&mut world, &model, Pose::IDENTITY, &q0).unwrap();
    let fk = kin.fk_links(&q0).unwrap();
    for (name, iso) in &fk {
        if let Some(p) = arm.link_pose(&world, name) {
            let want = stovsg_robot::model::to_pose(iso);
            println!(
                "{name}: sim {:?} fk {:?} d {:.2e}",
                p.translation,
                want.translation,
                (p.translation - want.translation).length()
            );
        }
    }
    let yaw: f64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(0.0);
    let down = na::UnitQuaternion::from_axis_angle(&na::Vector3::z_axis(), yaw) * down;
    let target = na::Isometry3::from_parts(na::Translation3::new(0.4168, 0.29, 0.11), down);
    let q1 = kin.ik(&target, &q0).unwrap();
    let limits: Vec<JointLimit> = model
        .arm_joints
        .iter()
        .map(|j| JointLimit {
            lower: j.lower,
            upper: j.upper,
            velocity: std::f64::consts::PI,
            acceleration: 20.0,
        })
        .collect();
    let traj = stovsg_robot::trajectory::joint_move(&model.joint_names(), &limits, &q0, &q1, 0.01);
    println!("duration {}", traj.duration());
    arm.follow(&world, traj.clone());
    let start = world.time();
    let mut max_err: f64 = 0.0;
    for _ in 0..((traj.duration() + 0.5) * 240.0) as usize {
        arm.pre_step(&mut world);
        world.step();
        let (p, _) = traj.sample(world.time() - start);
        let q = arm.joint_positions(&world);
        let e = q
            .iter()
            .zip(&p)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        max_err = max_err.max(e);
    }
    let q = arm.joint_positions(&world);
    println!("final q {q:?}\nwant {q1:?}\nmax tracking err {max_err:.4}");
    let tcp = kin.fk(&q).unwrap();
    println!(
        "tcp {:?} want {:?}",
        tcp.translation.vector, target.translation.vector
    );
    println!("gripper width {}", arm.gripper_width(&world));
    arm.command_gripper(0.0, 40.0);
    for _ in 0..240 {
        arm.pre_step(&mut world);
        world.step();
    }
    println!("gripper width after close {}", arm.gripper_width(&world));
    let mut r = Renderer::new(scene.camera.intrinsics).unwrap();
    let out = r.render(&world, &scene.camera.world_from_camera).unwrap();
    let f = std::fs::File::create("/tmp/arm.png").unwrap();
    let mut enc = png::Encoder::new(f, out.width, out.height);
    enc.set_color(png::ColorType::Rgb);
    enc.write_header()
        .unwrap()
        .write_image_data(&out.color)
        .unwrap();
}
