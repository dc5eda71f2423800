//! The graph of one frame M_n: object nodes (label, box, centroid, size, points, features,
//! observation time τ_n + Δt_n), the spatial edges among them, the temporal edges the frame
//! created, and the latency tag (τ_n, Δt_n). The pipeline produces them; the scene graph, the
//! subgraph, the evaluator and the planners read them.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::spatial::Relation;
use crate::tracking::{TemporalEdge, TrackId};
use crate::visibility::Unseen;

/// A spatial edge `subject relation object` between two nodes of a frame graph.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpatialEdge {
    /// Subject track.
    pub subject: TrackId,
    /// The relation.
    pub relation: Relation,
    /// Object track.
    pub object: TrackId,
    /// Whether it came from a detector's relation proposal (resolved by the interaction-box cost)
    /// rather than from geometry.
    #[serde(default)]
    pub proposed: bool,
}

/// One object node of a frame graph.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Node {
    /// Track id (stable across frames).
    pub track: TrackId,
    /// Open-vocabulary label as detected.
    pub label: String,
    /// Detection score.
    pub score: f32,
    /// Bounding box (u_min, v_min, u_max, v_max).
    pub bbox: [u32; 4],
    /// Centre (m, world): the midpoint of the lifted points' robust extents.
    pub centroid: Vec3,
    /// Size (m).
    pub size: Vec3,
    /// Oriented footprint on the table.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub footprint: Option<crate::lifting::Footprint>,
    /// Downsampled points (m, world).
    pub points: Vec<Vec3>,
    /// Visual feature f_img.
    pub f_img: Vec<f32>,
    /// Mean colour of the mask's pixels (sRGB, 0–255), for colour words.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub colour: Option<[u8; 3]>,
    /// Text feature f_txt of the label (not serialised: it is recomputed from the label).
    #[serde(skip)]
    pub f_txt: Vec<f32>,
    /// Observation time τ_n + Δt_n (s).
    pub observed_at: f64,
    /// Ground-truth instance (evaluation only).
    pub gt_id: Option<stovsg_core::InstanceId>,
}

/// The graph of one frame M_n.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameGraph {
    /// Frame index n.
    pub frame: u64,
    /// Capture time τ_n (s).
    pub capture_time: f64,
    /// Transmission latency Δt_n (s).
    pub latency: f64,
    /// Object nodes.
    pub nodes: Vec<Node>,
    /// Temporal edges created by this frame.
    pub temporal: Vec<TemporalEdge>,
    /// Spatial edges among this frame's nodes (by track id).
    pub spatial: Vec<SpatialEdge>,
    /// Detections dropped, with the reason (empty mask, no valid depth, …).
    pub skipped: Vec<String>,
    /// Confirmed tracks not detected in this frame (and not yet gone past the grace period), with
    /// what the depth image says about the place they were last seen (see [`crate::visibility`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unseen: Vec<Unseen>,
    /// Where the camera was when it captured the frame (world, m), when known: an object's image
    /// box shrinks with the square of its distance, so views are compared by its area times
    /// that.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<glam::Vec3>,
}
