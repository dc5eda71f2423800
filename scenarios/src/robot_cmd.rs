//! `stovsg robot fk|ik`: the arm's kinematics from the command line.

use std::path::{Path, PathBuf};

use k::nalgebra as na;
use serde::Serialize;
use stovsg_robot::{Isometry, Kinematics, RobotModel};

/// Which robot description to use.
#[derive(Clone, Debug)]
pub struct ModelArgs {
    /// URDF file (default: the project's xArm 6).
    pub urdf: Option<PathBuf>,
    /// Folder `package://` resolves against (default: the URDF's folder).
    pub package_root: Option<PathBuf>,
    /// Link the FK/IK pose is of.
    pub tool_link: String,
}

/// Loads the model the arguments name.
pub fn load(args: &ModelArgs, assets: &Path) -> Result<RobotModel, stovsg_robot::ModelError> {
    let urdf = args
        .urdf
        .clone()
        .unwrap_or_else(|| assets.join("robots/xarm6/xarm6.urdf"));
    let root = args
        .package_root
        .clone()
        .unwrap_or_else(|| urdf.parent().map(Path::to_path_buf).unwrap_or_default());
    RobotModel::load(&urdf, &root, Some(&args.tool_link))
}

/// A pose for printing: position (m) and quaternion x, y, z, w.
#[derive(Clone, Debug, Serialize)]
pub struct PoseOut {
    /// Frame name.
    pub link: String,
    /// Position (m).
    pub position: [f64; 3],
    /// Quaternion x, y, z, w.
    pub quaternion_xyzw: [f64; 4],
}

/// Converts a pose for printing.
pub fn pose_out(link: &str, iso: &Isometry) -> PoseOut {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    PoseOut {
        link: link.to_string(),
        position: [t.x, t.y, t.z],
        quaternion_xyzw: [q.i, q.j, q.k, q.w],
    }
}

/// Forward kinematics: the tool link's pose and every link's, in the base frame.
#[derive(Clone, Debug, Serialize)]
pub struct FkOut {
    /// Joint values (rad).
    pub joints: Vec<f64>,
    /// The tool link.
    pub tool: PoseOut,
    /// Every link.
    pub links: Vec<PoseOut>,
}

/// Runs FK.
pub fn fk(model: &RobotModel, q: &[f64]) -> Result<FkOut, stovsg_robot::KinematicsError> {
    let kin = Kinematics::new(model);
    let tool = pose_out(&model.tool_link, &kin.fk(q)?);
    let links = kin
        .fk_links(q)?
        .iter()
        .map(|(n, iso)| pose_out(n, iso))
        .collect();
    Ok(FkOut {
        joints: q.to_vec(),
        tool,
        links,
    })
}

/// Runs IK from `seed` for the pose `(x, y, z, qx, qy, qz, qw)`.
pub fn ik(
    model: &RobotModel,
    pose: [f64; 7],
    seed: &[f64],
) -> Result<Vec<f64>, stovsg_robot::KinematicsError> {
    let [x, y, z, qx, qy, qz, qw] = pose;
    let q = na::Quaternion::new(qw, qx, qy, qz);
    let n = q.norm();
    if !(n.is_finite() && (n - 1.0).abs() < 1e-3) {
        return Err(stovsg_robot::KinematicsError::BadTarget(format!(
            "quaternion ({qx}, {qy}, {qz}, {qw}) has norm {n:.6}, not 1"
        )));
    }
    let target = Isometry::from_parts(
        na::Translation3::new(x, y, z),
        na::UnitQuaternion::from_quaternion(q),
    );
    Kinematics::new(model).ik(&target, seed)
}
