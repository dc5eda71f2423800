//! The skills' collision model of the scene, built from what the robot perceives (issue 20): the
//! ST-OVSG graph's object nodes at execution time, never the simulator's truth.
//!
//! Each object of the newest frame graph becomes the convex hull of its lifted points and of
//! their shadows on the table (tighter than a box round a diagonal forearm or a round object),
//! or, with too few points, a box: its oriented footprint (yaw and extents) and height where
//! lifting gave one, else its axis-aligned size, centred on its centroid. Tracks the newest frame did not detect but that are still believed there (hidden
//! behind something, or missed by the detector where the depth agrees with their surface) stay,
//! as last seen; tracks whose place is seen empty or out of view are left out. The detector
//! reports neither the table nor the robot, so neither is an obstacle.

use stovsg_perception::frame_graph::Node;
use stovsg_perception::graph::SceneGraph;
use stovsg_perception::visibility::Visibility;
use stovsg_robot::clearance::{Obstacle, SceneModel};

/// The obstacle of one node over a table top at `table_z`: named `label#track`.
fn obstacle(n: &Node, table_z: f64) -> Obstacle {
    let c = n.centroid.as_dvec3().to_array();
    let (extents, yaw) = match &n.footprint {
        Some(f) => ([f.extents[0] as f64, f.extents[1] as f64], f.yaw as f64),
        None => ([n.size.x as f64, n.size.y as f64], 0.0),
    };
    let points: Vec<[f64; 3]> = n.points.iter().map(|p| p.as_dvec3().to_array()).collect();
    Obstacle::from_box(
        &format!("{}#{}", n.label, n.track.0),
        c,
        [extents[0], extents[1], n.size.z as f64],
        yaw,
    )
    .with_hull_of(&points, table_z)
}

/// The scene model of `graph` as the robot has it now (its newest frame), over a table top at
/// `table_z`. An empty graph gives a table with nothing on it.
pub fn from_graph(graph: &SceneGraph, table_z: f64) -> SceneModel {
    let mut obstacles = Vec::new();
    if let Some(newest) = graph.frames.last() {
        obstacles.extend(newest.nodes.iter().map(|n| obstacle(n, table_z)));
        for u in &newest.unseen {
            if matches!(u.visibility, Visibility::Occluded | Visibility::Undetected) {
                let last = graph
                    .frames
                    .iter()
                    .rev()
                    .find_map(|g| g.nodes.iter().find(|n| n.track == u.track));
                obstacles.extend(last.map(|n| obstacle(n, table_z)));
            }
        }
    }
    SceneModel { table_z, obstacles }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;
    use stovsg_perception::frame_graph::FrameGraph;
    use stovsg_perception::lifting::Footprint;
    use stovsg_perception::tracking::TrackId;
    use stovsg_perception::visibility::Unseen;

    fn node(track: u64, label: &str, centroid: [f32; 3], size: [f32; 3]) -> Node {
        Node {
            track: TrackId(track),
            label: label.into(),
            score: 1.0,
            bbox: [0; 4],
            centroid: Vec3::from(centroid),
            size: Vec3::from(size),
            footprint: None,
            points: Vec::new(),
            f_img: Vec::new(),
            colour: None,
            f_txt: Vec::new(),
            observed_at: 0.0,
            gt_id: None,
        }
    }

    fn frame(n: u64, nodes: Vec<Node>, unseen: Vec<Unseen>) -> FrameGraph {
        FrameGraph {
            frame: n,
            capture_time: n as f64 * 0.1,
            latency: 0.0,
            nodes,
            temporal: Vec::new(),
            spatial: Vec::new(),
            skipped: Vec::new(),
            unseen,
            camera: None,
        }
    }

    #[test]
    fn the_newest_frames_objects_and_the_hidden_ones_are_obstacles() {
        let mut mug = node(1, "mug", [0.4, 0.1, 0.05], [0.08, 0.08, 0.1]);
        mug.footprint = Some(Footprint {
            yaw: 0.3,
            extents: [0.09, 0.07],
        });
        let can = node(2, "can", [0.5, -0.1, 0.06], [0.066, 0.066, 0.12]);
        let ball = node(3, "ball", [0.3, 0.2, 0.03], [0.06; 3]);
        let graph = SceneGraph {
            frames: vec![
                frame(0, vec![mug.clone(), can.clone(), ball.clone()], Vec::new()),
                frame(
                    1,
                    vec![mug],
                    vec![
                        Unseen {
                            track: TrackId(2),
                            visibility: Visibility::Occluded,
                        },
                        Unseen {
                            track: TrackId(3),
                            visibility: Visibility::Vacated,
                        },
                    ],
                ),
            ],
            ..Default::default()
        };
        let m = from_graph(&graph, 0.0);
        let names: Vec<&str> = m.obstacles.iter().map(|o| o.name.as_str()).collect();
        assert_eq!(names, ["mug#1", "can#2"], "the vacated ball is gone");
        let mug = &m.obstacles[0];
        assert!((mug.yaw - 0.3).abs() < 1e-6);
        let h = mug.half_extents;
        assert!(
            (h[0] - 0.045).abs() < 1e-6
                && (h[1] - 0.035).abs() < 1e-6
                && (h[2] - 0.05).abs() < 1e-6
        );
        assert!((m.obstacles[1].centre[0] - 0.5).abs() < 1e-6);
        assert!(from_graph(&SceneGraph::default(), 0.0).obstacles.is_empty());
        assert!(
            m.obstacles.iter().all(|o| o.hull.is_empty()),
            "no points, boxes"
        );
    }

    #[test]
    fn a_node_with_points_is_their_hull_down_to_the_table() {
        // A forearm-like bar lying diagonally 10-14 cm above the table.
        let mut bar = node(4, "forearm", [0.4, 0.0, 0.12], [0.3, 0.3, 0.04]);
        // 2 cm thick across the diagonal.
        bar.points = (0..40)
            .flat_map(|i| {
                let t = i as f32 / 39.0 - 0.5;
                [
                    (0.10f32, 0.01f32),
                    (0.14, 0.01),
                    (0.10, -0.01),
                    (0.14, -0.01),
                ]
                .map(|(z, d)| Vec3::new(0.4 + 0.3 * t + d, 0.3 * t - d, z))
            })
            .collect();
        let graph = SceneGraph {
            frames: vec![frame(0, vec![bar], Vec::new())],
            ..Default::default()
        };
        let m = from_graph(&graph, 0.0);
        let o = &m.obstacles[0];
        assert!(!o.hull.is_empty());
        // Its vertices: on the bar's line or its shadow on the table, never at the box's corners.
        for v in &o.hull {
            let (x, y) = (v[0], v[1]);
            assert!((x - y).abs() < 0.0201, "{v:?} is off the diagonal");
            let z = o.centre[2] as f32 + v[2];
            assert!(
                z.abs() < 1e-4 || (0.1..=0.1401).contains(&z),
                "{v:?} at height {z}"
            );
        }
    }
}
