//! What the grounded planner asks of a scene, as a trait: the whole ST-OVSG answers it
//! ([`SceneGraph`]), and so does a task subgraph alone ([`crate::subgraph_planner`]), so that one
//! grounding logic runs on either and a planner fed only the subgraph JSON is the grounded
//! planner with less to see.

use stovsg_perception::frame_graph::{FrameGraph, Node};
use stovsg_perception::graph::{GONE_FRAMES, MISS_WINDOW, SIZE_VIEWS, SceneGraph};
use stovsg_perception::tracking::TrackId;

/// The queries grounding makes.
pub trait GroundingScene {
    /// The frame graph the operator was seeing at `t` (their clock).
    fn seen_at(&self, t: f64) -> Option<&FrameGraph>;
    /// The newest frame graph the robot had captured by `t`.
    fn captured_by(&self, t: f64) -> Option<&FrameGraph>;
    /// The frame graph of frame `n`, if this scene has it.
    fn frame(&self, n: u64) -> Option<&FrameGraph>;
    /// The scene someone looking at `frame` has in mind (see [`SceneGraph::scene_around`]).
    fn scene_around(&self, frame: &FrameGraph) -> FrameGraph;
    /// Frames captured up to [`MISS_WINDOW`] before `frame`, newest first: where a referent the
    /// detector missed in `frame` is looked for.
    fn missed_in(&self, frame: &FrameGraph) -> Vec<&FrameGraph>;
    /// The tracks someone looking at `frame` had in view (see [`SceneGraph::seen_around`]).
    fn seen_around(&self, frame: &FrameGraph) -> Vec<TrackId>;
    /// The label a track is known by (see [`SceneGraph::track_label`]).
    fn track_label(&self, track: TrackId) -> Option<String>;
    /// The words that mean `label`, itself first.
    fn words_for(&self, label: &str) -> Vec<String>;
    /// Every label in the scene, node labels and track labels.
    fn labels(&self) -> Vec<String>;
    /// Whether `track` has moved (see [`SceneGraph::has_moved`]).
    fn has_moved(&self, track: TrackId, frame: &FrameGraph) -> bool;
    /// A track's typical box volume (m³) by `t` (see [`SceneGraph::typical_volume`]).
    fn typical_volume(&self, track: TrackId, t: f64) -> Option<f32>;
    /// Whether the robot's frames by `t` show the track's place empty (see
    /// [`SceneGraph::gone_by`], over [`GONE_FRAMES`] frames).
    fn gone_by(&self, track: TrackId, t: f64) -> bool;
    /// The state to act on for a track and how it was found (see
    /// [`SceneGraph::current_view`]).
    fn current_view(&self, track: TrackId) -> Option<(Node, String)>;
}

impl GroundingScene for SceneGraph {
    fn seen_at(&self, t: f64) -> Option<&FrameGraph> {
        SceneGraph::seen_at(self, t)
    }
    fn captured_by(&self, t: f64) -> Option<&FrameGraph> {
        SceneGraph::captured_by(self, t)
    }
    fn frame(&self, n: u64) -> Option<&FrameGraph> {
        self.frames.iter().find(|g| g.frame == n)
    }
    fn scene_around(&self, frame: &FrameGraph) -> FrameGraph {
        SceneGraph::scene_around(self, frame)
    }
    fn missed_in(&self, frame: &FrameGraph) -> Vec<&FrameGraph> {
        self.frames
            .iter()
            .rev()
            .filter(|g| {
                g.capture_time < frame.capture_time
                    && g.capture_time >= frame.capture_time - MISS_WINDOW
            })
            .collect()
    }
    fn seen_around(&self, frame: &FrameGraph) -> Vec<TrackId> {
        SceneGraph::seen_around(self, frame)
    }
    fn track_label(&self, track: TrackId) -> Option<String> {
        SceneGraph::track_label(self, track)
    }
    fn words_for(&self, label: &str) -> Vec<String> {
        SceneGraph::words_for(self, label)
            .into_iter()
            .map(str::to_string)
            .collect()
    }
    fn labels(&self) -> Vec<String> {
        let mut words = Vec::new();
        let mut tracks = Vec::new();
        for f in &self.frames {
            for n in &f.nodes {
                words.push(n.label.clone());
                tracks.push(n.track);
            }
        }
        tracks.sort();
        tracks.dedup();
        words.extend(
            tracks
                .into_iter()
                .filter_map(|t| SceneGraph::track_label(self, t)),
        );
        words.sort();
        words.dedup();
        words
    }
    fn has_moved(&self, track: TrackId, frame: &FrameGraph) -> bool {
        SceneGraph::has_moved(self, track, frame)
    }
    fn typical_volume(&self, track: TrackId, t: f64) -> Option<f32> {
        SceneGraph::typical_volume(self, track, t, SIZE_VIEWS)
    }
    fn gone_by(&self, track: TrackId, t: f64) -> bool {
        SceneGraph::gone_by(self, track, t, GONE_FRAMES)
    }
    fn current_view(&self, track: TrackId) -> Option<(Node, String)> {
        SceneGraph::current_view(self, track).map(|v| (v.node, v.source.to_string()))
    }
}
