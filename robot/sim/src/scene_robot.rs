//! A scene with its robot: the world plus the arm the scene file asks for, stepped together.

use stovsg_core::Pose;
use stovsg_sim::{Scene, SimWorld};

use crate::sim_arm::SimArm;
use stovsg_robot::error::ModelError;
use stovsg_robot::model::RobotModel;
use stovsg_robot::skills::SkillConfig;

/// The world of a scene and, when the scene has a `[robot]`, its arm (holding its pose).
pub struct SimScene {
    /// The world.
    pub world: SimWorld,
    /// The arm, if any.
    pub arm: Option<SimArm>,
    /// The robot's description, if any.
    pub model: Option<RobotModel>,
}

impl SimScene {
    /// Builds the world and spawns the scene's robot.
    pub fn new(scene: &Scene) -> Result<SimScene, ModelError> {
        let mut world = SimWorld::from_scene(scene).map_err(|e| ModelError::Invalid {
            file: scene.source.clone(),
            message: e.to_string(),
        })?;
        let (arm, model) = match &scene.robot {
            None => (None, None),
            Some(r) => {
                let root = r.package_root.clone().unwrap_or_else(|| {
                    r.urdf.parent().map(|p| p.to_path_buf()).unwrap_or_default()
                });
                let model = RobotModel::load(&r.urdf, &root, r.tool_link.as_deref())?;
                let q0 = r
                    .joints
                    .clone()
                    .unwrap_or_else(|| SkillConfig::default().home);
                let base = Pose::from_xyz_rpy(r.base, r.base_rpy);
                let arm = SimArm::spawn(&mut world, &model, base, &q0)?;
                (Some(arm), Some(model))
            }
        };
        Ok(SimScene { world, arm, model })
    }

    /// One physics step (with the arm's controller when there is an arm).
    pub fn step(&mut self) {
        match &mut self.arm {
            Some(arm) => arm.step(&mut self.world),
            None => self.world.step(),
        }
    }

    /// Steps until the clock reaches `t` (s).
    pub fn step_until(&mut self, t: f64) {
        let dt = self.world.timestep();
        while self.world.time() + 0.5 * dt < t {
            self.step();
        }
    }
}
