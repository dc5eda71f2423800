//! `bench ik`: IK success rate and solve time over random reachable poses.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

/// IK accuracy and speed over random reachable poses.
#[derive(Clone, Debug, Serialize)]
pub struct IkBench {
    /// Poses tried (FK of random in-limit joints).
    pub poses: usize,
    /// Solved to 0.1 mm and 1 mrad.
    pub solved: usize,
    /// Median solve time (µs).
    pub median_us: f64,
    /// 95th-percentile solve time (µs).
    pub p95_us: f64,
}

/// Runs IK on `poses` random reachable poses from a fixed start configuration.
pub fn ik_bench(assets: &Path, poses: usize, seed: u64) -> anyhow::Result<IkBench> {
    use rand::{RngExt, SeedableRng};
    let model = stovsg_robot::RobotModel::xarm6(assets)?;
    let kin = stovsg_robot::Kinematics::new(&model);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let current = stovsg_robot::SkillConfig::default().home;
    let mut times = Vec::with_capacity(poses);
    let mut solved = 0;
    for _ in 0..poses {
        let q: Vec<f64> = kin
            .joints()
            .iter()
            .map(|j| rng.random_range(j.lower.max(-3.1)..j.upper.min(3.1)))
            .collect();
        let target = kin.fk(&q)?;
        let t = Instant::now();
        let r = kin.ik(&target, &current);
        times.push(t.elapsed().as_secs_f64() * 1e6);
        if let Ok(sol) = r {
            let (dp, da) = stovsg_robot::pose_error(&kin.fk(&sol)?, &target);
            if dp <= 1e-4 && da <= 1e-3 {
                solved += 1;
            }
        }
    }
    let times = stovsg_core::Percentiles::of(times);
    Ok(IkBench {
        poses,
        solved,
        median_us: times.median,
        p95_us: times.p95,
    })
}
