//! Every weight and threshold of the scene graph in one place, with documented defaults (see each
//! part's documentation); serialisable, so an experiment can record or load the exact settings.

use serde::{Deserialize, Serialize};

use crate::detector::GtNoise;
use crate::eval::EvalConfig;
use crate::lifting::LiftConfig;
use crate::spatial::{ResolveWeights, SpatialConfig};
use crate::subgraph::SubgraphConfig;
use crate::tracking::TrackerConfig;

/// All settings of the ST-OVSG.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GraphConfig {
    /// 3D lifting: point budget, outlier rejection, size trimming.
    pub lift: LiftConfig,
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
    /// Evaluation tolerances.
    pub eval: EvalConfig,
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
