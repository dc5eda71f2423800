//! `distractor`: a look-alike of the target comes into view while the target gets hidden; half
//! the time within the tracker's association range of the target's spot, half the time beyond.

use rand::RngExt;

use super::NoFit;
use super::builder::Builder;
use super::kinds::{Kind, NEAR_LOOKALIKE_SHARE};
use super::occluders::board_or_forearm;

/// The occluder, and the look-alike of `t` appearing in view past it.
pub(super) fn events(
    b: &mut Builder,
    camera: glam::Vec3,
    t: &Kind,
    extra_objects: &mut String,
) -> Result<(), NoFit> {
    let shadow = board_or_forearm(b, camera, extra_objects);
    // The look-alike, in view past the occluder: half the time far from
    // the target (beyond the tracker's d_max, 0.3 m), half the time within
    // association range of its spot (0.12–0.28 m), where a tracker may take it for
    // the target.
    let target_at = b.find("target").at;
    let lying = b.draw_lying(t, None);
    let yaw = b.yaw_for(t.kind, lying);
    let near = b.rng.random_bool(NEAR_LOOKALIKE_SHARE);
    b.event_tags
        .push(format!("lookalike={}", if near { "near" } else { "far" }));
    let range = if near { 0.12..0.28 } else { 0.33..10.0 };
    let h = b.shape_half(t.kind);
    let z = if lying { h.x } else { h.z };
    let at = b
        .spot_where(t.kind, yaw, lying, 0.06, &[], &|_, at, _| {
            range.contains(&(at[0] - target_at[0]).hypot(at[1] - target_at[1]))
                && [z, 2.0 * z]
                    .iter()
                    .all(|&pz| !shadow.hides(camera, glam::Vec3::new(at[0], at[1], pz), 0.01))
        })
        .ok_or("no spot for the look-alike")?;
    b.put("lookalike", t.kind, at, yaw, lying);
    b.events.push(
        "\n[[event]]\ntype = \"appear\"\nobject = \"lookalike\"\nfrom = \"seen\"\nat = 0.05\nduration = 0.3\n"
            .to_string(),
    );
    Ok(())
}
