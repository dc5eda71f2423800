//! # stovsg-planner
//!
//! Planners turn an operator's instruction and the ST-OVSG into a grounded plan. Today this crate
//! holds the grounded action type that plans are made of; the planner trait, the deterministic
//! latency-aware and naive planners and the LVLM planner arrive with issue 5.

use glam::Vec3;
use serde::{Deserialize, Serialize};

/// A high-level action with grounded arguments (world frame, metres).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "action", rename_all = "snake_case", deny_unknown_fields)]
pub enum Action {
    /// Pick the tracked object `target` whose centroid and size are given.
    Pick {
        /// Track id in the scene graph.
        target: u64,
        /// Grounded centroid (m).
        centroid: Vec3,
        /// Grounded size, full extents (m).
        size: Vec3,
    },
    /// Place the held object at `point`.
    Place {
        /// Destination point (m).
        point: Vec3,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn actions_round_trip_through_json_and_reject_unknown_fields() {
        let a = Action::Pick {
            target: 3,
            centroid: Vec3::new(0.4, 0.1, 0.05),
            size: Vec3::splat(0.08),
        };
        let j = serde_json::to_string(&a).unwrap();
        assert!(j.contains("\"action\":\"pick\""), "{j}");
        assert_eq!(serde_json::from_str::<Action>(&j).unwrap(), a);
        let bad = r#"{"action":"place","point":[0,0,0],"speed":1}"#;
        assert!(serde_json::from_str::<Action>(bad).is_err());
        assert!(serde_json::from_str::<Action>(r#"{"action":"fly"}"#).is_err());
    }
}
