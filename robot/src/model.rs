//! Robot descriptions: URDF loading (`urdf-rs`) with `package://` and relative mesh paths resolved
//! against a folder the user gives, and the kinematic chain (`k`).

use std::path::{Path, PathBuf};

use k::nalgebra as na;

use crate::error::ModelError;

/// Position, velocity and effort limits of one actuated joint, from the URDF.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct JointInfo {
    /// Joint name.
    pub name: String,
    /// Lowest position (rad or m).
    pub lower: f64,
    /// Highest position (rad or m).
    pub upper: f64,
    /// Speed limit (rad/s or m/s).
    pub velocity: f64,
    /// Effort limit (N·m or N).
    pub effort: f64,
}

impl JointInfo {
    /// Whether `q` is within the limits (NaN is not).
    pub fn contains(&self, q: f64) -> bool {
        q >= self.lower && q <= self.upper
    }
}

/// A parallel gripper found in the description: one actuated prismatic finger joint and the
/// joints that mimic it.
#[derive(Clone, Debug, PartialEq)]
pub struct GripperInfo {
    /// The actuated finger joint (its value is half the opening width).
    pub joint: JointInfo,
    /// Joints that mimic it (multiplier, offset).
    pub mimics: Vec<(String, f64, f64)>,
}

impl GripperInfo {
    /// Widest opening (m): twice the finger joint's upper limit.
    pub fn max_width(&self) -> f64 {
        2.0 * self.joint.upper
    }
}

/// A loaded robot: its URDF, the full chain, and the serial arm from the base to the tool frame.
pub struct RobotModel {
    /// The parsed URDF.
    pub urdf: urdf_rs::Robot,
    /// The file it came from.
    pub source: PathBuf,
    /// The folder `package://` and relative mesh paths are resolved against.
    pub package_root: PathBuf,
    /// The whole tree (fingers included).
    pub(crate) chain: k::Chain<f64>,
    /// The arm joints, base to tool, in order.
    pub arm_joints: Vec<JointInfo>,
    /// Name of the tool link the arm's IK and FK end at (`tcp` when present, else the chain's end).
    pub tool_link: String,
    /// The gripper, when the description has one.
    pub gripper: Option<GripperInfo>,
}

impl std::fmt::Debug for RobotModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotModel")
            .field("name", &self.urdf.name)
            .field("source", &self.source)
            .field("arm_joints", &self.arm_joints)
            .field("tool_link", &self.tool_link)
            .finish()
    }
}

impl RobotModel {
    /// The project's xArm 6 with its gripper (`assets/robots/xarm6/xarm6.urdf`).
    pub fn xarm6(assets: &Path) -> Result<RobotModel, ModelError> {
        let dir = assets.join("robots/xarm6");
        Self::load(&dir.join("xarm6.urdf"), &dir, None)
    }

    /// Loads a URDF. `package_root` is where `package://NAME/rest` resolves (to `package_root/rest`,
    /// or `package_root/NAME/rest` when that exists) and where relative mesh paths are looked up
    /// when they are not next to the file. `tool_link` names the link the arm ends at (default:
    /// `tcp` if present, else the end of the longest chain of revolute joints from the root).
    pub fn load(
        path: &Path,
        package_root: &Path,
        tool_link: Option<&str>,
    ) -> Result<RobotModel, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        Self::from_str(path, &text, package_root, tool_link)
    }

    /// Parses URDF text; `path` names it in errors.
    pub fn from_str(
        path: &Path,
        text: &str,
        package_root: &Path,
        tool_link: Option<&str>,
    ) -> Result<RobotModel, ModelError> {
        let invalid = |message: String| ModelError::Invalid {
            file: path.to_path_buf(),
            message,
        };
        let urdf = urdf_rs::read_from_string(text).map_err(|e| ModelError::Malformed {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?;
        if urdf.links.is_empty() {
            return Err(invalid("the robot has no links".into()));
        }
        for j in &urdf.joints {
            for l in [&j.parent.link, &j.child.link] {
                if !urdf.links.iter().any(|k| &k.name == l) {
                    return Err(invalid(format!(
                        "joint `{}` refers to unknown link `{l}`",
                        j.name
                    )));
                }
            }
            let v = j.origin.xyz.iter().chain(j.origin.rpy.iter());
            if !v.clone().all(|x| x.is_finite()) {
                return Err(invalid(format!(
                    "joint `{}` has a non-finite origin",
                    j.name
                )));
            }
            let movable = matches!(
                j.joint_type,
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Prismatic
            );
            if movable
                && (j.limit.lower > j.limit.upper
                    || j.limit.lower.is_nan()
                    || j.limit.upper.is_nan())
            {
                return Err(invalid(format!(
                    "joint `{}` has lower limit {} above upper limit {}",
                    j.name, j.limit.lower, j.limit.upper
                )));
            }
        }
        // Every mesh must be there now, not when the robot is first drawn.
        for link in &urdf.links {
            let geoms = link
                .visual
                .iter()
                .map(|v| &v.geometry)
                .chain(link.collision.iter().map(|c| &c.geometry));
            for g in geoms {
                if let urdf_rs::Geometry::Mesh { filename, .. } = g {
                    let resolved = resolve_mesh(path, package_root, filename);
                    if !resolved.is_file() {
                        return Err(ModelError::Mesh {
                            file: path.to_path_buf(),
                            link: link.name.clone(),
                            filename: filename.clone(),
                            resolved,
                            message: "file not found".into(),
                        });
                    }
                }
            }
        }
        let chain: k::Chain<f64> = k::Chain::from(&urdf);
        let tool = match tool_link {
            Some(t) => t.to_string(),
            None if urdf.links.iter().any(|l| l.name == "tcp") => "tcp".to_string(),
            None => {
                deepest_revolute_link(&urdf).ok_or_else(|| invalid("no revolute joints".into()))?
            }
        };
        let end = chain
            .find_link(&tool)
            .ok_or_else(|| invalid(format!("tool link `{tool}` not found")))?;
        let arm = k::SerialChain::from_end(end);
        let arm_joints: Vec<JointInfo> = arm
            .iter_joints()
            .map(|j| {
                let src = urdf.joints.iter().find(|u| u.name == j.name);
                let (lower, upper) = j
                    .limits
                    .map(|r| (r.min, r.max))
                    .unwrap_or((-std::f64::consts::TAU, std::f64::consts::TAU));
                JointInfo {
                    name: j.name.clone(),
                    lower,
                    upper,
                    velocity: src.map(|s| s.limit.velocity).unwrap_or(0.0),
                    effort: src.map(|s| s.limit.effort).unwrap_or(0.0),
                }
            })
            .collect();
        if arm_joints.len() != 6 {
            return Err(invalid(format!(
                "the chain from the root to `{tool}` has {} actuated joints; a 6-DoF arm is expected",
                arm_joints.len()
            )));
        }
        let gripper = find_gripper(&urdf, &arm_joints);
        Ok(RobotModel {
            urdf,
            source: path.to_path_buf(),
            package_root: package_root.to_path_buf(),
            chain,
            arm_joints,
            tool_link: tool,
            gripper,
        })
    }

    /// Names of the arm joints, base to tool.
    pub fn joint_names(&self) -> Vec<String> {
        self.arm_joints.iter().map(|j| j.name.clone()).collect()
    }

    /// Resolves a mesh filename of the URDF to a path on disk.
    pub fn resolve_mesh(&self, filename: &str) -> PathBuf {
        resolve_mesh(&self.source, &self.package_root, filename)
    }

    /// A fresh copy of the whole kinematic tree (k's chains share state; clones do not).
    pub fn chain(&self) -> k::Chain<f64> {
        self.chain.clone()
    }

    /// A fresh serial chain from the root to the tool link.
    pub(crate) fn arm_chain(&self) -> (k::Chain<f64>, k::SerialChain<f64>) {
        let chain = self.chain.clone();
        let end = chain
            .find_link(&self.tool_link)
            .expect("tool link checked at load");
        let arm = k::SerialChain::from_end(end);
        (chain, arm)
    }
}

/// `package://name/rest` → `root/rest` (or `root/name/rest` if that exists); `file://` stripped;
/// relative paths next to the URDF first, then under `root`.
pub fn resolve_mesh(urdf: &Path, root: &Path, filename: &str) -> PathBuf {
    if let Some(rest) = filename.strip_prefix("package://") {
        let (pkg, tail) = rest.split_once('/').unwrap_or((rest, ""));
        let with_pkg = root.join(pkg).join(tail);
        return if with_pkg.exists() {
            with_pkg
        } else {
            root.join(tail)
        };
    }
    let f = filename.strip_prefix("file://").unwrap_or(filename);
    let p = Path::new(f);
    if p.is_absolute() {
        return p.to_path_buf();
    }
    let beside = urdf.parent().unwrap_or(Path::new(".")).join(p);
    if beside.exists() {
        beside
    } else {
        root.join(p)
    }
}

fn deepest_revolute_link(urdf: &urdf_rs::Robot) -> Option<String> {
    // Longest path (in revolute joints) from any link; ties keep the first found.
    fn depth(urdf: &urdf_rs::Robot, link: &str) -> (usize, String) {
        let mut best = (0, link.to_string());
        for j in urdf.joints.iter().filter(|j| j.parent.link == link) {
            let (d, l) = depth(urdf, &j.child.link);
            let d = d + usize::from(matches!(
                j.joint_type,
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
            ));
            if d > best.0 {
                best = (d, l);
            }
        }
        best
    }
    let root = urdf
        .links
        .iter()
        .find(|l| !urdf.joints.iter().any(|j| j.child.link == l.name))?;
    let (d, l) = depth(urdf, &root.name);
    (d > 0).then_some(l)
}

fn find_gripper(urdf: &urdf_rs::Robot, arm: &[JointInfo]) -> Option<GripperInfo> {
    let prismatic: Vec<&urdf_rs::Joint> = urdf
        .joints
        .iter()
        .filter(|j| matches!(j.joint_type, urdf_rs::JointType::Prismatic))
        .filter(|j| !arm.iter().any(|a| a.name == j.name))
        .collect();
    let driver = prismatic.iter().find(|j| j.mimic.is_none())?;
    let mimics = prismatic
        .iter()
        .filter_map(|j| {
            let m = j.mimic.as_ref()?;
            (m.joint == driver.name).then(|| {
                (
                    j.name.clone(),
                    m.multiplier.unwrap_or(1.0),
                    m.offset.unwrap_or(0.0),
                )
            })
        })
        .collect();
    Some(GripperInfo {
        joint: JointInfo {
            name: driver.name.clone(),
            lower: driver.limit.lower,
            upper: driver.limit.upper,
            velocity: driver.limit.velocity,
            effort: driver.limit.effort,
        },
        mimics,
    })
}

/// Converts a k/nalgebra pose to perception's (f32) at the sim boundary.
pub fn to_pose(iso: &na::Isometry3<f64>) -> stovsg_core::Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    stovsg_core::Pose::new(
        glam::Vec3::new(t.x as f32, t.y as f32, t.z as f32),
        glam::Quat::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}
