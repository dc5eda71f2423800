//! `occlusion`: after the operator saw it, the target is hidden by a box slid along the table
//! (where the layout leaves room), a forearm (whole or in part), or a board.

use rand::RngExt;

use super::NoFit;
use super::builder::Builder;
use super::occluders::{board_occluder, forearm_occluder, standing_occluder};

/// The occluder and its event.
pub(super) fn events(
    b: &mut Builder,
    camera: glam::Vec3,
    extra_objects: &mut String,
) -> Result<(), NoFit> {
    // Standing box or bin (where the layout leaves room), a forearm (whole or in
    // part), or a board.
    let draw = b.rng.random_range(0.0..1.0f64);
    if draw < 0.45 {
        if !standing_occluder(b, camera, extra_objects)? {
            board_occluder(b, camera, extra_objects);
        }
    } else if draw < 0.8 {
        let partial = b.rng.random_bool(0.5);
        forearm_occluder(b, camera, partial, extra_objects);
    } else {
        board_occluder(b, camera, extra_objects);
    }
    Ok(())
}
