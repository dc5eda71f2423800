//! When a spot on the table is taken: an object that leaves its spot (`remove`, or a `move` that
//! ends elsewhere) frees it for an object that appears there (`appear`) later, so validation
//! checks an appearing object against what rests on the table when it appears, not at t = 0.
//!
//! Event times are relative to anchors whose times depend on the link (t = 0 ≤ seen ≤ issue ≤
//! arrival, whatever the latency), so "later" must hold for every link: the leaving event's end
//! at most the appearing one's start, on the same or an earlier anchor.

use glam::Vec3;
use stovsg_sim::PlacedObject;

use crate::scenario::{Anchor, DEFAULT_SLIDE, EventKind, EventSpec};

/// The footprint box (x–y, m) of a placed object, as it is turned.
pub(crate) fn footprint(o: &PlacedObject) -> (Vec3, Vec3) {
    let m = glam::Mat3::from_quat(o.pose.rotation);
    let h = o.kind.shape.half_extents();
    let half = Vec3::new(m.row(0).abs().dot(h), m.row(1).abs().dot(h), 0.0);
    (o.pose.translation - half, o.pose.translation + half)
}

/// Whether two footprint boxes overlap by more than `slack` (m) each way.
pub(crate) fn overlap(a: (Vec3, Vec3), b: (Vec3, Vec3), slack: f32) -> bool {
    a.0.x + slack < b.1.x && b.0.x + slack < a.1.x && a.0.y + slack < b.1.y && b.0.y + slack < a.1.y
}

/// The order of anchors in time, for every link.
fn rank(a: Anchor) -> u8 {
    match a {
        Anchor::Start => 0,
        Anchor::Seen => 1,
        Anchor::Issue => 2,
        Anchor::Arrival => 3,
    }
}

/// The first event of `object` of a kind in `kinds`, by anchor and time.
fn first<'a>(events: &'a [EventSpec], object: &str, kinds: &[EventKind]) -> Option<&'a EventSpec> {
    events
        .iter()
        .filter(|e| e.object.get_ref() == object && kinds.contains(&e.kind))
        .min_by(|a, b| {
            (rank(a.from), *a.at.get_ref())
                .partial_cmp(&(rank(b.from), *b.at.get_ref()))
                .unwrap_or(std::cmp::Ordering::Equal)
        })
}

/// When `leaver`'s first `remove` or `move` ends (anchor, s after it), and, for a move, whether
/// it ends clear of `spot` (a move to a resting waypoint over the spot does not free it).
fn leaves(
    events: &[EventSpec],
    leaver: &PlacedObject,
    spot: (Vec3, Vec3),
) -> Option<(Anchor, f64)> {
    let e = first(events, &leaver.name, &[EventKind::Remove, EventKind::Move])?;
    let start = *e.at.get_ref();
    match e.kind {
        EventKind::Remove => Some((e.from, start + e.duration_or(DEFAULT_SLIDE))),
        _ => {
            let path = e.path.as_ref()?.get_ref();
            let last = path.last()?;
            // Its footprint where it ends (the same turn: a conservative box when it turned).
            let (lo, hi) = footprint(leaver);
            let end = Vec3::new(*last.first()?, *last.get(1)?, 0.0);
            let shift = end - Vec3::new(leaver.pose.translation.x, leaver.pose.translation.y, 0.0);
            let turned = e.turn.as_ref().is_some_and(|t| *t.get_ref() != 0.0);
            let r = if turned {
                (hi - lo).truncate().length() / 2.0
            } else {
                0.0
            };
            let grow = Vec3::new(r, r, 0.0);
            let centre = (lo + hi) / 2.0 + shift;
            let half = if turned { grow } else { (hi - lo) / 2.0 };
            // Lifted off the table (an [x, y, z] waypoint above it) frees the spot too.
            let lifted = last
                .get(2)
                .is_some_and(|z| *z > leaver.pose.translation.z + 0.05);
            if !lifted && overlap((centre - half, centre + half), spot, 0.002) {
                return None;
            }
            let mut length = 0.0f64;
            let mut at = leaver.pose.translation;
            for p in path {
                let q = Vec3::new(
                    *p.first().unwrap_or(&at.x),
                    *p.get(1).unwrap_or(&at.y),
                    *p.get(2).unwrap_or(&at.z),
                );
                length += at.distance(q) as f64;
                at = q;
            }
            let d = match &e.speed {
                Some(v) if *v.get_ref() > 0.0 => length / v.get_ref(),
                _ => e.duration_or(1.0),
            };
            Some((e.from, start + d))
        }
    }
}

/// Whether `appearer` (with an `appear` event) rises into its spot only after `leaver` has left
/// it, for every link.
pub(crate) fn frees_for(
    events: &[EventSpec],
    leaver: &PlacedObject,
    appearer: &PlacedObject,
) -> bool {
    let Some(appear) = first(events, &appearer.name, &[EventKind::Appear]) else {
        return false;
    };
    let Some((anchor, end)) = leaves(events, leaver, footprint(appearer)) else {
        return false;
    };
    // (A microsecond of slack: the path length is summed in single precision.)
    rank(anchor) <= rank(appear.from) && end <= *appear.at.get_ref() + 1e-6
}
