//! Judging an episode stage by stage: the grounding at execution start, the scene before and
//! after (collateral damage), the placement, the one outcome, and the plan's summary and
//! similarity to the operator's intent. Everything here reads the simulator's truth.

use glam::Vec3;
use stovsg_perception::graph::SceneGraph;
use stovsg_planner::{Action, PlaceRelation, Plan};
use stovsg_robot::SkillError;

pub(crate) use stovsg_robot_sim::judge::centre;
use stovsg_robot_sim::judge::{self, Disturbance, PlaceGoal};
use stovsg_sim::{InstanceId, SimWorld};

use crate::record::{Collateral, EpisodeMetrics, ExecStop, Outcome, Planned, decide};
use crate::{EpisodeError, EpisodeSpec};
use stovsg_scenario::Scenario;

/// The outcome and its detail (none for a success without one), by [`decide`].
pub(crate) fn verdict(
    m: &EpisodeMetrics,
    planned: Planned,
    tol: &stovsg_scenario::Tolerances,
) -> (Outcome, Option<String>) {
    let (o, detail) = decide(m, planned, tol.grounding, tol.size);
    (o, (!detail.is_empty()).then_some(detail))
}

/// The grounding stage at execution start: the true instance behind the planned pick track (its
/// latest observation in the graph the plan was made on) and the planned centroid and size
/// against the intended object's true box.
pub(crate) fn judge_grounding(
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

/// What the scene was at execution start, to measure what execution changed: the movable
/// bodies other than the target (the shared judge of `stovsg_robot_sim::judge`).
pub(crate) struct SceneBefore(Disturbance);

impl SceneBefore {
    /// The scene's movable bodies other than `target` (among `objects`), now.
    pub(crate) fn take(
        world: &SimWorld,
        objects: &[(InstanceId, Vec3)],
        target: InstanceId,
    ) -> Self {
        Self(Disturbance::take(
            world,
            objects.iter().map(|(id, _)| *id),
            target,
        ))
    }

    /// Whether `id` was lost already at execution start.
    pub(crate) fn lost_before(&self, id: InstanceId) -> bool {
        self.0.lost_before(id)
    }

    /// Every movable body that moved more than `tolerance` (m) since, or was lost since.
    pub(crate) fn collateral(&self, world: &SimWorld, tolerance: f64) -> Vec<Collateral> {
        self.0
            .moved(world, tolerance)
            .into_iter()
            .map(|m| Collateral {
                name: m.name,
                displacement_m: (m.displacement * 1000.0).round() / 1000.0,
                lost: m.lost,
            })
            .collect()
    }
}

/// The operator's intended plan as sentences ("pick up the <target>", "place it <relation> the
/// <destination>"), classes from the world's labels.
pub(crate) fn intended_sentences(s: &Scenario, world: &SimWorld) -> Vec<String> {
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
pub(crate) fn intended_plan_similarity(
    s: &Scenario,
    world: &SimWorld,
    graph: &SceneGraph,
    plan: &Plan,
    spec: &EpisodeSpec,
) -> Result<f64, EpisodeError> {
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
    .map_err(EpisodeError::from)
}

#[derive(serde::Serialize)]
pub(crate) struct PlanSummary<'a> {
    planner: &'a str,
    actions: &'a [Action],
    grounding: Vec<String>,
}

pub(crate) fn plan_summary(p: &Plan) -> PlanSummary<'_> {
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

pub(crate) fn skill_stop(e: &SkillError) -> ExecStop {
    match e {
        SkillError::GraspMissed { .. } => ExecStop::GraspMissed(e.to_string()),
        SkillError::ObjectDropped { .. } => ExecStop::Dropped(e.to_string()),
        // Whether the arm moved before is known to the loop, which fills it in.
        SkillError::WouldCollide { .. } | SkillError::OutOfReach { .. } => ExecStop::CannotReach {
            detail: e.to_string(),
            moved: true,
        },
        _ => ExecStop::Skill(e.to_string()),
    }
}

/// The placement stage: whether the intended object ended at the destination in the stated
/// relation (none without a destination).
pub(crate) fn judge_placement(
    world: &SimWorld,
    target: InstanceId,
    destination: Option<InstanceId>,
    relation: PlaceRelation,
    slack: f64,
) -> crate::record::PlacementStage {
    use crate::record::PlacementStage;
    let Some(body) = destination else {
        return PlacementStage::default();
    };
    let goal = match relation {
        PlaceRelation::In | PlaceRelation::On => PlaceGoal::OnOrIn { body, slack },
        PlaceRelation::NextTo => PlaceGoal::NextTo { body, slack },
    };
    match judge::placement(world, target, goal, relation.phrase()) {
        Some(p) => PlacementStage {
            error_m: Some(p.error),
            ok: Some(p.ok),
            detail: p.detail,
        },
        None => PlacementStage {
            ok: Some(false),
            detail: Some("the target or the destination is not in the world".into()),
            ..Default::default()
        },
    }
}
