//! Plans: sequences of high-level actions with grounded arguments (world frame, metres), and
//! their validation. Nothing reaches the skill executor without passing [`validate`].

use glam::Vec3;
use serde::{Deserialize, Serialize};
use stovsg_perception::tracking::TrackId;

/// Version tag of the plan JSON (`assets/schemas/plan.schema.json`).
pub const SCHEMA: &str = "stovsg-plan/1";

/// How a destination relates to where the object goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlaceRelation {
    /// Inside a container.
    In,
    /// On top of a surface or object.
    On,
    /// Beside an object.
    NextTo,
}

impl PlaceRelation {
    /// The preposition, as an operator says it ("in", "on", "next to").
    pub fn phrase(self) -> &'static str {
        match self {
            PlaceRelation::In => "in",
            PlaceRelation::On => "on",
            PlaceRelation::NextTo => "next to",
        }
    }
}

/// Where a placed object goes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Destination {
    /// A tracked object (a bowl, a tray, a hand), grounded to its current state.
    Object {
        /// Track id.
        track: TrackId,
        /// Grounded centroid (m).
        centroid: Vec3,
        /// Grounded size (m).
        size: Vec3,
        /// In, on or next to it.
        relation: PlaceRelation,
    },
    /// A point on the table.
    Point {
        /// The point (m).
        point: Vec3,
    },
}

/// One action.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "action", rename_all = "snake_case", deny_unknown_fields)]
pub enum Action {
    /// Pick the tracked object `target` whose current centroid and size are given.
    Pick {
        /// Track id in the scene graph.
        target: TrackId,
        /// Grounded centroid (m).
        centroid: Vec3,
        /// Grounded size, full extents (m).
        size: Vec3,
        /// Grounded oriented footprint, when the perception gives one: the gripper closes across
        /// it.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        footprint: Option<stovsg_perception::lifting::Footprint>,
    },
    /// Place the held object at `destination`.
    Place {
        /// Where.
        destination: Destination,
    },
}

/// What a planner grounded a phrase to, and why (for reports).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grounding {
    /// The phrase ("the red mug next to the bowl").
    pub phrase: String,
    /// The track it was grounded to.
    pub track: TrackId,
    /// Frame graph it was grounded in.
    pub frame: u64,
    /// A sentence on why.
    pub why: String,
}

/// A plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    /// Always [`SCHEMA`].
    pub schema: String,
    /// Which planner made it.
    pub planner: String,
    /// The instruction.
    pub instruction: String,
    /// The actions, in order.
    pub actions: Vec<Action>,
    /// What was grounded, and why.
    pub grounding: Vec<Grounding>,
}

/// Why a planner declines to act.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AbstainReason {
    /// Nothing in the scene is what the operator referred to (any more).
    NotFound,
    /// Several objects fit the description equally well.
    Ambiguous,
    /// The referent is there but the robot cannot grasp it (too wide, out of reach).
    CannotGrasp,
    /// The skills found no way to carry the plan out without touching something else (their
    /// collision checks refused before the arm moved).
    CannotReach,
}

impl AbstainReason {
    /// The snake-case name.
    pub fn name(self) -> &'static str {
        match self {
            AbstainReason::NotFound => "not_found",
            AbstainReason::Ambiguous => "ambiguous",
            AbstainReason::CannotGrasp => "cannot_grasp",
            AbstainReason::CannotReach => "cannot_reach",
        }
    }
}

/// A planner's answer that it will not act, with the reason to tell the operator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Abstention {
    /// The kind of reason.
    pub reason: AbstainReason,
    /// A sentence for the operator.
    #[serde(default)]
    pub detail: String,
}

/// What a planner decided: a validated plan to run, or an abstention (the arm does not move).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Decision {
    /// Run this plan.
    Act(Plan),
    /// Do nothing, and tell the operator why.
    Abstain(Abstention),
}

impl Decision {
    /// The plan, when the planner acts.
    pub fn plan(&self) -> Option<&Plan> {
        match self {
            Decision::Act(p) => Some(p),
            Decision::Abstain(_) => None,
        }
    }
}

/// The robot's reachable workspace (world frame, m): an axis-aligned box.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Workspace {
    /// Lower corner.
    pub min: Vec3,
    /// Upper corner.
    pub max: Vec3,
}

impl Default for Workspace {
    /// A sanity bound about the xArm 6 on the standard table (0–1 m in front, ±0.6 m sideways,
    /// up to 0.6 m high): a plan outside it is malformed. Whether the arm reaches a pose is the
    /// skills' IK check before anything moves (a plan it refuses is an abstention,
    /// `cannot_reach`), not this box.
    fn default() -> Self {
        Self {
            min: Vec3::new(0.0, -0.6, -0.01),
            max: Vec3::new(1.0, 0.6, 0.6),
        }
    }
}

/// Why a plan is refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PlanError {
    /// Wrong schema tag.
    #[error("schema `{0}`, expected `{SCHEMA}`")]
    Schema(String),
    /// No actions.
    #[error("the plan has no actions")]
    Empty,
    /// A track the plan refers to is not among the allowed ones.
    #[error("action {action}: track {track} is not in the scene graph given to the planner")]
    UnknownTrack {
        /// Action index.
        action: usize,
        /// The track.
        track: u64,
    },
    /// A coordinate outside the workspace or not finite.
    #[error("action {action}: {what} ({:.3}, {:.3}, {:.3}) is outside the robot's workspace", at[0], at[1], at[2])]
    OutOfWorkspace {
        /// Action index.
        action: usize,
        /// Which point.
        what: &'static str,
        /// The point.
        at: [f32; 3],
    },
    /// A size that is not positive and finite.
    #[error("action {action}: size ({:.3}, {:.3}, {:.3}) must be positive", size[0], size[1], size[2])]
    BadSize {
        /// Action index.
        action: usize,
        /// The size.
        size: [f32; 3],
    },
    /// Place without a pick before it, or two picks in a row.
    #[error("action {action}: {message}")]
    Sequence {
        /// Action index.
        action: usize,
        /// What is wrong.
        message: String,
    },
}

fn inside(w: &Workspace, p: Vec3) -> bool {
    p.is_finite() && p.cmpge(w.min).all() && p.cmple(w.max).all()
}

/// Checks a plan: schema, known tracks, coordinates in the workspace, sizes, pick/place order.
pub fn validate(plan: &Plan, known_tracks: &[TrackId], ws: &Workspace) -> Result<(), PlanError> {
    if plan.schema != SCHEMA {
        return Err(PlanError::Schema(plan.schema.clone()));
    }
    if plan.actions.is_empty() {
        return Err(PlanError::Empty);
    }
    let mut holding = false;
    for (i, a) in plan.actions.iter().enumerate() {
        let check_track = |t: &TrackId| {
            if known_tracks.contains(t) {
                Ok(())
            } else {
                Err(PlanError::UnknownTrack {
                    action: i,
                    track: t.0,
                })
            }
        };
        let check_point = |what, p: Vec3| {
            if inside(ws, p) {
                Ok(())
            } else {
                Err(PlanError::OutOfWorkspace {
                    action: i,
                    what,
                    at: p.to_array(),
                })
            }
        };
        let check_size = |s: Vec3| {
            if s.is_finite() && s.cmpgt(Vec3::ZERO).all() {
                Ok(())
            } else {
                Err(PlanError::BadSize {
                    action: i,
                    size: s.to_array(),
                })
            }
        };
        match a {
            Action::Pick {
                target,
                centroid,
                size,
                footprint,
            } => {
                if holding {
                    return Err(PlanError::Sequence {
                        action: i,
                        message: "pick while already holding an object".into(),
                    });
                }
                check_track(target)?;
                check_point("pick centroid", *centroid)?;
                check_size(*size)?;
                if let Some(f) = footprint {
                    check_size(Vec3::new(f.extents[0], f.extents[1], 1.0))?;
                    if !f.yaw.is_finite() {
                        return Err(PlanError::BadSize {
                            action: i,
                            size: [f.extents[0], f.extents[1], f.yaw],
                        });
                    }
                }
                holding = true;
            }
            Action::Place { destination } => {
                if !holding {
                    return Err(PlanError::Sequence {
                        action: i,
                        message: "place without a pick before it".into(),
                    });
                }
                match destination {
                    Destination::Object {
                        track,
                        centroid,
                        size,
                        ..
                    } => {
                        check_track(track)?;
                        check_point("destination centroid", *centroid)?;
                        check_size(*size)?;
                    }
                    Destination::Point { point } => check_point("destination point", *point)?,
                }
                holding = false;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(actions: Vec<Action>) -> Plan {
        Plan {
            schema: SCHEMA.into(),
            planner: "test".into(),
            instruction: "x".into(),
            actions,
            grounding: vec![],
        }
    }

    fn pick(t: u64, x: f32) -> Action {
        Action::Pick {
            target: TrackId(t),
            centroid: Vec3::new(x, 0.0, 0.05),
            size: Vec3::splat(0.08),
            footprint: None,
        }
    }

    #[test]
    fn validation_catches_every_fault() {
        let ws = Workspace::default();
        let known = [TrackId(1), TrackId(2)];
        let place = Action::Place {
            destination: Destination::Point {
                point: Vec3::new(0.4, 0.2, 0.0),
            },
        };
        assert_eq!(
            validate(&plan(vec![pick(1, 0.4), place.clone()]), &known, &ws),
            Ok(())
        );
        assert_eq!(validate(&plan(vec![]), &known, &ws), Err(PlanError::Empty));
        assert!(matches!(
            validate(&plan(vec![pick(9, 0.4)]), &known, &ws),
            Err(PlanError::UnknownTrack { track: 9, .. })
        ));
        assert!(matches!(
            validate(&plan(vec![pick(1, 2.0)]), &known, &ws),
            Err(PlanError::OutOfWorkspace { .. })
        ));
        assert!(matches!(
            validate(&plan(vec![pick(1, f32::NAN)]), &known, &ws),
            Err(PlanError::OutOfWorkspace { .. })
        ));
        assert!(matches!(
            validate(&plan(vec![place.clone()]), &known, &ws),
            Err(PlanError::Sequence { .. })
        ));
        assert!(matches!(
            validate(&plan(vec![pick(1, 0.4), pick(2, 0.4)]), &known, &ws),
            Err(PlanError::Sequence { .. })
        ));
        let mut p = plan(vec![pick(1, 0.4)]);
        p.schema = "v0".into();
        assert!(matches!(
            validate(&p, &known, &ws),
            Err(PlanError::Schema(_))
        ));
    }

    #[test]
    fn plans_round_trip_and_unknown_fields_or_actions_are_refused() {
        let p = plan(vec![
            pick(1, 0.4),
            Action::Place {
                destination: Destination::Object {
                    track: TrackId(2),
                    centroid: Vec3::new(0.5, 0.1, 0.03),
                    size: Vec3::new(0.16, 0.16, 0.055),
                    relation: PlaceRelation::In,
                },
            },
        ]);
        let j = serde_json::to_string(&p).unwrap();
        assert!(
            j.contains("\"action\":\"pick\"") && j.contains("\"relation\":\"in\""),
            "{j}"
        );
        assert_eq!(serde_json::from_str::<Plan>(&j).unwrap(), p);
        assert!(serde_json::from_str::<Action>(r#"{"action":"fly"}"#).is_err());
        assert!(
            serde_json::from_str::<Action>(
                r#"{"action":"place","destination":{"kind":"point","point":[0,0,0]},"speed":1}"#
            )
            .is_err()
        );
    }
}
