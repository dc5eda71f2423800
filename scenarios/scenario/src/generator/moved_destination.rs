//! `moved_destination`: after the operator saw it, the destination slides 15–35 cm along the
//! table on a path that sweeps through nothing; in every other variant (where the table leaves
//! room) it comes to rest behind the target from the camera, partly hidden by it
//! (`hidden=target`), else in the open (`hidden=none`).

use rand::RngExt;

use super::NoFit;
use super::builder::Builder;

/// The destination's move, to rest behind the target when `behind`.
pub(super) fn events(b: &mut Builder, camera: glam::Vec3, behind: bool) -> Result<(), NoFit> {
    let d = b.find("dest");
    let (from, kind, yaw) = (d.at, d.kind.clone(), d.yaw);
    let (tc, th) = (b.find("target").at, b.find("target").half);
    let speed = b.speed();
    let cam = glam::Vec2::new(camera.x, camera.y);
    let half = b.half(&kind, yaw, false);
    // A straight path clear of everything but its own start (the target may be brushed only at
    // the end, where it stands in front).
    let path_clear = |bb: &Builder, at: [f32; 2]| {
        (1..10).all(|s| {
            let f = s as f32 / 10.0;
            let p = [
                from[0] + f * (at[0] - from[0]),
                from[1] + f * (at[1] - from[1]),
            ];
            bb.clear(p, half, 0.01, &["dest"])
        })
    };
    let travel_ok = |at: [f32; 2]| {
        (0.15..=0.35).contains(&glam::Vec2::from(at).distance(glam::Vec2::from(from)))
    };
    let to = if behind {
        // Behind the target on the camera's sight line through it: past it by both half
        // extents and a 1.5–5 cm gap, shifted across the line by up to 40 % of the
        // destination's half width, so that the target hides a part of it.
        let t = glam::Vec2::from(tc);
        let u = (t - cam).normalize_or_zero();
        let across = glam::Vec2::new(-u.y, u.x);
        let reach = |h: [f32; 2]| (u.x * h[0]).abs() + (u.y * h[1]).abs();
        let mut found = None;
        for _ in 0..400 {
            let gap = b.rng.random_range(0.015..0.05f32);
            let shift = b.rng.random_range(-0.4..0.4f32) * half[0].min(half[1]);
            let at = t + u * (reach(th) + reach(half) + gap) + across * shift;
            let at = [at.x, at.y];
            if Builder::inside(at)
                && travel_ok(at)
                && b.clear(at, half, 0.01, &["dest"])
                && path_clear(b, at)
            {
                found = Some(at);
                break;
            }
        }
        found
    } else {
        b.spot_where(&kind, yaw, false, 0.02, &["dest"], &|bb, at, _| {
            travel_ok(at) && path_clear(bb, at)
        })
    }
    .ok_or("no spot for the destination to slide to")?;
    b.reserve_path(from, to, half);
    b.event_tags.push("move=slide".into());
    b.event_tags
        .push(format!("hidden={}", if behind { "target" } else { "none" }));
    b.push_move("dest", to, speed, 0.0);
    Ok(())
}
