//! The planner trait: an instruction, its issue and receive times, and the ST-OVSG in; a grounded,
//! validated plan out (with what was grounded and why).

use stovsg_perception::graph::SceneGraph;
use stovsg_perception::subgraph::{SubgraphConfig, SubgraphError, task_subgraph};

use crate::grounded::{GroundError, GroundedPlanner};
use crate::lvlm::{LvlmError, LvlmPlanner};
use crate::plan::{Decision, PlanError, Workspace, validate};

/// What a planner is asked.
pub struct PlanRequest<'a> {
    /// The operator's instruction.
    pub instruction: &'a str,
    /// τ_u: when the operator issued it, on their clock (s).
    pub issued_at: f64,
    /// When it reached the robot (s).
    pub received_at: f64,
    /// The scene graph so far (subgraph and queries are built from it).
    pub graph: &'a SceneGraph,
    /// Recent RGB frames as PNG, for planners that look at images.
    pub frames_png: &'a [Vec<u8>],
}

/// Why a planner gave no plan.
#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    /// Grounding failed.
    #[error(transparent)]
    Ground(#[from] GroundError),
    /// The LVLM failed.
    #[error(transparent)]
    Lvlm(#[from] LvlmError),
    /// No subgraph at the issue time.
    #[error(transparent)]
    Subgraph(#[from] SubgraphError),
    /// The plan did not validate.
    #[error(transparent)]
    Invalid(#[from] PlanError),
    /// The subgraph document could not be written or read.
    #[error("subgraph document: {0}")]
    Document(String),
}

/// A planner.
pub trait Planner {
    /// Its name, written into plans and reports.
    fn name(&self) -> String;
    /// A validated plan for the request, or an abstention with its reason.
    fn plan(&mut self, req: &PlanRequest) -> Result<Decision, PlannerError>;
}

fn tracks(g: &SceneGraph) -> Vec<stovsg_perception::tracking::TrackId> {
    let mut t: Vec<_> = g
        .frames
        .iter()
        .flat_map(|f| f.nodes.iter().map(|n| n.track))
        .collect();
    t.sort();
    t.dedup();
    t
}

impl Planner for GroundedPlanner {
    fn name(&self) -> String {
        format!("grounded-{:?}", self.mode).to_lowercase()
    }

    fn plan(&mut self, req: &PlanRequest) -> Result<Decision, PlannerError> {
        let d = GroundedPlanner::plan(
            self,
            req.graph,
            req.instruction,
            req.issued_at,
            req.received_at,
        )?;
        if let Decision::Act(p) = &d {
            validate(p, &tracks(req.graph), &Workspace::default())?;
        }
        Ok(d)
    }
}

impl Planner for LvlmPlanner {
    fn name(&self) -> String {
        format!("lvlm:{}", self.config().model)
    }

    fn plan(&mut self, req: &PlanRequest) -> Result<Decision, PlannerError> {
        let sub = task_subgraph(
            req.graph,
            req.instruction,
            req.issued_at,
            self.text.as_ref(),
            self.image_text.as_deref(),
            &SubgraphConfig::default(),
        )?;
        Ok(LvlmPlanner::plan(
            self,
            &sub,
            req.instruction,
            req.issued_at,
            req.frames_png,
        )?)
    }
}
