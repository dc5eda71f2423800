//! `moved_target`: "the X next to the L"; the target is moved away from the landmark (turned or
//! not), and sometimes a look-alike rises beside the spot it left; or, in every fourth variant,
//! a can lying next to the landmark is turned a quarter turn where it lies; or, in every fourth
//! (offset from those), a block is knocked away from the landmark by a push.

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

/// The half side (m) of the square a lying `kind` sweeps turning about its centre.
fn swept(b: &Builder, kind: &str) -> f32 {
    let h = b.shape_half(kind);
    h.z.hypot(h.y)
}

/// Places the lying target next to the landmark far enough for it to turn where it lies: the
/// square it sweeps turning 1–4 cm from the landmark.
pub(super) fn place_for_turn(b: &mut Builder, ka: &Kind) -> Result<(), NoFit> {
    let (lc, lh) = (b.find("landmark").at, b.find("landmark").half);
    let r = swept(b, ka.kind);
    let yaw = b.yaw_for(ka.kind, true);
    let at = b
        .spot_where(ka.kind, yaw, true, 0.05, &["landmark"], &|_, at, _| {
            (0.01..=0.04).contains(&box_gap(at, [r, r], lc, lh))
        })
        .ok_or("no spot to turn the target in next to the landmark")?;
    b.put("target", ka.kind, at, yaw, true);
    Ok(())
}

/// The lying target turned a quarter turn (± 0.25 rad) where it lies, 1–3 cm of travel, in
/// 0.6–1.2 s, still next to the landmark; the square it sweeps kept free.
pub(super) fn turn_in_place(b: &mut Builder, ka: &Kind) -> Result<(), NoFit> {
    let (lc, lh) = (b.find("landmark").at, b.find("landmark").half);
    let (from, yaw) = {
        let t = b.find("target");
        (t.at, t.yaw)
    };
    let r = swept(b, ka.kind);
    let side = if b.rng.random_bool(0.5) { 1.0 } else { -1.0 };
    let turn = side * (std::f32::consts::FRAC_PI_2 + b.rng.random_range(-0.25..0.25f32));
    let duration = b.rng.random_range(0.6..1.2f64);
    let to = b
        .spot_where(
            ka.kind,
            yaw + turn,
            true,
            0.03,
            &["target", "landmark"],
            &|_, at, half| {
                let moved = (at[0] - from[0]).hypot(at[1] - from[1]);
                (0.01..=0.03).contains(&moved)
                    && box_gap(at, [r, r], lc, lh) >= 0.01
                    && box_gap(at, half, lc, lh) <= 0.08
            },
        )
        .ok_or("no spot to turn the target in")?;
    b.reserve(
        [(from[0] + to[0]) / 2.0, (from[1] + to[1]) / 2.0],
        [r + 0.015; 2],
    );
    b.event_tags.push("turn=in-place".into());
    b.events.push(format!(
        "\n[[event]]\ntype = \"move\"\nobject = \"target\"\nfrom = \"seen\"\nat = 0.05\npath = [[{:.3}, {:.3}]]\nduration = {duration:.3}\nturn = {turn:.3}\n",
        to[0], to[1]
    ));
    Ok(())
}

/// The sliding friction a push's distance is drawn with (the library's 0.8 for blocks and the
/// table's 0.8, averaged as Rapier combines them).
const PUSH_FRICTION: f32 = 0.8;

/// The target knocked away from the landmark by a push (a velocity change at its centre, within
/// 0.5 rad of straight away from the landmark) that slides it 10–20 cm under [`PUSH_FRICTION`]
/// (`v² = 2 μ g d`): 1.2–1.8 m/s. Its path is kept free to half again as far, on the table.
pub(super) fn push(b: &mut Builder) -> Result<(), NoFit> {
    let lc = b.find("landmark").at;
    let (from, half) = {
        let t = b.find("target");
        (t.at, t.half)
    };
    let away = glam::Vec2::new(from[0] - lc[0], from[1] - lc[1]).normalize_or_zero();
    if away == glam::Vec2::ZERO {
        return Err("the target stands on the landmark".into());
    }
    for _ in 0..200 {
        let dir = glam::Vec2::from_angle(b.rng.random_range(-0.5..0.5f32)).rotate(away);
        let d = b.rng.random_range(0.10..0.20f32);
        let reach = 1.5 * d;
        let to = [from[0] + dir.x * reach, from[1] + dir.y * reach];
        let clear = (1..=10).all(|s| {
            let f = s as f32 / 10.0;
            let p = [
                from[0] + f * (to[0] - from[0]),
                from[1] + f * (to[1] - from[1]),
            ];
            Builder::inside(p) && b.clear(p, half, 0.02, &["target", "landmark"])
        });
        if !clear {
            continue;
        }
        let v = dir * (2.0 * PUSH_FRICTION * 9.81 * d).sqrt();
        b.reserve_path(from, to, half);
        b.event_tags.push("move=push".into());
        b.events.push(format!(
            "\n[[event]]\ntype = \"push\"\nobject = \"target\"\nfrom = \"seen\"\nat = 0.05\nvelocity = [{:.3}, {:.3}, 0.0]\n",
            v.x, v.y
        ));
        return Ok(());
    }
    Err("no clear path to push the target along".into())
}
