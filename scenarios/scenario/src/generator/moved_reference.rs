//! `moved_reference`: "the X next to the L", two X's; the landmark moves next to the other one
//! (turned or not) on a path that sweeps through nothing.

use super::NoFit;
use super::builder::{Builder, box_gap};

/// The landmark's move to the twin.
pub(super) fn events(b: &mut Builder, lm_kind: &str) -> Result<(), NoFit> {
    // The landmark goes next to the twin, away from the target, turned or not.
    let (tc, th) = (b.find("target").at, b.find("target").half);
    let (tw, twh) = (b.find("twin").at, b.find("twin").half);
    let from = b.find("landmark").at;
    let speed = b.speed();
    let mut turn = b.turn();
    let mut to = None;
    // Three tries turned (each 2000 draws), then without the turn.
    for k in 0..4 {
        // While it turns, its footprint stays within the circle about its centre.
        let lh = b.find("landmark").half;
        let sweep = if turn != 0.0 && !b.round(lm_kind) {
            let r = lh[0].hypot(lh[1]);
            [r, r]
        } else {
            lh
        };
        // Next to the twin, far from the target, on a straight path that sweeps
        // through nothing (the target and twin may be brushed only at the ends).
        to = b.spot_where(
            lm_kind,
            turn,
            false,
            0.015,
            &["landmark"],
            &|bb, at, half| {
                let g = box_gap(at, half, tw, twh);
                if !(0.015..=0.04).contains(&g) || box_gap(at, half, tc, th) < 0.16 {
                    return false;
                }
                (1..10).all(|s| {
                    let f = s as f32 / 10.0;
                    let p = [
                        from[0] + f * (at[0] - from[0]),
                        from[1] + f * (at[1] - from[1]),
                    ];
                    bb.clear(p, sweep, 0.01, &["landmark"])
                })
            },
        );
        if to.is_some() || turn == 0.0 {
            break;
        }
        if k == 2 {
            turn = 0.0;
        }
    }
    let to = to.ok_or("no spot for the landmark by the twin")?;
    {
        let lh = b.find("landmark").half;
        let r = lh[0].hypot(lh[1]);
        let turning = turn != 0.0 && !b.round(lm_kind);
        b.reserve_path(from, to, if turning { [r, r] } else { lh });
        // Nothing else comes next to it there either.
        let end = b.half(lm_kind, turn, false);
        b.reserve(to, [end[0] + 0.08, end[1] + 0.08]);
    }
    b.tag_move(turn);
    b.push_move("landmark", to, speed, turn);
    Ok(())
}
