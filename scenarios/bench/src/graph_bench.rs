//! `bench graph`: perception's speed — the graph update for 50 objects, lifting a frame, a
//! 100×100 assignment.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;
use stovsg_core::median;
use stovsg_robot_sim::SimScene;
use stovsg_sim::{Renderer, Scene};

/// Perception speed.
#[derive(Clone, Debug, Serialize)]
pub struct GraphBench {
    /// Tracks and detections per frame in the update benchmark.
    pub objects: usize,
    /// Median time of one graph update (association + spatial edges) for `objects` detections (ms).
    pub update_ms: f64,
    /// Median time to lift every mask of a rendered 640×480 tabletop frame, the depth filter on
    /// (the default configuration) (ms).
    pub lift_frame_ms: f64,
    /// The same with the depth filter off (ms): the filter's own cost is the difference.
    pub lift_frame_unfiltered_ms: f64,
    /// Masks lifted in that frame.
    pub lifted_masks: usize,
    /// Median time of one 100×100 assignment on the stored scipy reference matrices (µs).
    pub assignment_100_us: f64,
}

/// The first frame of `scene` (after 0.3 s of physics, sensor noise on) and the ground-truth
/// mask of every instance in it but the background and the table.
pub(crate) fn object_masks(
    scene: &Path,
) -> anyhow::Result<(
    stovsg_perception::RgbdFrame,
    Vec<stovsg_perception::lifting::Mask>,
)> {
    use stovsg_perception::lifting::Mask;
    let spec = Scene::load(scene)?;
    let mut sim = SimScene::new(&spec)?;
    sim.step_until(0.3);
    let mut r = Renderer::new(spec.camera.intrinsics)?;
    let sensor =
        stovsg_sim::RgbdSensor::new(spec.camera, stovsg_sim::SensorNoise::default(), spec.seed);
    let frame = sensor.capture(&mut r, &sim.world, 0)?;
    let ids = frame.ids.clone().unwrap_or_default();
    let k = frame.intrinsics;
    let masks = Mask::all_from_ids(&ids, k.width, k.height)
        .into_iter()
        .filter(|(id, _)| *id > 1)
        .map(|(_, m)| m)
        .collect();
    Ok((frame, masks))
}

/// The assignment reference cases (scipy's answers to seeded cost matrices).
const LSAP_REFERENCE: &str = include_str!("../../../perception/tests/data/lsap_reference.json");

/// Times the graph update for 50 objects, lifting a frame, and a 100×100 assignment.
pub fn graph_bench(scene: &Path) -> anyhow::Result<GraphBench> {
    use rand::{RngExt, SeedableRng};
    use stovsg_perception::assignment::{CostMatrix, solve};
    use stovsg_perception::frame_graph::Node;
    use stovsg_perception::lifting::{LiftConfig, lift};
    use stovsg_perception::pipeline::spatial_edges;
    use stovsg_perception::spatial::SpatialConfig;
    use stovsg_perception::tracking::{Observation, TrackId, Tracker, TrackerConfig};
    // Graph update: 50 objects jittering a little each frame, 300 frames.
    let objects = 50;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let base: Vec<Observation> = (0..objects)
        .map(|k| Observation {
            label: format!("class{}", k % 12),
            centroid: glam::Vec3::new(
                rng.random_range(0.2..0.8),
                rng.random_range(-0.4..0.4),
                0.05,
            ),
            size: glam::Vec3::splat(0.06),
            f_img: (0..64).map(|_| rng.random_range(0.0f32..1.0)).collect(),
            bbox: [0; 4],
        })
        .collect();
    let cam = stovsg_perception::Pose::look_at(
        glam::Vec3::new(1.5, 0.3, 1.0),
        glam::Vec3::new(0.4, 0.0, 0.1),
        glam::Vec3::Z,
    )
    .ok_or_else(|| anyhow::anyhow!("camera"))?;
    let mut tracker = Tracker::new(TrackerConfig::default());
    let mut times = Vec::new();
    for f in 0..300u64 {
        let obs: Vec<Observation> = base
            .iter()
            .map(|o| Observation {
                centroid: o.centroid
                    + glam::Vec3::new(
                        rng.random_range(-0.003..0.003),
                        rng.random_range(-0.003..0.003),
                        0.0,
                    ),
                ..o.clone()
            })
            .collect();
        let t = Instant::now();
        let a = tracker.update(f, f as f64 / 30.0, &obs)?;
        let nodes: Vec<Node> = obs
            .iter()
            .zip(&a.tracks)
            .map(|(o, tr)| Node {
                track: *tr,
                label: o.label.clone(),
                score: 1.0,
                bbox: [0; 4],
                centroid: o.centroid,
                size: o.size,
                footprint: None,
                points: vec![],
                f_img: o.f_img.clone(),
                colour: None,
                f_txt: vec![],
                observed_at: 0.0,
                gt_id: None,
            })
            .collect();
        std::hint::black_box(spatial_edges(&nodes, &cam, &SpatialConfig::default()));
        times.push(t.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(TrackId(0));
    }
    let update_ms = median(times);
    // Lifting: every object mask of the standard scene, ideal render with noise.
    let (frame, masks) = object_masks(scene)?;
    let lift_ms = |cfg: LiftConfig| {
        let times = (0..30)
            .map(|_| {
                let t = Instant::now();
                for m in &masks {
                    let _ = std::hint::black_box(lift(&frame, m, &cfg));
                }
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        median(times)
    };
    let lift_frame_ms = lift_ms(LiftConfig::default());
    let lift_frame_unfiltered_ms = lift_ms(LiftConfig {
        depth_median: 0,
        ..LiftConfig::default()
    });
    // Assignment on the stored 100×100 reference matrices (the ones `scripts/bench_scipy_lsap.py`
    // times scipy on), built into the binary so the benchmark runs from anywhere.
    let v: serde_json::Value = serde_json::from_str(LSAP_REFERENCE)?;
    let mut times = Vec::new();
    for c in v["cases"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(|c| c["rows"] == 100 && c["cols"] == 100)
    {
        let cost: Vec<f64> = serde_json::from_value(c["cost"].clone())?;
        let m = CostMatrix::new(100, 100, cost)?;
        for _ in 0..50 {
            let t = Instant::now();
            std::hint::black_box(solve(&m)?);
            times.push(t.elapsed().as_secs_f64() * 1e6);
        }
    }
    Ok(GraphBench {
        objects,
        update_ms,
        lift_frame_ms,
        lift_frame_unfiltered_ms,
        lifted_masks: masks.len(),
        assignment_100_us: median(times),
    })
}
