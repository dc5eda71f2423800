//! Forward and inverse kinematics of the arm on `k` (openrr's kinematics crate).
//!
//! IK is damped least squares (Levenberg–Marquardt) on k's geometric Jacobian, clamped to the joint
//! limits, run from the current joint values first and then from random seeds drawn with a seeded
//! ChaCha8 generator; the solution nearest the current joints is returned. (k's own
//! `JacobianIkSolver` is an undamped pseudo-inverse step; near singularities and joint limits it
//! missed about 1 % of reachable xArm poses, where damping converges.) Every answer is checked again
//! with forward kinematics.

use k::nalgebra as na;
use rand::RngExt;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::KinematicsError;
use crate::model::{JointInfo, RobotModel};

/// A rigid transform in f64 (k's type).
pub type Isometry = na::Isometry3<f64>;

/// IK settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkConfig {
    /// Accepted position error (m).
    pub position_tol: f64,
    /// Accepted orientation error (rad).
    pub angle_tol: f64,
    /// Seeds tried after the current joints.
    pub restarts: usize,
    /// Iterations per seed.
    pub iterations: usize,
    /// Initial Levenberg–Marquardt damping.
    pub damping: f64,
    /// Solutions gathered from random seeds before choosing the nearest.
    pub solutions: usize,
    /// Seed of the restart generator.
    pub seed: u64,
}

impl Default for IkConfig {
    fn default() -> Self {
        Self {
            position_tol: 1e-4,
            angle_tol: 1e-3,
            restarts: 60,
            iterations: 80,
            damping: 1e-3,
            solutions: 3,
            seed: 0x5eed,
        }
    }
}

/// Kinematics of one arm.
pub struct Kinematics {
    chain: k::Chain<f64>,
    arm: k::SerialChain<f64>,
    joints: Vec<JointInfo>,
    link_names: Vec<String>,
    shoulder: na::Vector3<f64>,
    reach: f64,
    /// IK settings.
    pub config: IkConfig,
}

/// Position and orientation errors between two poses (m, rad).
pub fn pose_error(a: &Isometry, b: &Isometry) -> (f64, f64) {
    let dp = (a.translation.vector - b.translation.vector).norm();
    let da = a.rotation.angle_to(&b.rotation);
    (dp, da)
}

impl Kinematics {
    /// Kinematics of a model's arm.
    pub fn new(model: &RobotModel) -> Self {
        let (chain, arm) = model.arm_chain();
        let link_names = chain.iter_links().map(|l| l.name.clone()).collect();
        // Reach: the shoulder is the second actuated joint's origin at zero; the longest reach is
        // the sum of the offsets after it (and any fixed tool offsets).
        arm.set_joint_positions_clamped(&vec![0.0; arm.dof()]);
        arm.update_transforms();
        let origins: Vec<na::Vector3<f64>> = arm
            .iter()
            .map(|n| n.world_transform().unwrap().translation.vector)
            .collect();
        let movable: Vec<usize> = arm
            .iter()
            .enumerate()
            .filter(|(_, n)| !matches!(n.joint().joint_type, k::JointType::Fixed))
            .map(|(i, _)| i)
            .collect();
        let s = movable.get(1).copied().unwrap_or(0);
        let shoulder = origins[s];
        let reach = origins
            .windows(2)
            .skip(s)
            .map(|w| (w[1] - w[0]).norm())
            .sum::<f64>();
        Self {
            chain,
            arm,
            joints: model.arm_joints.clone(),
            link_names,
            shoulder,
            reach,
            config: IkConfig::default(),
        }
    }

    /// The arm joints.
    pub fn joints(&self) -> &[JointInfo] {
        &self.joints
    }

    /// Checks count and limits of joint values.
    pub fn check(&self, q: &[f64]) -> Result<(), KinematicsError> {
        if q.len() != self.joints.len() {
            return Err(KinematicsError::JointCount {
                expected: self.joints.len(),
                got: q.len(),
            });
        }
        for (j, v) in self.joints.iter().zip(q) {
            if !j.contains(*v) {
                return Err(KinematicsError::OutOfLimits {
                    joint: j.name.clone(),
                    value: *v,
                    lower: j.lower,
                    upper: j.upper,
                });
            }
        }
        Ok(())
    }

    /// Pose of the tool link in the base frame.
    pub fn fk(&self, q: &[f64]) -> Result<Isometry, KinematicsError> {
        self.check(q)?;
        self.arm.set_joint_positions_unchecked(q);
        Ok(self.arm.end_transform())
    }

    /// Poses of every link of the description (fingers at zero opening unless set), in the base frame.
    pub fn fk_links(&self, q: &[f64]) -> Result<Vec<(String, Isometry)>, KinematicsError> {
        self.check(q)?;
        self.arm.set_joint_positions_unchecked(q);
        self.chain.update_transforms();
        Ok(self
            .link_names
            .iter()
            .filter_map(|name| {
                let node = self.chain.find_link(name)?;
                Some((name.clone(), node.world_transform()?))
            })
            .collect())
    }

    /// [`Self::fk_links`] with other joints of the tree (the fingers) at the given values; they go
    /// back to zero after.
    pub fn fk_links_with(
        &self,
        q: &[f64],
        others: &[(&str, f64)],
    ) -> Result<Vec<(String, Isometry)>, KinematicsError> {
        for (name, v) in others {
            if let Some(node) = self.chain.find(name) {
                node.set_joint_position_clamped(*v);
            }
        }
        let links = self.fk_links(q);
        for (name, _) in others {
            if let Some(node) = self.chain.find(name) {
                node.set_joint_position_clamped(0.0);
            }
        }
        links
    }

    /// Levenberg–Marquardt from one seed; returns where it ended (converged or not).
    fn solve_from(&self, target: &Isometry, seed: &[f64]) -> Vec<f64> {
        let c = self.config;
        let n = self.joints.len();
        let clamp = |q: &mut [f64]| {
            for (v, j) in q.iter_mut().zip(&self.joints) {
                *v = v.clamp(j.lower, j.upper);
            }
        };
        let residual = |q: &[f64]| -> na::Vector6<f64> {
            self.arm.set_joint_positions_unchecked(q);
            let t = self.arm.end_transform();
            let dp = target.translation.vector - t.translation.vector;
            let dw = t.rotation.rotation_to(&target.rotation).scaled_axis();
            na::Vector6::new(dp.x, dp.y, dp.z, dw.x, dw.y, dw.z)
        };
        let mut q = seed.to_vec();
        clamp(&mut q);
        let mut e = residual(&q);
        let mut lambda = c.damping;
        for _ in 0..c.iterations {
            let (dp, da) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
            if dp <= 0.3 * c.position_tol && da <= 0.3 * c.angle_tol {
                break;
            }
            self.arm.set_joint_positions_unchecked(&q);
            let j = k::jacobian(&self.arm);
            let jt = j.transpose();
            let mut a = &jt * &j;
            for i in 0..n {
                a[(i, i)] += lambda * (1.0 + a[(i, i)]);
            }
            let Some(dq) = a.lu().solve(&(&jt * e)) else {
                lambda *= 10.0;
                continue;
            };
            let mut trial: Vec<f64> = q.iter().zip(dq.iter()).map(|(a, b)| a + b).collect();
            clamp(&mut trial);
            let e_trial = residual(&trial);
            if e_trial.norm() < e.norm() {
                q = trial;
                e = e_trial;
                lambda = (lambda * 0.3).max(1e-9);
            } else {
                lambda = (lambda * 10.0).min(1e6);
            }
        }
        q
    }

    /// Joint values that put the tool at `target`, nearest to `current` among those found.
    pub fn ik(&self, target: &Isometry, current: &[f64]) -> Result<Vec<f64>, KinematicsError> {
        self.check(current)?;
        let t = target.translation.vector;
        let q = target.rotation.quaternion();
        if !(t.iter().all(|v| v.is_finite()) && q.coords.iter().all(|v| v.is_finite())) {
            return Err(KinematicsError::BadTarget("not finite".into()));
        }
        let distance = (t - self.shoulder).norm();
        if distance > self.reach {
            return Err(KinematicsError::Unreachable {
                distance,
                reach: self.reach,
            });
        }
        let c = self.config;
        let mut best = (f64::INFINITY, f64::INFINITY);
        let mut found: Vec<Vec<f64>> = Vec::new();
        let try_seed = |seed: &[f64], best: &mut (f64, f64)| -> Option<Vec<f64>> {
            let sol = self.solve_from(target, seed);
            self.arm.set_joint_positions_unchecked(&sol);
            let (dp, da) = pose_error(&self.arm.end_transform(), target);
            if dp + da < best.0 + best.1 {
                *best = (dp, da);
            }
            (dp <= c.position_tol && da <= c.angle_tol && self.check(&sol).is_ok()).then_some(sol)
        };
        if let Some(sol) = try_seed(current, &mut best) {
            return Ok(sol);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(c.seed);
        let mut attempts = 1;
        for _ in 0..c.restarts {
            let seed: Vec<f64> = self
                .joints
                .iter()
                .map(|j| {
                    rng.random_range(
                        j.lower.max(-std::f64::consts::PI)..=j.upper.min(std::f64::consts::PI),
                    )
                })
                .collect();
            attempts += 1;
            if let Some(sol) = try_seed(&seed, &mut best) {
                found.push(sol);
                if found.len() >= c.solutions {
                    break;
                }
            }
        }
        let dist = |q: &[f64]| {
            q.iter()
                .zip(current)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
        };
        found
            .into_iter()
            .min_by(|a, b| dist(a).total_cmp(&dist(b)))
            .ok_or(KinematicsError::NoSolution {
                attempts,
                position_tol: c.position_tol,
                angle_tol: c.angle_tol,
                best_position: best.0,
                best_angle: best.1,
            })
    }
}
