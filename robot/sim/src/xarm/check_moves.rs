//! The joint poses the scripted xArm checks move the arm through in the tabletop scene
//! (`assets/scenes/tabletop_moves.toml`): the UFACTORY SDK check's free moves and the soak's two
//! targets. They are data, not code, so the Python scripts and `stovsg bench soak` read the same
//! poses, and one test (`robot/sim/tests/integration/check_moves.rs`) drives every move on the
//! emulator's controller and fails if an arm link touches anything on the way: a check that
//! means to exercise the protocol must not depend on how a collision with the scene plays out.

use std::path::Path;

use serde::Deserialize;
use stovsg_sim::{SimError, SimResult};

/// A joint pose in degrees (the SDK's unit), joints 1–6.
pub type JointDegrees = [f64; 6];

/// The file's contents.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CheckMoves {
    /// `scripts/xarm_sdk_check.py`'s moves.
    pub sdk_check: SdkCheckMoves,
    /// `stovsg bench soak`'s targets.
    pub soak: SoakMoves,
}

/// The SDK check's moves.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SdkCheckMoves {
    /// Straight above the soda can, where the gripper check takes the tool first.
    pub above_can: JointDegrees,
    /// The joint moves with read-back, in order, from `above_can`.
    pub free: Vec<JointDegrees>,
}

/// The soak's targets: each cycle moves from the start pose to its client's target and back.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SoakMoves {
    /// Our driver's target.
    pub driver: JointDegrees,
    /// The SDK client's target.
    pub sdk: JointDegrees,
}

impl CheckMoves {
    /// The file's name inside the assets folder.
    pub const ASSET: &'static str = "scenes/tabletop_moves.toml";

    /// Reads `path`.
    pub fn load(path: &Path) -> SimResult<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(path, &text)
    }

    /// Parses `text`; `path` names it in errors.
    pub fn from_toml(path: &Path, text: &str) -> SimResult<Self> {
        let m: CheckMoves = toml::from_str(text).map_err(|e| SimError::Parse {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let mut poses = vec![
            ("sdk_check.above_can".to_string(), m.sdk_check.above_can),
            ("soak.driver".to_string(), m.soak.driver),
            ("soak.sdk".to_string(), m.soak.sdk),
        ];
        poses.extend(
            m.sdk_check
                .free
                .iter()
                .enumerate()
                .map(|(k, q)| (format!("sdk_check.free[{k}]"), *q)),
        );
        for (name, q) in poses {
            if let Some((j, v)) = q.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(SimError::invalid(
                    path,
                    format!("{name}[{j}]"),
                    format!("{v} is not a finite angle"),
                ));
            }
        }
        Ok(m)
    }
}

/// A pose in radians (the inside unit), for the controller and the driver.
pub fn radians(q: &JointDegrees) -> Vec<f64> {
    q.iter().map(|d| d.to_radians()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[sdk_check]
above_can = [18.43, -32.52, -37.10, 0.0, 69.61, 18.43]
free = [[0.0, -30.0, -40.0, 0.0, 60.0, 0.0]]
[soak]
driver = [15.0, -30.0, -50.0, 0.0, 80.0, 15.0]
sdk = [-15.0, -30.0, -50.0, 0.0, 80.0, -15.0]
"#;

    #[test]
    fn a_file_parses_and_converts_to_radians() {
        let m = CheckMoves::from_toml(Path::new("m.toml"), GOOD).unwrap();
        assert_eq!(m.sdk_check.free.len(), 1);
        let r = radians(&m.soak.driver);
        assert!((r[0] - 15f64.to_radians()).abs() < 1e-15 && r.len() == 6);
    }

    #[test]
    fn bad_files_name_the_file_and_the_field() {
        let short = GOOD.replace(
            "driver = [15.0, -30.0, -50.0, 0.0, 80.0, 15.0]",
            "driver = [15.0]",
        );
        let e = CheckMoves::from_toml(Path::new("m.toml"), &short)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("m.toml: ") && e.contains("driver"), "{e}");
        let extra = format!("{GOOD}\n[other]\n");
        let e = CheckMoves::from_toml(Path::new("m.toml"), &extra)
            .unwrap_err()
            .to_string();
        assert!(e.contains("other"), "{e}");
        let nan = GOOD.replace("sdk = [-15.0,", "sdk = [nan,");
        let e = CheckMoves::from_toml(Path::new("m.toml"), &nan)
            .unwrap_err()
            .to_string();
        assert_eq!(e, "m.toml: field `soak.sdk[0]`: NaN is not a finite angle");
        let e = CheckMoves::load(Path::new("/nonexistent/m.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("/nonexistent/m.toml: "), "{e}");
    }
}
