//! `moved_target`: "the X next to the L"; the target is moved away from the landmark (turned or
//! not), and sometimes a look-alike rises beside the spot it left.

use rand::RngExt;

use super::NoFit;
use super::builder::{Builder, box_gap};
use super::kinds::{Kind, OLD_SPOT_LOOKALIKE_SHARE};

/// The target's move, and the look-alike at its old spot.
pub(super) fn events(b: &mut Builder, ka: &Kind, lying_a: bool) -> Result<(), NoFit> {
    // Away from the landmark: far enough to no longer be next to it, near enough
    // to be a hand's nudge (12–25 cm), clear of the rest, turned or not.
    let (lc, lh) = (b.find("landmark").at, b.find("landmark").half);
    let (from, yaw, half0) = {
        let t = b.find("target");
        (t.at, t.yaw, t.half)
    };
    let speed = b.speed();
    let mut turn = b.turn();
    let mut to = None;
    // Three tries turned (each 2000 draws), then without the turn.
    for k in 0..4 {
        to = b.spot_where(
            ka.kind,
            yaw + turn,
            lying_a,
            0.06,
            &["target"],
            &|_, at, half| {
                let moved = (at[0] - from[0]).hypot(at[1] - from[1]);
                box_gap(at, half, lc, lh) >= 0.16 && (0.12..=0.25).contains(&moved)
            },
        );
        if to.is_some() || turn == 0.0 {
            break;
        }
        if k == 2 {
            turn = 0.0;
        }
    }
    let at = to.ok_or("no spot to move the target to")?;
    let half1 = b.half(ka.kind, yaw + turn, lying_a);
    let swept = [half0[0].max(half1[0]), half0[1].max(half1[1])];
    let half = if turn != 0.0 {
        [swept[0].max(swept[1]); 2]
    } else {
        swept
    };
    b.reserve_path(from, at, half);
    b.tag_move(turn);
    b.push_move("target", at, speed, turn);
    if b.rng.random_bool(OLD_SPOT_LOOKALIKE_SHARE) {
        // A look-alike rises right beside the spot the target left (1.5–5 cm from its
        // old footprint), off the target's path.
        let lying = b.draw_lying(ka, None);
        let lyaw = b.yaw_for(ka.kind, lying);
        // (Clear of the target's path: the reserved footprints along it.)
        let spot = b.spot_where(ka.kind, lyaw, lying, 0.02, &["target"], &|_, p, half| {
            (0.015..=0.05).contains(&box_gap(p, half, from, half0))
        });
        if let Some(p) = spot {
            b.put("lookalike", ka.kind, p, lyaw, lying);
            b.event_tags.push("lookalike=old-spot".into());
            b.events.push(
                "\n[[event]]\ntype = \"appear\"\nobject = \"lookalike\"\nfrom = \"seen\"\nat = 0.05\nduration = 0.3\n"
                    .to_string(),
            );
        }
    }
    Ok(())
}
