//! Every weight and threshold of the scene graph in one place, with documented defaults (see each
//! part's documentation); serialisable, so an experiment can record or load the exact settings.

use serde::{Deserialize, Serialize};

use crate::detector::GtNoise;
use crate::eval::EvalConfig;
use crate::lifting::LiftConfig;
use crate::spatial::{ResolveWeights, SpatialConfig};
use crate::subgraph::SubgraphConfig;
use crate::tracking::TrackerConfig;
use crate::visibility::VisibilityConfig;

/// All settings of the ST-OVSG; the pipeline is built from one (see
/// [`crate::pipeline::Pipeline::new`]), and every threshold in it is defined once, in the part it
/// belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GraphConfig {
    /// 3D lifting: point budget, outlier rejection, size trimming.
    pub lift: LiftConfig,
    /// Points kept per node in the frame graph (the lifting itself uses `lift.max_points`).
    pub node_points: usize,
    /// Temporal association: w_pos, w_vis, δ_cls, d_max, η, grace period, moved threshold, min hits.
    pub tracker: TrackerConfig,
    /// Geometric spatial relations.
    pub spatial: SpatialConfig,
    /// Relation-proposal resolution: w_iou, w_area, w_ctr.
    pub resolve: ResolveWeights,
    /// Task subgraph: K, β, history length.
    pub subgraph: SubgraphConfig,
    /// Ground-truth detector noise.
    pub detector_noise: GtNoise,
    /// Evaluation tolerances (the thresholds shared with the graph come from `tracker`).
    pub eval: EvalConfig,
    /// The occluded / vacated test of undetected tracks.
    pub visibility: VisibilityConfig,
}

/// Points kept per node by default.
pub const NODE_POINTS: usize = 64;

impl Default for GraphConfig {
    fn default() -> Self {
        Self {
            lift: LiftConfig::default(),
            node_points: NODE_POINTS,
            tracker: TrackerConfig::default(),
            spatial: SpatialConfig::default(),
            resolve: ResolveWeights::default(),
            subgraph: SubgraphConfig::default(),
            detector_noise: GtNoise::default(),
            eval: EvalConfig::default(),
            visibility: VisibilityConfig::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_the_documented_ones_and_round_trip() {
        let c = GraphConfig::default();
        assert_eq!(
            (
                c.tracker.w_pos,
                c.tracker.w_vis,
                c.tracker.delta_cls,
                c.tracker.d_max,
                c.tracker.eta
            ),
            (0.5, 0.3, 0.2, 0.3, 0.5)
        );
        assert_eq!((c.subgraph.top_k, c.subgraph.beta), (5, 0.5));
        let j = serde_json::to_string(&c).unwrap();
        assert_eq!(serde_json::from_str::<GraphConfig>(&j).unwrap(), c);
        // Partial settings fill in the defaults.
        let p: GraphConfig = serde_json::from_str(r#"{"tracker": {"w_pos": 0.5, "w_vis": 0.3, "delta_cls": 0.2, "d_max": 0.3, "eta": 0.4, "grace_period": 3.0, "moved_threshold": 0.03, "min_hits": 3}}"#).unwrap();
        assert_eq!(p.tracker.eta, 0.4);
        assert_eq!(p.spatial, SpatialConfig::default());
    }
}
