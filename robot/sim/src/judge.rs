//! Judging what a manipulation did to the simulated world, from its truth: where the object
//! ended against its destination, and which other bodies it moved or knocked off the table. The
//! pick-and-place benchmark and the episode's judge both read their verdicts from here, so the
//! two measure a placement and a disturbance the same way.

use glam::Vec3;
use stovsg_sim::{BodyKind, InstanceId, SimWorld};

/// A body's world-axis box: its centre, lower and upper corners (m).
pub fn centre(world: &SimWorld, id: InstanceId) -> Option<(Vec3, Vec3, Vec3)> {
    let st = world.state(id).ok()?;
    Some(((st.aabb_min + st.aabb_max) / 2.0, st.aabb_min, st.aabb_max))
}

/// The centre of a body's box bottom (where it rests).
pub fn bottom_centre(world: &SimWorld, id: InstanceId) -> Option<Vec3> {
    let (c, lo, _) = centre(world, id)?;
    Some(Vec3::new(c.x, c.y, lo.z))
}

/// The bodies physics (and so the arm) can move, as they were before an action, and the bodies
/// already lost then.
#[derive(Clone, Debug)]
pub struct Disturbance {
    /// Box centres of the dynamic, unscripted bodies.
    movable: Vec<(InstanceId, Vec3)>,
    /// Bodies lost before.
    lost: Vec<InstanceId>,
}

/// A body the action moved.
#[derive(Clone, Debug, PartialEq)]
pub struct Moved {
    /// The body.
    pub id: InstanceId,
    /// Its name in the world.
    pub name: String,
    /// How far its box centre moved (m).
    pub displacement: f64,
    /// Whether it fell off the table during the action.
    pub lost: bool,
}

impl Disturbance {
    /// The dynamic bodies without a script among `bodies`, other than `except`, now.
    pub fn take(
        world: &SimWorld,
        bodies: impl IntoIterator<Item = InstanceId>,
        except: InstanceId,
    ) -> Self {
        let movable = bodies
            .into_iter()
            .filter(|id| *id != except)
            .filter(|id| {
                world
                    .instance(*id)
                    .is_some_and(|i| i.body_kind == BodyKind::Dynamic && i.motion.is_none())
            })
            .filter_map(|id| centre(world, id).map(|c| (id, c.0)))
            .collect();
        Self {
            movable,
            lost: world.lost().to_vec(),
        }
    }

    /// Whether `id` was lost already when this was taken.
    pub fn lost_before(&self, id: InstanceId) -> bool {
        self.lost.contains(&id)
    }

    /// Every body that moved more than `tolerance` (m) since, or was lost since.
    pub fn moved(&self, world: &SimWorld, tolerance: f64) -> Vec<Moved> {
        self.movable
            .iter()
            .filter_map(|(id, c0)| {
                let (c1, _, _) = centre(world, *id)?;
                let displacement = c1.distance(*c0) as f64;
                let lost = world.lost().contains(id) && !self.lost.contains(id);
                (lost || displacement > tolerance).then(|| Moved {
                    id: *id,
                    name: world
                        .instance(*id)
                        .map(|i| i.name.clone())
                        .unwrap_or_default(),
                    displacement,
                    lost,
                })
            })
            .collect()
    }

    /// The largest displacement of any of the bodies since (m; 0 when there are none).
    pub fn largest(&self, world: &SimWorld) -> f64 {
        self.moved(world, f64::NEG_INFINITY)
            .iter()
            .map(|m| m.displacement)
            .fold(0.0, f64::max)
    }
}

/// Where an object should end: on the table at a point, or in relation to another body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlaceGoal {
    /// Its box bottom's centre within `tolerance` (m) of `point` in the plane.
    Point {
        /// The point (m; its height is not judged).
        point: Vec3,
        /// How far off it may end (m).
        tolerance: f64,
    },
    /// In or on the body: its centre over the body's box (grown by `slack`, m), touching it,
    /// its bottom between the body's bottom and top.
    OnOrIn {
        /// The destination body.
        body: InstanceId,
        /// Slack of the box, each side (m).
        slack: f64,
    },
    /// Next to the body: not over its box (grown by `slack`) and within 10 cm of it.
    NextTo {
        /// The destination body.
        body: InstanceId,
        /// Slack of the box, each side (m).
        slack: f64,
    },
}

/// Where an object ended against its goal.
#[derive(Clone, Debug, PartialEq)]
pub struct Placement {
    /// Whether it is where it should be.
    pub ok: bool,
    /// Distance in the plane from the goal's centre (m).
    pub error: f64,
    /// Why not, when not: where it is and where it should be.
    pub detail: Option<String>,
}

/// Where `object` ended against `goal`; `None` when it or the destination body is not in the
/// world. `phrase` names the relation in the detail ("in", "on", "next to").
pub fn placement(
    world: &SimWorld,
    object: InstanceId,
    goal: PlaceGoal,
    phrase: &str,
) -> Option<Placement> {
    let (c, lo, hi) = centre(world, object)?;
    let (body, slack) = match goal {
        PlaceGoal::Point { point, tolerance } => {
            let error = Vec3::new(c.x, c.y, lo.z).distance(Vec3::new(point.x, point.y, 0.0)) as f64;
            let ok = error <= tolerance;
            return Some(Placement {
                ok,
                error,
                detail: (!ok).then(|| format!("misplaced: {error:.3} m from the destination")),
            });
        }
        PlaceGoal::OnOrIn { body, slack } | PlaceGoal::NextTo { body, slack } => (body, slack),
    };
    let (dc, dlo, dhi) = centre(world, body)?;
    let error = Vec3::new(c.x - dc.x, c.y - dc.y, 0.0).length() as f64;
    let slack = slack as f32;
    let over = |p: Vec3| {
        p.x >= dlo.x - slack && p.x <= dhi.x + slack && p.y >= dlo.y - slack && p.y <= dhi.y + slack
    };
    let touching = world.contacts(object).contains(&body);
    let ok = match goal {
        PlaceGoal::OnOrIn { .. } => {
            over(c) && touching && lo.z >= dlo.z - 0.01 && lo.z <= dhi.z + 0.01
        }
        _ => {
            let gap_x = (lo.x - dhi.x).max(dlo.x - hi.x).max(0.0);
            let gap_y = (lo.y - dhi.y).max(dlo.y - hi.y).max(0.0);
            !over(c) && gap_x.hypot(gap_y) < 0.10
        }
    };
    Some(Placement {
        ok,
        error,
        detail: (!ok).then(|| {
            format!(
                "the target's centre ({:.3}, {:.3}, {:.3}) is not {phrase} the destination \
                 ({:.3}..{:.3}, {:.3}..{:.3}, top {:.3}); touching it: {touching}",
                c.x, c.y, c.z, dlo.x, dhi.x, dlo.y, dhi.y, dhi.z
            )
        }),
    })
}
