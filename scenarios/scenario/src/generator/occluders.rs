//! The occluders of the occlusion and distractor families: a box slid along the table, a board
//! through the air, a forearm across the line of sight; and where each ends up ([`Shadow`]).

use rand::RngExt;

use super::NoFit;
use super::builder::{Builder, Shadow};

/// A box standing on the table (a cracker box or a sugar box), slid along it in front of the
/// target (between it and the camera, its face 5–10 cm from the target, broadside on), from 20 cm
/// to one side, on a path clear of everything (8 tries for each kind, in a random order): the
/// target is hidden from the bottom up, wholly or in part. `false` when the layout leaves no room
/// for either (the caller then uses a board).
pub(super) fn standing_occluder(
    b: &mut Builder,
    camera: glam::Vec3,
    objects: &mut String,
) -> Result<bool, NoFit> {
    // The kinds in a random order, each tried until one fits.
    let mut kinds = ["cracker_box", "sugar_box"];
    let first = b.rng.random_range(0..kinds.len());
    kinds.rotate_left(first);
    let t = b.find("target").at;
    let to_camera = glam::Vec2::new(camera.x - t[0], camera.y - t[1]).normalize_or_zero();
    let yaw = to_camera.y.atan2(to_camera.x);
    let on_table = |p: glam::Vec2| (-0.1..1.0).contains(&p.x) && (-0.55..0.55).contains(&p.y);
    let mut found = None;
    let mut kind = kinds[0];
    let mut half = b.half(kind, yaw, false);
    for attempt in 0..16 {
        if attempt % 8 == 0 {
            kind = kinds[attempt / 8];
            half = b.half(kind, yaw, false);
        }
        // 5–10 cm between the occluder's face and the target's side.
        let near = b.shape_half(kind).x + b.find("target").half[0].max(b.find("target").half[1]);
        let d = b.rng.random_range(near + 0.05..near + 0.10);
        let side = if b.rng.random_bool(0.5) { 1.0 } else { -1.0 };
        let end = glam::Vec2::new(t[0], t[1]) + to_camera * d;
        let start = end + glam::Vec2::new(-to_camera.y, to_camera.x) * (0.2 * side);
        let path_clear = (0..=10).all(|s| {
            let p = start + (end - start) * (s as f32 / 10.0);
            on_table(p) && b.clear([p.x, p.y], half, 0.02, &[])
        });
        if path_clear {
            found = Some((start, end));
            break;
        }
    }
    let Some((start, end)) = found else {
        return Ok(false);
    };
    for s in 0..=10 {
        let p = start + (end - start) * (s as f32 / 10.0);
        b.reserve([p.x, p.y], half);
    }
    let speed = b.speed();
    b.event_tags.push("occluder=box".into());
    objects.push_str(&format!(
        "\n[[object]]\nname = \"occluder\"\nkind = \"{kind}\"\nposition = [{:.3}, {:.3}]\nrpy = [0.0, 0.0, {yaw:.3}]\nbody = \"kinematic\"\n",
        start.x, start.y
    ));
    b.push_move("occluder", [end.x, end.y], speed, 0.0);
    Ok(true)
}

/// A board sliding in through the air onto the line of sight, from either side.
pub(super) fn board_occluder(b: &mut Builder, camera: glam::Vec3, objects: &mut String) -> Shadow {
    let side = if b.rng.random_bool(0.5) { 0.6 } else { -0.6 };
    let shadow = shadow_at(
        b.centre("target"),
        camera,
        crate::scenario::DEFAULT_FRACTION as f32,
        0.0,
        b.shape_half("panel"),
    );
    b.event_tags.push("occluder=board".into());
    objects.push_str(
        "\n[[object]]\nname = \"board\"\nkind = \"panel\"\nposition = [1.2, 0.0, 0.5]\nbody = \"kinematic\"\n",
    );
    b.events.push(format!(
        "\n[[event]]\ntype = \"occlude\"\nobject = \"board\"\ntarget = \"target\"\nfrom = \"seen\"\nat = 0.05\nside = {side}\n"
    ));
    shadow
}

/// Where an `occlude` event puts an occluder of half extents `half` (its own axes, as turned
/// to face the camera): as `Scenario::build` computes it.
pub(super) fn shadow_at(
    target: glam::Vec3,
    camera: glam::Vec3,
    fraction: f32,
    shift: f32,
    half: glam::Vec3,
) -> Shadow {
    let ray = (camera - target).normalize_or_zero();
    let up = (glam::Vec3::Z - ray * ray.dot(glam::Vec3::Z)).normalize_or_zero();
    let centre = target + (camera - target) * fraction + up * shift;
    Shadow {
        centre,
        yaw: (camera.y - centre.y).atan2(camera.x - centre.x),
        half,
    }
}

/// A person's forearm reaching in from one side onto the line of sight, lying across it, 40–50 %
/// of the way to the camera: on it (hiding the target wholly) or, when `partial`, shifted up or
/// down across it so that its edge crosses the target's image within ±40 % of its half height
/// from the centre (hiding a part).
pub(super) fn forearm_occluder(
    b: &mut Builder,
    camera: glam::Vec3,
    partial: bool,
    objects: &mut String,
) -> Shadow {
    let side = if b.rng.random_bool(0.5) { 0.6 } else { -0.6 };
    let fraction = (b.rng.random_range(0.4..0.5f32) * 1e3).round() / 1e3;
    let r = b.shape_half("forearm").x;
    let target = b.find("target");
    let (kind, lying) = (target.kind.clone(), target.lying);
    let h = b.shape_half(&kind);
    let half_height = if lying { h.x } else { h.z };
    let mut shift = String::new();
    let mut shift_m = 0.0;
    if partial {
        // At `fraction` of the way to the camera an offset s there covers s / (1 − f) at the
        // target: the forearm's edge (s − r) lands at v · half height across the target.
        let v = b.rng.random_range(-0.4..0.4f32);
        let s = r + v * half_height * (1.0 - fraction);
        let up = if b.rng.random_bool(0.5) { 1.0 } else { -1.0 };
        shift_m = (up * s * 1e4).round() / 1e4;
        shift = format!("shift = {shift_m:.4}\n");
        b.event_tags.push("occluder=forearm-partial".into());
    } else {
        b.event_tags.push("occluder=forearm-full".into());
    }
    objects.push_str(
        "\n[[object]]\nname = \"forearm\"\nkind = \"forearm\"\nposition = [1.2, 0.0, 0.5]\nrpy = [1.5708, 0.0, 0.0]\nbody = \"kinematic\"\n",
    );
    b.events.push(format!(
        "\n[[event]]\ntype = \"occlude\"\nobject = \"forearm\"\ntarget = \"target\"\nfrom = \"seen\"\nat = 0.05\nside = {side}\nfraction = {fraction:.3}\n{shift}"
    ));
    // Lying across the line of sight: its length along the turned frame's y.
    let c = b.shape_half("forearm");
    shadow_at(
        b.centre("target"),
        camera,
        fraction,
        shift_m,
        glam::Vec3::new(c.x, c.z, c.y),
    )
}

/// A board or, half the time, a forearm hiding the target wholly.
pub(super) fn board_or_forearm(
    b: &mut Builder,
    camera: glam::Vec3,
    objects: &mut String,
) -> Shadow {
    if b.rng.random_bool(0.5) {
        board_occluder(b, camera, objects)
    } else {
        forearm_occluder(b, camera, false, objects)
    }
}
