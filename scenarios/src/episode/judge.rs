//! Judging an episode stage by stage: the grounding at execution start, the scene before and
//! after (collateral damage), the placement, the one outcome, and the plan's summary and
//! similarity to the operator's intent. Everything here reads the simulator's truth.

use glam::Vec3;
use stovsg_perception::graph::SceneGraph;
use stovsg_planner::{Action, PlaceRelation, Plan};
use stovsg_robot::SkillError;
use stovsg_sim::{InstanceId, SimWorld};

use super::EpisodeSpec;
use crate::metrics::{Collateral, EpisodeMetrics, ExecStop, Outcome, Planned, decide};
use crate::scenario::Scenario;

pub(super) fn centre(world: &SimWorld, id: InstanceId) -> Option<(Vec3, Vec3, Vec3)> {
    let st = world.state(id).ok()?;
    Some(((st.aabb_min + st.aabb_max) / 2.0, st.aabb_min, st.aabb_max))
}

/// The outcome and its detail (none for a success without one), by [`decide`].
pub(super) fn verdict(
    m: &EpisodeMetrics,
    planned: Planned,
    tol: &crate::scenario::Tolerances,
) -> (Outcome, Option<String>) {
    let (o, detail) = decide(m, planned, tol.grounding, tol.size);
    (o, (!detail.is_empty()).then_some(detail))
}

/// The grounding stage at execution start: the true instance behind the planned pick track (its
/// latest observation in the graph the plan was made on) and the planned centroid and size
/// against the intended object's true box.
pub(super) fn judge_grounding(
    m: &mut EpisodeMetrics,
    plan: &Plan,
    graph: &SceneGraph,
    world: &SimWorld,
    target: InstanceId,
) {
    let Some(Action::Pick {
        target: track,
        centroid,
        size,
        ..
    }) = plan.actions.first()
    else {
        return;
    };
    let owner = graph
        .frames
        .iter()
        .rev()
        .find_map(|g| g.nodes.iter().find(|n| n.track == *track))
        .and_then(|n| n.gt_id);
    m.grounding.track = Some(track.0);
    m.grounding.instance = owner.and_then(|id| world.instance(id).map(|i| i.name.clone()));
    m.grounding.correct = owner.map(|id| id == target);
    if let Some((c, lo, hi)) = centre(world, target) {
        m.grounding.error_m = Some(centroid.distance(c) as f64);
        m.true_box = Some([c.to_array(), (hi - lo).to_array()]);
        m.grounding.size_error_m = Some((*size - (hi - lo)).abs().max_element() as f64);
    }
}

/// What the scene was at execution start, to measure what execution changed.
pub(super) struct SceneBefore {
    /// Centres of the bodies physics (and so the arm) can move: dynamic, without a script.
    movable: Vec<(InstanceId, Vec3)>,
    /// Bodies already lost.
    pub(super) lost: Vec<InstanceId>,
}

impl SceneBefore {
    /// The scene's movable bodies other than `target` (among `objects`), now.
    pub(super) fn take(
        world: &SimWorld,
        objects: &[(InstanceId, Vec3)],
        target: InstanceId,
    ) -> Self {
        let movable = objects
            .iter()
            .filter(|(id, _)| *id != target)
            .filter(|(id, _)| {
                world.instance(*id).is_some_and(|i| {
                    i.body_kind == stovsg_sim::BodyKind::Dynamic && i.motion.is_none()
                })
            })
            .filter_map(|(id, _)| centre(world, *id).map(|c| (*id, c.0)))
            .collect();
        Self {
            movable,
            lost: world.lost().to_vec(),
        }
    }

    /// Every movable body that moved more than `tolerance` (m) since, or was lost since.
    pub(super) fn collateral(&self, world: &SimWorld, tolerance: f64) -> Vec<Collateral> {
        self.movable
            .iter()
            .filter_map(|(id, c0)| {
                let (c1, _, _) = centre(world, *id)?;
                let displacement = c1.distance(*c0) as f64;
                let lost = world.lost().contains(id) && !self.lost.contains(id);
                (lost || displacement > tolerance).then(|| Collateral {
                    name: world
                        .instance(*id)
                        .map(|i| i.name.clone())
                        .unwrap_or_default(),
                    displacement_m: (displacement * 1000.0).round() / 1000.0,
                    lost,
                })
            })
            .collect()
    }
}

/// The operator's intended plan as sentences ("pick up the <target>", "place it <relation> the
/// <destination>"), classes from the world's labels.
pub(super) fn intended_sentences(s: &Scenario, world: &SimWorld) -> Vec<String> {
    use stovsg_planner::similarity::sentence;
    let label = |name: &str| {
        world
            .find(name)
            .map(|i| i.label.clone())
            .unwrap_or_else(|| name.to_string())
    };
    let op = &s.file.operator;
    let mut intended = vec![format!("pick up the {}", label(op.target.get_ref()))];
    if let Some(d) = &op.destination {
        let place = Action::Place {
            destination: stovsg_planner::Destination::Object {
                track: stovsg_perception::tracking::TrackId(0),
                centroid: Vec3::ZERO,
                size: Vec3::ZERO,
                relation: op.relation,
            },
        };
        intended.push(sentence(&place, &|_| label(d.get_ref())));
    }
    intended
}

/// The plan-similarity metric of `plan` against the operator's intended plan, object classes
/// taken from the world's labels (intended) and the graph's track labels (planned).
pub(super) fn intended_plan_similarity(
    s: &Scenario,
    world: &SimWorld,
    graph: &SceneGraph,
    plan: &Plan,
    spec: &EpisodeSpec,
) -> Result<f64, String> {
    use stovsg_planner::similarity::{plan_similarity, sentences};
    let planned = sentences(plan, &|t| {
        graph
            .track_label(stovsg_perception::tracking::TrackId(t))
            .unwrap_or_else(|| "object".into())
    });
    plan_similarity(
        &planned,
        &intended_sentences(s, world),
        spec.encoders.text.as_ref(),
    )
    .map_err(|e| e.to_string())
}

#[derive(serde::Serialize)]
pub(super) struct PlanSummary<'a> {
    planner: &'a str,
    actions: &'a [Action],
    grounding: Vec<String>,
}

pub(super) fn plan_summary(p: &Plan) -> PlanSummary<'_> {
    PlanSummary {
        planner: &p.planner,
        actions: &p.actions,
        grounding: p
            .grounding
            .iter()
            .map(|g| format!("`{}` → track {} ({})", g.phrase, g.track.0, g.why))
            .collect(),
    }
}

pub(super) fn skill_stop(e: &SkillError) -> ExecStop {
    match e {
        SkillError::GraspMissed { .. } => ExecStop::GraspMissed(e.to_string()),
        SkillError::ObjectDropped { .. } => ExecStop::Dropped(e.to_string()),
        // Whether the arm moved before is known to the loop, which fills it in.
        SkillError::WouldCollide { .. } => ExecStop::CannotReach {
            detail: e.to_string(),
            moved: true,
        },
        _ => ExecStop::Skill(e.to_string()),
    }
}

/// The placement stage: whether the intended object ended at the destination in the stated
/// relation (none without a destination).
pub(super) fn judge_placement(
    world: &SimWorld,
    target: InstanceId,
    destination: Option<InstanceId>,
    relation: PlaceRelation,
    slack: f64,
) -> crate::metrics::PlacementStage {
    use crate::metrics::PlacementStage;
    let Some(dest) = destination else {
        return PlacementStage::default();
    };
    let (Some((c, lo, hi)), Some((dc, dlo, dhi))) = (centre(world, target), centre(world, dest))
    else {
        return PlacementStage {
            ok: Some(false),
            detail: Some("the target or the destination is not in the world".into()),
            ..Default::default()
        };
    };
    let error_m = Some(Vec3::new(c.x - dc.x, c.y - dc.y, 0.0).length() as f64);
    let slack = slack as f32;
    let over = |p: Vec3| {
        p.x >= dlo.x - slack && p.x <= dhi.x + slack && p.y >= dlo.y - slack && p.y <= dhi.y + slack
    };
    let touching = world.contacts(target).contains(&dest);
    let ok = match relation {
        PlaceRelation::In | PlaceRelation::On => {
            over(c) && touching && lo.z >= dlo.z - 0.01 && lo.z <= dhi.z + 0.01
        }
        PlaceRelation::NextTo => {
            let gap_x = (lo.x - dhi.x).max(dlo.x - hi.x).max(0.0);
            let gap_y = (lo.y - dhi.y).max(dlo.y - hi.y).max(0.0);
            !over(c) && gap_x.hypot(gap_y) < 0.10
        }
    };
    PlacementStage {
        error_m,
        ok: Some(ok),
        detail: (!ok).then(|| {
            format!(
                "the target's centre ({:.3}, {:.3}, {:.3}) is not {} the destination \
                 ({:.3}..{:.3}, {:.3}..{:.3}, top {:.3}); touching it: {touching}",
                c.x,
                c.y,
                c.z,
                relation.phrase(),
                dlo.x,
                dhi.x,
                dlo.y,
                dhi.y,
                dhi.z
            )
        }),
    }
}
