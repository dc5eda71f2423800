use k::nalgebra as na;
fn main() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let model = stovsg_robot::RobotModel::xarm6(&root.join("assets")).unwrap();
    let kin = stovsg_robot::Kinematics::new(&model);
    let home = [0.0, -0.6, -1.0, 0.0, 1.6, 0.0];
    for z in [0.05, 0.2, 0.3, 0.35, 0.4, 0.45] {
        let mut line = format!("z {z:.2}: ");
        for r in [0.2, 0.3, 0.4, 0.5, 0.55, 0.6, 0.65, 0.7] {
            let t = na::Isometry3::from_parts(na::Translation3::new(r, 0.0, z), na::UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0));
            line += if kin.ik(&t, &home).is_ok() { "o" } else { "." };
        }
        println!("{line}");
    }
}
