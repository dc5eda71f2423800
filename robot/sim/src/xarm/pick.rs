//! A pick-and-place trial of the robot issue's benchmark run through TCP: the trial's world goes
//! behind an [`Emulator`], the skills drive it with an [`XArmDriver`], and the trial is judged on
//! the world afterwards exactly as on the direct simulated backend.

use std::time::Duration;

use crate::pick_bench::{PreparedTrial, TrialResult, execute};
use stovsg_robot::Arm;
use stovsg_robot::error::ModelError;
use stovsg_robot::kinematics::Kinematics;
use stovsg_robot::model::RobotModel;
use stovsg_robot::skills::SkillExecutor;

use super::controller::Controller;
use super::emulator::{Emulator, EmulatorConfig};
use stovsg_robot::xarm::driver::{DriverConfig, MotionMode, XArmDriver};

/// Runs `trial` through an emulator on loopback at `time_scale` with the driver in `motion` mode.
pub fn trial_through_emulator(
    trial: PreparedTrial,
    model: &RobotModel,
    time_scale: f64,
    motion: MotionMode,
) -> Result<TrialResult, ModelError> {
    let io = |e: String| ModelError::Invalid {
        file: "xarm emulator".into(),
        message: e,
    };
    let plan = trial.plan();
    let target = trial.ids[0];
    let (backend, judge) = trial.split();
    let t0 = backend.world.time();
    let cfg = EmulatorConfig {
        port: 0,
        report_port: 0,
        time_scale,
        ..EmulatorConfig::default()
    };
    let em =
        Emulator::start(Controller::new(backend, model), &cfg).map_err(|e| io(e.to_string()))?;
    let driver = XArmDriver::connect(
        DriverConfig {
            port: em.command_addr.port(),
            report_port: em.report_addr.port(),
            timeout: Duration::from_secs(2),
            motion,
            ..DriverConfig::new("127.0.0.1")
        },
        model,
    )
    .map_err(|e| io(e.to_string()))?;
    let kin = Kinematics::new(model);
    let mut exec = SkillExecutor::new(driver, model, judge.config.clone());
    let mut object_in_tool = |exec: &mut SkillExecutor<XArmDriver>| {
        let q = exec.backend.current_joint_positions().ok()?;
        let tcp = stovsg_robot::model::to_pose(&kin.fk(&q).ok()?);
        let obj = em.with_controller(|c| c.backend.world.pose(target))?;
        Some(tcp.inverse().transform_point(obj.translation))
    };
    let (outcome, slip) = execute(&mut exec, &plan, &mut object_in_tool);
    drop(exec);
    let controller = em.shutdown();
    Ok(judge.judge(controller.backend, outcome, slip, t0))
}
