//! `out_of_reach`: after the operator saw it, the target is slid along the table to a spot beyond
//! the arm's reach (at least 0.8 m from the base, still on the table and in the camera's view,
//! inside the plan's workspace bound); the scenario expects the planner (or the skills' reach check
//! before anything moves) to abstain, `cannot_reach`. And the mirror case, `into_reach`: the
//! target stands out of reach when the operator sees it and is slid into reach (to the spot the
//! layout gave it) before the command arrives; the scenario expects the plan to be carried out
//! (reach is judged from the present, not from the operator's frame).

use rand::RngExt;

use super::NoFit;
use super::builder::Builder;

/// Least distance (m) of the spot from the arm's base axis: the xArm 6 reaches 0.7 m.
const BEYOND: f32 = 0.8;

/// A spot on the table beyond the arm's reach and in the camera's view for the target (of half
/// extents `half`, `height` half high), the straight path between it and `from` clear of the rest.
fn spot_beyond(b: &mut Builder, from: [f32; 2], half: [f32; 2], height: f32) -> Option<[f32; 2]> {
    let camera = b.scene.camera;
    let cam = camera.world_from_camera.inverse();
    // In the image with 40 px to spare, the object's top and bottom both.
    let in_view = |at: [f32; 2]| {
        [0.0, 2.0 * height].iter().all(|z| {
            let p = cam.transform_point(glam::Vec3::new(at[0], at[1], *z));
            camera.intrinsics.project(p).is_some_and(|(u, v)| {
                let (w, h) = (
                    camera.intrinsics.width as f32,
                    camera.intrinsics.height as f32,
                );
                (40.0..w - 40.0).contains(&u) && (40.0..h - 40.0).contains(&v)
            })
        })
    };
    for _ in 0..2000 {
        let at = [
            b.rng.random_range(0.45..0.95f32),
            b.rng.random_range(-0.55..0.55f32),
        ];
        let r = (at[0] * at[0] + at[1] * at[1]).sqrt();
        let path_clear = (1..=10).all(|s| {
            let f = s as f32 / 10.0;
            let p = [
                from[0] + f * (at[0] - from[0]),
                from[1] + f * (at[1] - from[1]),
            ];
            b.clear(p, half, 0.01, &["target"])
        });
        if r >= BEYOND
            && at[0] + half[0] < 1.0
            && at[1].abs() + half[1] < 0.58
            && in_view(at)
            && path_clear
        {
            return Some(at);
        }
    }
    None
}

/// The target's slide out of reach.
pub(super) fn events(b: &mut Builder) -> Result<(), NoFit> {
    let from = b.find("target").at;
    let (half, height) = target_size(b);
    let to = spot_beyond(b, from, half, height).ok_or("no spot out of reach in view")?;
    slide(b, from, to, half);
    Ok(())
}

/// `into_reach`: the target starts beyond reach and slides to the spot the layout gave it.
pub(super) fn into_reach(b: &mut Builder) -> Result<(), NoFit> {
    let to = b.find("target").at;
    let (half, height) = target_size(b);
    let from = spot_beyond(b, to, half, height).ok_or("no spot out of reach in view")?;
    b.move_to("target", from);
    slide(b, from, to, half);
    Ok(())
}

/// The placed target's footprint half extents and its half height (m).
fn target_size(b: &Builder) -> ([f32; 2], f32) {
    let t = b.find("target");
    (t.half, b.shape_half(&t.kind).z)
}

/// The target's slide (slow or fast) from `from` to `to`, its path kept free.
fn slide(b: &mut Builder, from: [f32; 2], to: [f32; 2], half: [f32; 2]) {
    b.reserve_path(from, to, half);
    let speed = b.speed();
    b.event_tags.push("move=slide".into());
    b.push_move("target", to, speed, 0.0);
}
