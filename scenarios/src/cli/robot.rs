//! `stovsg robot fk|ik`: the arm's kinematics from the command line.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Subcommand;
use serde::Serialize;
use stovsg_robot::nalgebra as na;
use stovsg_robot::{Isometry, Kinematics, RobotModel, SkillConfig};

use super::common::or_builtin;

/// Which robot description to use, and how to print.
#[derive(clap::Args, Clone)]
pub(crate) struct ModelArgs {
    /// URDF file (default: the built-in xArm 6).
    #[arg(long)]
    urdf: Option<PathBuf>,
    /// Folder that `package://` mesh paths resolve against (default: the URDF's folder).
    #[arg(long)]
    package_root: Option<PathBuf>,
    /// Link whose pose FK prints and IK solves for (link6 is the flange; tcp the gripper's tool
    /// point).
    #[arg(long, default_value = "link6")]
    tool_link: String,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// The `robot` subcommands.
#[derive(Subcommand)]
pub(crate) enum Command {
    /// Forward kinematics: the pose of the tool link (default link6) and of every link, base frame.
    Fk {
        /// Joint values j1 … j6 (rad).
        #[arg(num_args = 6, allow_negative_numbers = true, required = true)]
        joints: Vec<f64>,
        #[command(flatten)]
        model: ModelArgs,
    },
    /// Inverse kinematics for a pose of the tool link: position (m) and quaternion x y z w.
    Ik {
        /// x y z qx qy qz qw.
        #[arg(num_args = 7, allow_negative_numbers = true, required = true)]
        pose: Vec<f64>,
        /// Joint values to start from (and stay near), j1 … j6 (rad).
        #[arg(long, num_args = 6, allow_negative_numbers = true)]
        seed: Option<Vec<f64>>,
        #[command(flatten)]
        model: ModelArgs,
    },
}

/// Runs a `robot` subcommand.
pub(super) fn run(c: Command) -> Result<()> {
    match c {
        Command::Fk { joints, model } => {
            let m = load(&model)?;
            let out = fk(&m, &joints)?;
            if model.json {
                outln!("{}", serde_json::to_string(&out)?);
            } else {
                print_pose(&out.tool)?;
                outln!("links:");
                for l in &out.links {
                    print_pose(l)?;
                }
            }
        }
        Command::Ik { pose, seed, model } => {
            let m = load(&model)?;
            let seed = seed.unwrap_or_else(|| SkillConfig::default().home);
            let p: [f64; 7] = pose
                .as_slice()
                .try_into()
                .context("expected 7 values: x y z qx qy qz qw")?;
            let q = ik(&m, p, &seed)?;
            if model.json {
                outln!(
                    "{}",
                    serde_json::json!({ "joints": q, "joint_names": m.joint_names() })
                );
            } else {
                outln!(
                    "{}",
                    q.iter()
                        .map(|v| format!("{v:.6}"))
                        .collect::<Vec<_>>()
                        .join(" ")
                );
            }
        }
    }
    Ok(())
}

fn print_pose(p: &PoseOut) -> Result<()> {
    outln!(
        "{:<14} position {:>10.6} {:>10.6} {:>10.6}  quaternion xyzw {:>9.6} {:>9.6} {:>9.6} {:>9.6}",
        p.link,
        p.position[0],
        p.position[1],
        p.position[2],
        p.quaternion_xyzw[0],
        p.quaternion_xyzw[1],
        p.quaternion_xyzw[2],
        p.quaternion_xyzw[3]
    );
    Ok(())
}

/// Loads the model the arguments name.
fn load(args: &ModelArgs) -> Result<RobotModel> {
    let urdf = or_builtin(args.urdf.clone(), "robots/xarm6/xarm6.urdf")?;
    let root = args
        .package_root
        .clone()
        .unwrap_or_else(|| urdf.parent().map(Path::to_path_buf).unwrap_or_default());
    Ok(RobotModel::load(&urdf, &root, Some(&args.tool_link))?)
}

/// A pose for printing: position (m) and quaternion x, y, z, w.
#[derive(Clone, Debug, Serialize)]
struct PoseOut {
    /// Frame name.
    link: String,
    /// Position (m).
    position: [f64; 3],
    /// Quaternion x, y, z, w.
    quaternion_xyzw: [f64; 4],
}

/// Converts a pose for printing.
fn pose_out(link: &str, iso: &Isometry) -> PoseOut {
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
struct FkOut {
    /// Joint values (rad).
    joints: Vec<f64>,
    /// The tool link.
    tool: PoseOut,
    /// Every link.
    links: Vec<PoseOut>,
}

/// Runs FK.
fn fk(model: &RobotModel, q: &[f64]) -> Result<FkOut, stovsg_robot::KinematicsError> {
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
fn ik(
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
