//! Randomised pick-and-place trials in physics: the robot issue's acceptance benchmark
//! (`stovsg bench pick`).

use std::collections::BTreeMap;
use std::path::Path;

use glam::Vec3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use stovsg_core::Pose;
use stovsg_robot::error::ModelError;
use stovsg_robot::model::RobotModel;
use stovsg_robot::skills::{SkillConfig, SkillExecutor};
use stovsg_robot::{Arm, Gripper, Kinematics};
use stovsg_sim::scene::{PhysicsSpec, TableSpec};
use stovsg_sim::{BodyKind, InstanceId, ObjectLibrary, PlacedObject, Scene, SimCamera, SimWorld};

use crate::judge::{self, Disturbance, PlaceGoal};
use crate::sim_arm::SimArm;
use crate::sim_backend::SimBackend;

/// Objects of the everyday library the xArm gripper can take from the top.
pub const GRASPABLE: [&str; 12] = [
    "block_green",
    "sugar_box",
    "soda_can",
    "tennis_ball",
    "apple",
    "orange",
    "sponge",
    "lemon",
    "banana",
    "water_bottle",
    "cracker_box",
    "screwdriver",
];

/// Outcome of one trial.
#[derive(Clone, Debug, Serialize)]
pub struct TrialResult {
    /// Trial index.
    pub trial: usize,
    /// Library kind picked.
    pub object: String,
    /// Whether every criterion held.
    pub success: bool,
    /// Why not, when it failed.
    pub failure: Option<String>,
    /// Distance of the object's final bottom centre from the destination (m).
    pub placement_error: f64,
    /// Largest displacement of any other object (m).
    pub disturbance: f64,
    /// Movement of the object relative to the tool between lift and the end of transport (m).
    pub slip: f64,
    /// Simulated seconds the trial took.
    pub sim_time: f64,
    /// The object's extent across its narrower footprint side, where the gripper closes (m).
    pub width: f64,
    /// Whether the executor refused a move that its scene model said would collide (and so
    /// stopped before it).
    #[serde(default)]
    pub abstained: bool,
    /// Wall seconds of each check of a move against the scene model (empty without one).
    #[serde(default)]
    pub check_times: Vec<f64>,
    /// Wall seconds of planning with the scene model per skill of the trial (its checks and
    /// searches summed; `SkillExecutor::planning_times`).
    #[serde(default)]
    pub planning: BTreeMap<String, f64>,
    /// The skills that took another way because the first would have collided
    /// (`SkillExecutor::avoided`).
    #[serde(default)]
    pub avoided: Vec<String>,
    /// How many other objects stood on the table.
    #[serde(default)]
    pub distractors: usize,
}

/// Median and 95th percentile of a time over trials (s).
pub use stovsg_core::Percentiles;

/// How cluttered a trial's table is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Clutter {
    /// Up to 3 distractors, each at least 0.2 m from the target and the destination.
    #[default]
    Sparse,
    /// Up to 6 distractors 3–10 cm (edge to edge, by their bounding circles) from the target or
    /// the destination, and a tall one (a bottle or a box) on the way between them.
    Dense,
}

/// Options of the pick benchmark.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct PickOptions {
    /// The table's clutter.
    pub clutter: Clutter,
    /// Give the executor a scene model (every object's box, from the simulator's truth) to check
    /// its moves against (`SkillExecutor::set_scene`).
    pub scene_model: bool,
}

/// Width (m) from which an object counts as wide-ish: within 25 mm of the xArm gripper's 85 mm
/// stroke, where centroid errors of a centimetre decide a grasp.
pub const WIDE_FROM: f64 = 0.06;

/// Trials and successes of one group.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Tally {
    /// Trials.
    pub trials: usize,
    /// Successes.
    pub successes: usize,
}

/// All trials.
#[derive(Clone, Debug, Serialize)]
pub struct PickReport {
    /// Trials run.
    pub trials: usize,
    /// Successes.
    pub successes: usize,
    /// Success rate in [0, 1].
    pub success_rate: f64,
    /// Failures by cause.
    pub failures: BTreeMap<String, usize>,
    /// Largest slip seen in a trial that reached the destination (m).
    pub max_slip: f64,
    /// By object kind.
    pub by_object: BTreeMap<String, Tally>,
    /// By grasp width: `narrow` (below [`WIDE_FROM`]) and `wide-ish`.
    pub by_width: BTreeMap<String, Tally>,
    /// The options the trials ran with.
    pub options: PickOptions,
    /// Trials the executor stopped before a move its scene model said would collide.
    pub abstentions: usize,
    /// Trials that acted (did not abstain) and disturbed another object by more than 1 cm.
    pub collateral: usize,
    /// Median and 95th percentile of the wall time of one move's check (s).
    pub check_time_median: f64,
    /// See [`Self::check_time_median`].
    pub check_time_p95: f64,
    /// Planning time with the scene model per skill and trial (its checks and searches).
    pub planning: BTreeMap<String, Percentiles>,
    /// Trials in which each skill avoided a collision by another way than its first.
    pub avoided: BTreeMap<String, usize>,
    /// Mean number of other objects on the table per trial.
    pub mean_distractors: f64,
    /// Every trial.
    pub results: Vec<TrialResult>,
}

fn upright(p: &Pose) -> bool {
    (p.rotation * Vec3::Z).z > 0.95
}

/// Yaw of an object's footprint and its extents along the footprint axes (and its height).
fn footprint(shape: &stovsg_sim::Shape, pose: &Pose, height: f32) -> (f64, [f64; 3]) {
    let h = shape.half_extents();
    let m = glam::Mat3::from_quat(pose.rotation);
    // The body axis closest to vertical is the footprint's normal; the other two span it.
    let axes = [m.x_axis, m.y_axis, m.z_axis];
    let up = (0..3)
        .max_by(|a, b| axes[*a].z.abs().total_cmp(&axes[*b].z.abs()))
        .unwrap_or(2);
    let (i, j) = match up {
        0 => (1, 2),
        1 => (2, 0),
        _ => (0, 1),
    };
    let yaw = axes[i].y.atan2(axes[i].x) as f64;
    (yaw, [2.0 * h[i] as f64, 2.0 * h[j] as f64, height as f64])
}

fn is_round(shape: &stovsg_sim::Shape) -> bool {
    matches!(shape, stovsg_sim::Shape::Sphere { .. })
}

/// Runs `trials` randomised trials with `seed` on the simulated arm; `progress` is called after
/// each.
pub fn run(
    assets: &Path,
    trials: usize,
    seed: u64,
    progress: impl FnMut(usize),
) -> Result<PickReport, ModelError> {
    run_options(assets, trials, seed, PickOptions::default(), progress)
}

/// [`run`] with options: the clutter, and whether the executor checks its moves.
pub fn run_options(
    assets: &Path,
    trials: usize,
    seed: u64,
    options: PickOptions,
    progress: impl FnMut(usize),
) -> Result<PickReport, ModelError> {
    run_with_options(assets, trials, seed, options, progress, |trial, model| {
        Ok(trial.run_on_sim(model))
    })
}

/// Runs the same trials as [`run`], each executed by `execute` (e.g. through the xArm driver
/// and emulator).
pub fn run_with(
    assets: &Path,
    trials: usize,
    seed: u64,
    progress: impl FnMut(usize),
    execute: impl FnMut(PreparedTrial, &RobotModel) -> Result<TrialResult, ModelError>,
) -> Result<PickReport, ModelError> {
    run_with_options(
        assets,
        trials,
        seed,
        PickOptions::default(),
        progress,
        execute,
    )
}

/// [`run_with`] with options.
pub fn run_with_options(
    assets: &Path,
    trials: usize,
    seed: u64,
    options: PickOptions,
    mut progress: impl FnMut(usize),
    mut execute: impl FnMut(PreparedTrial, &RobotModel) -> Result<TrialResult, ModelError>,
) -> Result<PickReport, ModelError> {
    let model = RobotModel::xarm6(assets)?;
    let mut library = ObjectLibrary::new();
    let lib_path = assets.join("objects/everyday.toml");
    library.load(&lib_path).map_err(|e| ModelError::Invalid {
        file: lib_path.clone(),
        message: e.to_string(),
    })?;
    let mut results = Vec::with_capacity(trials);
    for trial in 0..trials {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(trial as u64);
        let prepared = prepare(&model, &library, trial, options, &mut rng)?;
        results.push(execute(prepared, &model)?);
        progress(trial + 1);
    }
    let successes = results.iter().filter(|r| r.success).count();
    let mut failures = BTreeMap::new();
    for r in &results {
        if let Some(f) = &r.failure {
            let cause = f.split(':').next().unwrap_or(f).to_string();
            *failures.entry(cause).or_insert(0) += 1;
        }
    }
    let mut by_object: BTreeMap<String, Tally> = BTreeMap::new();
    let mut by_width: BTreeMap<String, Tally> = BTreeMap::new();
    for r in &results {
        let width = if r.width >= WIDE_FROM {
            "wide-ish"
        } else {
            "narrow"
        };
        for t in [
            by_object.entry(r.object.clone()).or_default(),
            by_width.entry(width.to_string()).or_default(),
        ] {
            t.trials += 1;
            t.successes += r.success as usize;
        }
    }
    let max_slip = results
        .iter()
        .filter(|r| r.placement_error < 0.05)
        .map(|r| r.slip)
        .fold(0.0, f64::max);
    let abstentions = results.iter().filter(|r| r.abstained).count();
    let collateral = results
        .iter()
        .filter(|r| !r.abstained && r.disturbance > 0.01)
        .count();
    let checks = Percentiles::of(
        results
            .iter()
            .flat_map(|r| r.check_times.iter().copied())
            .collect(),
    );
    let mut by_skill: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut avoided: BTreeMap<String, usize> = BTreeMap::new();
    for r in &results {
        for (skill, t) in &r.planning {
            by_skill.entry(skill.clone()).or_default().push(*t);
        }
        let mut skills = r.avoided.clone();
        skills.dedup();
        for skill in skills {
            *avoided.entry(skill).or_default() += 1;
        }
    }
    let planning = by_skill
        .into_iter()
        .map(|(k, v)| (k, Percentiles::of(v)))
        .collect();
    Ok(PickReport {
        trials,
        successes,
        success_rate: successes as f64 / trials.max(1) as f64,
        failures,
        max_slip,
        by_object,
        by_width,
        options,
        abstentions,
        collateral,
        check_time_median: checks.median,
        check_time_p95: checks.p95,
        planning,
        avoided,
        mean_distractors: results.iter().map(|r| r.distractors as f64).sum::<f64>()
            / trials.max(1) as f64,
        results,
    })
}

/// The part of the table the trials use: in front of the robot, within 0.55 m of its base.
fn in_workspace(p: Vec3) -> bool {
    p.truncate().length() <= 0.55
}

/// A random point on the table at least `clearance` from every point in `taken`.
fn sample_xy(rng: &mut ChaCha8Rng, taken: &[Vec3], clearance: f32) -> Option<Vec3> {
    for _ in 0..500 {
        let p = Vec3::new(
            rng.random_range(0.28..0.6),
            rng.random_range(-0.3..0.3),
            0.0,
        );
        if in_workspace(p)
            && taken
                .iter()
                .all(|t| t.truncate().distance(p.truncate()) > clearance)
        {
            return Some(p);
        }
    }
    None
}

/// A trial set up and settled, not yet run: its world with the arm, and what a perfect
/// perception would ground.
pub struct PreparedTrial {
    /// The world and the arm.
    pub backend: SimBackend,
    /// Trial index.
    pub trial: usize,
    kind_name: &'static str,
    target_kind: stovsg_sim::ObjectKind,
    /// The target (first) and the distractors.
    pub ids: Vec<InstanceId>,
    /// The target's pose before the trial.
    before: Pose,
    disturbance: Disturbance,
    /// Target centroid (m).
    pub centroid: [f64; 3],
    /// Target extents along its footprint axes, and height (m).
    pub size: [f64; 3],
    /// Footprint yaw (rad).
    pub yaw: f64,
    /// Where to place it (m).
    pub destination: [f64; 3],
    /// The skill settings.
    pub config: SkillConfig,
    /// The scene model the executor checks its moves against (every object's box, from the
    /// simulator's truth), when the options ask for one.
    pub scene_model: Option<stovsg_robot::clearance::SceneModel>,
}

fn prepare(
    model: &RobotModel,
    library: &ObjectLibrary,
    trial: usize,
    options: PickOptions,
    rng: &mut ChaCha8Rng,
) -> Result<PreparedTrial, ModelError> {
    let kind_name = GRASPABLE[rng.random_range(0..GRASPABLE.len())];
    let target_kind = library
        .get(kind_name)
        .ok_or_else(|| missing_kind(kind_name))?
        .clone();
    let mut taken: Vec<Vec3> = Vec::new();
    let start = sample_xy(rng, &taken, 0.0).unwrap_or(Vec3::new(0.4, -0.1, 0.0));
    taken.push(start);
    let dest = sample_xy(rng, &taken, 0.18).unwrap_or(Vec3::new(0.4, 0.15, 0.0));
    taken.push(dest);
    let yaw = rng.random_range(-1.5f32..1.5);
    let mut objects = vec![resting(
        "target".into(),
        kind_name,
        target_kind.clone(),
        start,
        yaw,
    )];
    let n_distractors = match options.clutter {
        Clutter::Sparse => sparse_distractors(library, rng, &mut taken, &mut objects)?,
        Clutter::Dense => {
            let target_r = bounding_radius(kind_name, &target_kind);
            dense_distractors(library, rng, start, target_r, dest, &mut objects)?
        }
    };
    let kinds: Vec<stovsg_sim::ObjectKind> = objects.iter().map(|o| o.kind.clone()).collect();
    let scene = Scene {
        name: format!("pick_{trial}"),
        seed: trial as u64,
        source: "bench-pick".into(),
        physics: PhysicsSpec::default(),
        table: TableSpec {
            size: [1.2, 1.2, 0.04],
            centre: [0.45, 0.0],
            colour: [0.55, 0.45, 0.35],
            friction: 0.8,
        },
        camera: SimCamera::d435i(
            Pose::look_at(Vec3::new(1.3, 0.0, 0.8), Vec3::new(0.45, 0.0, 0.1), Vec3::Z)
                .expect("valid camera"),
        ),
        objects,
        robot: None,
        library: library.clone(),
    };
    let mut world = SimWorld::from_scene(&scene).map_err(|e| ModelError::Invalid {
        file: "bench-pick".into(),
        message: e.to_string(),
    })?;
    let config = SkillConfig::default();
    let arm = SimArm::spawn(&mut world, model, Pose::IDENTITY, &config.home)?;
    let mut backend = SimBackend::new(world, arm);
    backend.run_for(0.3);
    let ids: Vec<InstanceId> = (0..=n_distractors)
        .map(|k| {
            backend
                .world
                .find(
                    if k == 0 {
                        "target".to_string()
                    } else {
                        format!("distractor_{}", k - 1)
                    }
                    .as_str(),
                )
                .expect("placed")
                .id
        })
        .collect();
    settle(&mut backend, &ids);
    // The target as it rests before the trial (whether it ends upright is judged against it).
    let before = backend.world.pose(ids[0]).expect("pose");
    let disturbance = Disturbance::take(&backend.world, ids[1..].iter().copied(), ids[0]);
    // What a perfect perception would ground: the centroid, the footprint's yaw, and the extents
    // in the footprint frame.
    let truth = backend.world.state(ids[0]).expect("target");
    let centroid = ((truth.aabb_min + truth.aabb_max) / 2.0).as_dvec3();
    let (footprint_yaw, size) = footprint(
        &target_kind.shape,
        &truth.pose,
        truth.aabb_max.z - truth.aabb_min.z,
    );
    let destination = [dest.x as f64, dest.y as f64, config.table_z];
    // Every object as its footprint (yaw and extents on its own axes) and height, centred on
    // its box, as a perfect perception would ground it.
    let scene_model = options
        .scene_model
        .then(|| stovsg_robot::clearance::SceneModel {
            table_z: config.table_z,
            obstacles: ids
                .iter()
                .zip(&kinds)
                .filter_map(|(id, kind)| Some((backend.world.state(*id).ok()?, kind)))
                .map(|(st, kind)| {
                    let (lo, hi) = (st.aabb_min.as_dvec3(), st.aabb_max.as_dvec3());
                    let height = st.aabb_max.z - st.aabb_min.z;
                    let (yaw, extents) = footprint(&kind.shape, &st.pose, height);
                    stovsg_robot::clearance::Obstacle::from_box(
                        &st.name,
                        ((lo + hi) / 2.0).to_array(),
                        extents,
                        yaw,
                    )
                })
                .collect(),
        });
    Ok(PreparedTrial {
        backend,
        trial,
        kind_name,
        target_kind,
        ids,
        before,
        disturbance,
        centroid: centroid.to_array(),
        size,
        yaw: footprint_yaw,
        destination,
        config,
        scene_model,
    })
}

/// Lets the objects `ids` come to rest before a trial: up to 1.5 s of physics until none
/// moves faster than 2 mm/s or turns faster than 0.05 rad/s; then whatever still moves (a
/// cylinder lying on its side rolls on a level table for ever once nudged, by its neighbour
/// or its own drop) is stopped where it is, as a hand would hold it still, and the world runs
/// another 0.3 s; three rounds at most. What moves during the trial afterwards was moved by
/// the arm.
fn settle(backend: &mut SimBackend, ids: &[InstanceId]) {
    let moving = |backend: &SimBackend| -> Vec<InstanceId> {
        ids.iter()
            .copied()
            .filter(|id| {
                backend.world.state(*id).is_ok_and(|s| {
                    !s.sleeping && (s.linvel.length() > 0.002 || s.angvel.length() > 0.05)
                })
            })
            .collect()
    };
    // Three rounds: an object stopped against a neighbour may be nudged again by it.
    for _ in 0..3 {
        for _ in 0..15 {
            if moving(backend).is_empty() {
                return;
            }
            backend.run_for(0.1);
        }
        for id in moving(backend) {
            if let Some(h) = backend.world.body_handle(id)
                && let Some(b) = backend.world.physics_mut().bodies.get_mut(h)
            {
                b.set_linvel(glam::Vec3::ZERO, true);
                b.set_angvel(glam::Vec3::ZERO, true);
            }
        }
        backend.run_for(0.3);
    }
}

/// The skill sequence of a trial on any backend; `object_in_tool` gives the target's position
/// in the tool frame (for the slip during transport). Returns the outcome and the slip (m).
pub fn execute<B: Arm + Gripper>(
    exec: &mut SkillExecutor<B>,
    t: &PreparedTrialPlan,
    object_in_tool: &mut dyn FnMut(&mut SkillExecutor<B>) -> Option<Vec3>,
) -> (Result<(), stovsg_robot::skills::SkillError>, f64) {
    let mut slip = 0.0;
    let outcome = (|| {
        exec.approach_oriented(t.centroid, t.size, t.yaw)?;
        exec.descend(t.centroid, t.size)?;
        exec.grasp()?;
        exec.lift()?;
        let a = object_in_tool(exec);
        exec.transport(t.destination)?;
        let b = object_in_tool(exec);
        if let (Some(a), Some(b)) = (a, b) {
            slip = a.distance(b) as f64;
        }
        exec.place(t.destination)?;
        exec.release()?;
        exec.retreat()?;
        exec.home()
    })();
    (outcome, slip)
}

/// What [`execute`] needs of a trial.
#[derive(Clone, Copy, Debug)]
pub struct PreparedTrialPlan {
    /// Target centroid (m).
    pub centroid: [f64; 3],
    /// Target size along its footprint (m).
    pub size: [f64; 3],
    /// Footprint yaw (rad).
    pub yaw: f64,
    /// Destination (m).
    pub destination: [f64; 3],
}

impl PreparedTrial {
    /// The grounded arguments of the trial's skills.
    pub fn plan(&self) -> PreparedTrialPlan {
        PreparedTrialPlan {
            centroid: self.centroid,
            size: self.size,
            yaw: self.yaw,
            destination: self.destination,
        }
    }

    /// Runs the trial on the simulated arm directly.
    pub fn run_on_sim(self, model: &RobotModel) -> TrialResult {
        let kin = Kinematics::new(model);
        let target = self.ids[0];
        let plan = self.plan();
        let scene_model = self.scene_model.clone();
        let (backend, judge) = self.split();
        let t0 = backend.world.time();
        let mut exec = SkillExecutor::new(backend, model, judge.config.clone());
        exec.set_scene(scene_model);
        let mut tool_rel = |exec: &mut SkillExecutor<SimBackend>| -> Option<Vec3> {
            let q = exec.backend.current_joint_positions().ok()?;
            let tcp = stovsg_robot::model::to_pose(&kin.fk(&q).ok()?);
            let obj = exec.backend.world.pose(target)?;
            Some(tcp.inverse().transform_point(obj.translation))
        };
        let (outcome, slip) = execute(&mut exec, &plan, &mut tool_rel);
        let abstained = matches!(
            outcome,
            Err(stovsg_robot::skills::SkillError::WouldCollide { .. })
        );
        let check_times = exec.check_times().to_vec();
        let mut planning = BTreeMap::new();
        for (skill, t) in exec.planning_times() {
            *planning.entry(skill.to_string()).or_insert(0.0) += t;
        }
        let avoided = exec.avoided().iter().map(|s| s.to_string()).collect();
        let mut result = judge.judge(exec.backend.into_inner(), outcome, slip, t0);
        result.abstained = abstained;
        result.check_times = check_times;
        result.planning = planning;
        result.avoided = avoided;
        result
    }

    /// The world, and what judging the trial afterwards needs.
    pub fn split(self) -> (SimBackend, TrialJudge) {
        (
            self.backend,
            TrialJudge {
                trial: self.trial,
                kind_name: self.kind_name,
                target_kind: self.target_kind,
                ids: self.ids,
                before: self.before,
                disturbance: self.disturbance,
                destination: self.destination,
                width: self.size[0].min(self.size[1]),
                config: self.config,
            },
        )
    }
}

/// Judges a trial from the world after it.
pub struct TrialJudge {
    trial: usize,
    kind_name: &'static str,
    target_kind: stovsg_sim::ObjectKind,
    ids: Vec<InstanceId>,
    /// The target's pose before the trial.
    before: Pose,
    disturbance: Disturbance,
    destination: [f64; 3],
    width: f64,
    /// The skill settings.
    pub config: SkillConfig,
}

impl TrialJudge {
    /// Settles the world for 0.5 s and judges the placement, toppling, disturbance and slip;
    /// `t0` is the simulated time the trial started at.
    pub fn judge(
        self,
        mut backend: SimBackend,
        outcome: Result<(), stovsg_robot::skills::SkillError>,
        slip: f64,
        t0: f64,
    ) -> TrialResult {
        let TrialJudge {
            trial,
            kind_name,
            target_kind,
            ids,
            before,
            disturbance,
            destination,
            width,
            ..
        } = self;
        let dest = Vec3::new(destination[0] as f32, destination[1] as f32, 0.0);
        backend.run_for(0.5);
        let after = backend.world.pose(ids[0]).expect("pose");
        let goal = PlaceGoal::Point {
            point: dest,
            tolerance: 0.02,
        };
        let placement = judge::placement(&backend.world, ids[0], goal, "at").expect("target");
        let placement_error = placement.error;
        let disturbance = disturbance.largest(&backend.world);
        let failure = match outcome {
            Err(e) => Some(e.to_string()),
            Ok(()) if !placement.ok => placement.detail,
            Ok(()) if !is_round(&target_kind.shape) && upright(&before) && !upright(&after) => {
                Some("toppled: the object ended not upright".to_string())
            }
            Ok(()) if disturbance > 0.01 => Some(format!(
                "disturbed: another object moved {disturbance:.3} m"
            )),
            Ok(()) if slip > 0.01 => Some(format!(
                "slipped: {slip:.3} m in the fingers during transport"
            )),
            Ok(()) => None,
        };
        TrialResult {
            trial,
            object: kind_name.to_string(),
            success: failure.is_none(),
            failure,
            placement_error,
            disturbance,
            slip,
            sim_time: backend.world.time() - t0,
            width,
            abstained: false,
            check_times: Vec::new(),
            planning: BTreeMap::new(),
            avoided: Vec::new(),
            distractors: ids.len() - 1,
        }
    }
}

/// The sparse table: up to 3 distractors at least 0.2 m from the target and the destination
/// (the gripper body is 0.13 m long), 0.15 m from each other. Returns how many were placed.
fn sparse_distractors(
    library: &ObjectLibrary,
    rng: &mut ChaCha8Rng,
    taken: &mut Vec<Vec3>,
    objects: &mut Vec<PlacedObject>,
) -> Result<usize, ModelError> {
    let mut n_distractors = 0;
    for k in 0..3 {
        let far_from_task = |p: Vec3| {
            taken[..2]
                .iter()
                .all(|t| t.truncate().distance(p.truncate()) > 0.2)
        };
        let Some(p) = (0..20)
            .filter_map(|_| sample_xy(rng, taken, 0.15))
            .find(|p| far_from_task(*p))
        else {
            break;
        };
        taken.push(p);
        n_distractors += 1;
        let name = GRASPABLE[rng.random_range(0..GRASPABLE.len())];
        let kind = library.get(name).ok_or_else(|| missing_kind(name))?.clone();
        objects.push(resting(format!("distractor_{k}"), name, kind, p, 0.3));
    }
    Ok(n_distractors)
}

/// A dynamic object of library kind `kind_name` resting on the table at `at`, turned by `yaw`;
/// the lemon, the banana and the screwdriver lie on their side.
fn resting(
    name: String,
    kind_name: &str,
    kind: stovsg_sim::ObjectKind,
    at: Vec3,
    yaw: f32,
) -> PlacedObject {
    let rpy = if lies(kind_name) {
        [0.0, std::f32::consts::FRAC_PI_2, yaw]
    } else {
        [0.0, 0.0, yaw]
    };
    PlacedObject {
        name,
        pose: rest_pose(&kind, at, rpy),
        kind,
        body: BodyKind::Dynamic,
        motion: None,
        pushes: Vec::new(),
    }
}

fn missing_kind(name: &str) -> ModelError {
    ModelError::Invalid {
        file: "assets/objects/everyday.toml".into(),
        message: format!("the pick benchmark needs object `{name}`, which the library lacks"),
    }
}

/// Whether objects of `kind_name` are put down lying on their side (their own z axis
/// horizontal), as [`resting`] does.
fn lies(kind_name: &str) -> bool {
    matches!(kind_name, "lemon" | "banana" | "screwdriver")
}

/// The radius of the circle round an object's footprint as it rests ([`resting`]): a lying
/// object's own z axis is horizontal.
fn bounding_radius(kind_name: &str, kind: &stovsg_sim::ObjectKind) -> f32 {
    let h = kind.shape.half_extents();
    let along = if lies(kind_name) { h.z } else { h.x };
    along.hypot(h.y)
}

/// The dense table: up to 4 distractors 3–10 cm (edge to edge, by bounding circles) around the
/// target, up to 2 around the destination, and a tall one (a water bottle or a cracker box) near
/// the middle of the way between them; none overlapping another or outside the workspace.
/// Returns how many were placed.
fn dense_distractors(
    library: &ObjectLibrary,
    rng: &mut ChaCha8Rng,
    target: Vec3,
    target_r: f32,
    dest: Vec3,
    objects: &mut Vec<PlacedObject>,
) -> Result<usize, ModelError> {
    // (centre, bounding radius) of what is placed; the destination keeps a 5 cm circle free.
    let mut placed: Vec<(Vec3, f32)> = vec![(target, target_r), (dest, 0.05)];
    let mut n = 0;
    let mut place = |objects: &mut Vec<PlacedObject>,
                     rng: &mut ChaCha8Rng,
                     kind_name: &str,
                     around: Option<(Vec3, f32)>|
     -> Result<(), ModelError> {
        let kind = library
            .get(kind_name)
            .ok_or_else(|| missing_kind(kind_name))?
            .clone();
        let r = bounding_radius(kind_name, &kind);
        for _ in 0..40 {
            let p = match around {
                Some((c, rc)) => {
                    let a = rng.random_range(0.0..std::f32::consts::TAU);
                    let d = rc + r + rng.random_range(0.03..0.10);
                    c + Vec3::new(a.cos(), a.sin(), 0.0) * d
                }
                None => {
                    let s = rng.random_range(0.35..0.65);
                    let side = Vec3::new(-(dest - target).y, (dest - target).x, 0.0)
                        .normalize_or_zero()
                        * rng.random_range(-0.04..0.04);
                    target + (dest - target) * s + side
                }
            };
            let free = placed
                .iter()
                .all(|(q, rq)| q.truncate().distance(p.truncate()) > rq + r + 0.01);
            if in_workspace(p) && p.x > 0.22 && free {
                let yaw = rng.random_range(-1.5f32..1.5);
                objects.push(resting(format!("distractor_{n}"), kind_name, kind, p, yaw));
                placed.push((p, r));
                n += 1;
                return Ok(());
            }
        }
        Ok(())
    };
    let tall = ["water_bottle", "cracker_box"][rng.random_range(0..2)];
    place(objects, rng, tall, None)?;
    for k in 0..6 {
        let around = if k < 4 {
            (target, target_r)
        } else {
            (dest, 0.05)
        };
        let name = GRASPABLE[rng.random_range(0..GRASPABLE.len())];
        place(objects, rng, name, Some(around))?;
    }
    Ok(n)
}

fn rest_pose(kind: &stovsg_sim::ObjectKind, at: Vec3, rpy: [f32; 3]) -> Pose {
    let rot = Pose::from_xyz_rpy([0.0; 3], rpy).rotation;
    let h = kind.shape.half_extents();
    let m = glam::Mat3::from_quat(rot);
    let half_z = m.row(2).abs().dot(h);
    Pose::new(Vec3::new(at.x, at.y, half_z), rot)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The corners of a placed object's box, projected on the table (m).
    fn footprint(o: &PlacedObject) -> Vec<glam::Vec2> {
        let h = o.kind.shape.half_extents();
        let mut corners = Vec::new();
        for sx in [-1.0, 1.0] {
            for sy in [-1.0, 1.0] {
                for sz in [-1.0, 1.0] {
                    let local = Vec3::new(sx * h.x, sy * h.y, sz * h.z);
                    let p = o.pose.translation + o.pose.rotation * local;
                    corners.push(p.truncate());
                }
            }
        }
        corners
    }

    #[test]
    fn dense_distractors_keep_out_of_the_destinations_free_circle_lying_ones_too() {
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets");
        let mut library = ObjectLibrary::new();
        library.load(&assets.join("objects/everyday.toml")).unwrap();
        let (target, dest) = (Vec3::new(0.4, -0.15, 0.0), Vec3::new(0.4, 0.15, 0.0));
        let mut lying = 0;
        for seed in 0..200 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut objects = Vec::new();
            dense_distractors(&library, &mut rng, target, 0.03, dest, &mut objects).unwrap();
            for o in &objects {
                lying += usize::from(lies(&o.kind.name));
                // The bounding circles are 1 cm apart at least, so every corner of the box
                // stays outside the destination's 5 cm circle by as much.
                let nearest = footprint(o)
                    .iter()
                    .map(|c| c.distance(dest.truncate()))
                    .fold(f32::INFINITY, f32::min);
                assert!(
                    nearest > 0.06 - 1e-4,
                    "seed {seed}: {} at {nearest:.3} m",
                    o.name
                );
            }
        }
        assert!(lying > 50, "only {lying} lying distractors drawn");
    }
}
