//! `compound`: three changes in one flight, for long links: after the operator saw it, the
//! target slides 12–25 cm (fast), a board or a forearm then hides it where it came to rest, and a
//! look-alike rises 1.5–5 cm from the spot it left, where the operator saw the target.

use rand::RngExt;

use super::NoFit;
use super::builder::{Builder, box_gap};
use super::kinds::Kind;
use super::occluders::board_or_forearm;

/// The slide, then the occluder and the look-alike once the target is at rest.
pub(super) fn events(
    b: &mut Builder,
    camera: glam::Vec3,
    t: &Kind,
    extra_objects: &mut String,
) -> Result<(), NoFit> {
    let (from, yaw, lying, half0) = {
        let p = b.find("target");
        (p.at, p.yaw, p.lying, p.half)
    };
    let to = b
        .spot_where(t.kind, yaw, lying, 0.06, &["target"], &|_, at, _| {
            (0.12..=0.25).contains(&(at[0] - from[0]).hypot(at[1] - from[1]))
        })
        .ok_or("no spot to slide the target to")?;
    b.reserve(from, half0);
    b.reserve_path(from, to, half0);
    // Fast, so that all three changes fit the flight.
    let speed = b.rng.random_range(0.25..0.6f64);
    b.event_tags.push("speed=fast".into());
    b.event_tags.push("move=slide".into());
    b.push_move("target", to, speed, 0.0);
    let rest = 0.05 + f64::from((to[0] - from[0]).hypot(to[1] - from[1])) / speed + 0.1;
    // The occluder hides the target where it rests: its shadow is computed from the placed spot.
    b.move_to("target", to);
    let shadow = board_or_forearm(b, camera, extra_objects);
    let occlude = b.events.last_mut().expect("the occluder's event");
    *occlude = occlude.replace("at = 0.05\n", &format!("at = {rest:.3}\n"));
    // The look-alike beside the spot the target left, in view past the occluder.
    let lying_l = b.draw_lying(t, None);
    let lyaw = b.yaw_for(t.kind, lying_l);
    let h = b.shape_half(t.kind);
    let z = if lying_l { h.x } else { h.z };
    let at = b
        .spot_where(t.kind, lyaw, lying_l, 0.015, &[], &|_, p, half| {
            (0.015..=0.05).contains(&box_gap(p, half, from, half0))
                && [z, 2.0 * z]
                    .iter()
                    .all(|&pz| !shadow.hides(camera, glam::Vec3::new(p[0], p[1], pz), 0.01))
        })
        .ok_or("no spot for the look-alike beside the old spot")?;
    b.put("lookalike", t.kind, at, lyaw, lying_l);
    b.event_tags.push("lookalike=old-spot".into());
    b.event_tags.push("compound".into());
    b.events.push(format!(
        "\n[[event]]\ntype = \"appear\"\nobject = \"lookalike\"\nfrom = \"seen\"\nat = {rest:.3}\nduration = 0.3\n"
    ));
    Ok(())
}
