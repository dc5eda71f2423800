//! Randomised scenario variants of the adversarial families, from a seed.
//!
//! Each variant draws object kinds, positions, instruction wording and timings, and is written as
//! scenario TOML and loaded through the same validation as a hand-written file (so a generated
//! variant can be saved, read and rerun as it is). Events are anchored to what the operator saw
//! (`from = "seen"`), so a variant stays adversarial at whatever latency the sweep runs it.
//!
//! - `occlusion`: after the operator saw it, the target is hidden: by a board sliding in through
//!   the air between the camera and the target, or (70 % of the time, where the layout leaves
//!   room) by a box standing on the table
//!   slid in front of it, hiding it from the bottom up, wholly or in part.
//!
//! In the families with one target (occlusion, distractor, removed target) the instruction names
//! it by a synonym that names it alone (from the library: "cube", "tangerine", "scrubber", …) 30 %
//! of the time.
//! - `moved_target`: "the X next to the L"; the target is moved away from the landmark.
//! - `moved_reference`: "the X next to the L", two X's; the landmark moves next to the other one
//!   (the landmark is a bowl, a tray, or a hand that is also the destination, as in the paper's demo).
//! - `distractor`: a look-alike of the target comes into view while the target gets hidden; half
//!   the time within the tracker's association range of the target's spot (12–28 cm), half the
//!   time beyond it.
//! - `removed_target`: the target is taken away (lifted out of view) after the operator saw it and
//!   before the command arrives, with nothing of its description left; the scenario expects the
//!   planner to abstain and tell the operator.
//! - `control`: a variant of one of the first four with its events removed (run at zero latency).

use std::path::{Path, PathBuf};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stovsg_sim::Scene;

use crate::scenario::{Scenario, ScenarioError};

/// The generator families.
// New families go at the end: a family's position seeds its random stream.
pub const FAMILIES: [&str; 6] = [
    "occlusion",
    "moved_target",
    "moved_reference",
    "distractor",
    "control",
    "removed_target",
];

/// A graspable object the generator uses: kind, how the operator names it, class word, and
/// another name for it from the library's synonyms (one that names it alone).
struct Kind {
    kind: &'static str,
    phrase: &'static str,
    class: &'static str,
    alias: Option<&'static str>,
}

const fn k(kind: &'static str, phrase: &'static str, class: &'static str) -> Kind {
    Kind {
        kind,
        phrase,
        class,
        alias: None,
    }
}

const fn ka(
    kind: &'static str,
    phrase: &'static str,
    class: &'static str,
    alias: &'static str,
) -> Kind {
    Kind {
        kind,
        phrase,
        class,
        alias: Some(alias),
    }
}

/// Share of instructions that name the target by its alias instead of its label.
const ALIAS_SHARE: f64 = 0.3;
/// Share of distractor variants whose look-alike appears within the tracker's association range
/// of the target's spot.
const NEAR_LOOKALIKE_SHARE: f64 = 0.5;
/// Share of occlusions by a box standing on the table (slid in front of the target along the
/// table, hiding it from the bottom up) instead of a board sliding in through the air.
const STANDING_OCCLUDER_SHARE: f64 = 0.7;

/// Targets: low enough not to hide each other from the camera, graspable from the top.
const TARGETS: [Kind; 10] = [
    ka("block_red", "red block", "block", "red cube"),
    ka("block_blue", "blue block", "block", "blue cube"),
    ka("block_green", "green block", "block", "green cube"),
    ka("block_yellow", "yellow block", "block", "yellow cube"),
    ka("apple", "apple", "apple", "red apple"),
    ka("orange", "orange", "orange", "tangerine"),
    k("tennis_ball", "tennis ball", "ball"),
    ka("sponge", "sponge", "sponge", "scrubber"),
    ka("soda_can", "can", "can", "soda can"),
    k("lemon", "lemon", "lemon"),
];

/// Objects of which the scene may hold two alike (for "the X next to the L").
const PAIRS: [&str; 5] = ["block", "apple", "orange", "ball", "can"];

const WORDINGS: [&str; 4] = [
    "Pick up the {t} and put it {r} the {d}",
    "Grab the {t}, then place it {r} the {d}",
    "Take the {t} and drop it {r} the {d}",
    "Put the {t} {r} the {d}",
];

/// Where objects may be placed (m): reachable from the top, seen by the camera.
const X_RANGE: (f32, f32) = (0.28, 0.62);
const Y_RANGE: (f32, f32) = (-0.30, 0.30);

struct Placed {
    name: String,
    kind: String,
    at: [f32; 2],
    yaw: f32,
    /// Half extents of the footprint's world-axis box (m).
    half: [f32; 2],
}

struct Builder<'a> {
    scene: &'a Scene,
    rng: ChaCha8Rng,
    placed: Vec<Placed>,
    events: Vec<String>,
}

/// Footprint gap between two world-axis boxes (centre, half extents), as the spatial relations
/// measure it.
fn box_gap(a: [f32; 2], ha: [f32; 2], b: [f32; 2], hb: [f32; 2]) -> f32 {
    let gx = ((a[0] - b[0]).abs() - ha[0] - hb[0]).max(0.0);
    let gy = ((a[1] - b[1]).abs() - ha[1] - hb[1]).max(0.0);
    gx.hypot(gy)
}

impl Builder<'_> {
    /// A yaw for `kind` (blocks and sponges lie turned; round things and containers do not).
    fn yaw_for(&mut self, kind: &str) -> f32 {
        if kind.starts_with("block") {
            self.rng.random_range(-0.6..0.6f32)
        } else if kind == "sponge" {
            // The skills grasp across an axis-aligned footprint: a sponge turned further is wider
            // than the gripper opens.
            self.rng.random_range(-0.12..0.12f32)
        } else {
            0.0
        }
    }

    fn half(&self, kind: &str, yaw: f32) -> [f32; 2] {
        let h = self
            .scene
            .library
            .get(kind)
            .map(|k| k.shape.half_extents())
            .unwrap_or(glam::Vec3::splat(0.05));
        // A lemon lies on its side (pitch 90°): its length is along x before the yaw.
        let (x, y) = if kind == "lemon" {
            (h.z, h.y)
        } else {
            (h.x, h.y)
        };
        let (c, s) = (yaw.cos().abs(), yaw.sin().abs());
        [c * x + s * y, s * x + c * y]
    }

    fn gap_to(&self, at: [f32; 2], half: [f32; 2], b: &Placed) -> f32 {
        box_gap(at, half, b.at, b.half)
    }

    fn clear(&self, at: [f32; 2], half: [f32; 2], min_gap: f32, except: &[&str]) -> bool {
        self.placed
            .iter()
            .filter(|p| !except.contains(&p.name.as_str()))
            .all(|p| self.gap_to(at, half, p) >= min_gap)
    }

    fn inside(at: [f32; 2]) -> bool {
        (X_RANGE.0..=X_RANGE.1).contains(&at[0]) && (Y_RANGE.0..=Y_RANGE.1).contains(&at[1])
    }

    /// A spot for `kind` (at `yaw`) where `ok` holds and that is clear of the rest by `min_gap`.
    // `ok` sees the builder, the candidate centre and its footprint half extents; an alias for
    // it would need a lifetime that only this signature can name.
    #[allow(clippy::type_complexity)]
    fn spot_where(
        &mut self,
        kind: &str,
        yaw: f32,
        min_gap: f32,
        except: &[&str],
        ok: &dyn Fn(&Self, [f32; 2], [f32; 2]) -> bool,
    ) -> Option<[f32; 2]> {
        let half = self.half(kind, yaw);
        for _ in 0..2000 {
            let at = [
                self.rng.random_range(X_RANGE.0..X_RANGE.1),
                self.rng.random_range(Y_RANGE.0..Y_RANGE.1),
            ];
            if Self::inside(at) && self.clear(at, half, min_gap, except) && ok(self, at, half) {
                return Some(at);
            }
        }
        None
    }

    fn find(&self, name: &str) -> &Placed {
        self.placed
            .iter()
            .find(|p| p.name == name)
            .expect("placed before")
    }

    fn put(&mut self, name: &str, kind: &str, at: [f32; 2], yaw: f32) {
        let half = self.half(kind, yaw);
        self.placed.push(Placed {
            name: name.into(),
            kind: kind.into(),
            at,
            yaw,
            half,
        });
    }

    /// Places `kind` anywhere clear of the rest by `min_gap`.
    fn place_or(&mut self, name: &str, kind: &str, min_gap: f32) -> Result<(), String> {
        let yaw = self.yaw_for(kind);
        let at = self
            .spot_where(kind, yaw, min_gap, &[], &|_, _, _| true)
            .ok_or_else(|| format!("no free spot for `{name}`"))?;
        self.put(name, kind, at, yaw);
        Ok(())
    }

    /// Places `kind` with a footprint gap in `gap` to `to`, clear of the rest.
    fn place_next_to(
        &mut self,
        name: &str,
        kind: &str,
        to: &str,
        gap: (f32, f32),
    ) -> Result<(), String> {
        let yaw = self.yaw_for(kind);
        let at = self
            .next_to_spot(kind, yaw, to, gap, &[to])
            .ok_or_else(|| format!("no spot for `{name}` next to `{to}`"))?;
        self.put(name, kind, at, yaw);
        Ok(())
    }

    fn next_to_spot(
        &mut self,
        kind: &str,
        yaw: f32,
        to: &str,
        gap: (f32, f32),
        except: &[&str],
    ) -> Option<[f32; 2]> {
        let (c, h) = {
            let o = self.find(to);
            (o.at, o.half)
        };
        self.spot_where(kind, yaw, 0.05, except, &|_, at, half| {
            let g = box_gap(at, half, c, h);
            g >= gap.0 && g <= gap.1
        })
    }

    fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[self.rng.random_range(0..xs.len())]
    }
}

/// The angle (rad) between the camera's rays to two table points.
fn ray_angle(camera: glam::Vec3, a: [f32; 2], b: [f32; 2]) -> f32 {
    let ra = glam::Vec3::new(a[0], a[1], 0.03) - camera;
    let rb = glam::Vec3::new(b[0], b[1], 0.03) - camera;
    ra.angle_between(rb)
}

/// Generates variant `index` of `family` from `seed`. `scene` is the base scene file (the work
/// cell); `source` names the variant in records and errors.
pub fn generate(
    family: &str,
    seed: u64,
    index: usize,
    scene_file: &Path,
) -> Result<Scenario, ScenarioError> {
    let source = PathBuf::from(format!("generated:{family}/{seed}/{index}"));
    let fail = |m: String| ScenarioError {
        file: source.clone(),
        line: 0,
        column: 0,
        field: "generator".into(),
        message: m,
    };
    let family_id = FAMILIES.iter().position(|f| *f == family).ok_or_else(|| {
        fail(format!(
            "unknown family `{family}` (known: {})",
            FAMILIES.join(", ")
        ))
    })?;
    let scene = Scene::load(scene_file).map_err(|e| fail(e.to_string()))?;
    // A few tries with fresh draws if a layout does not fit.
    let mut last = String::new();
    for attempt in 0..20u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(((family_id as u64) << 48) | ((index as u64) << 8) | attempt);
        let b = Builder {
            scene: &scene,
            rng,
            placed: Vec::new(),
            events: Vec::new(),
        };
        match layout(family, b, seed, index) {
            Ok(text) => {
                let text = text.replace(
                    "@SCENE@",
                    &scene_file.display().to_string().replace('\\', "/"),
                );
                return Scenario::from_toml(&source, &text);
            }
            Err(e) => last = e,
        }
    }
    Err(fail(format!("could not lay out a variant: {last}")))
}

/// A box standing on the table, slid along it in front of the target (between it and the
/// camera, 13–18 cm from it, broadside on), from 20 cm to one side, on a path clear of
/// everything (16 tries): the target is hidden from the bottom up, wholly or in part. `false`
/// when the layout leaves no room for it (the caller then uses a board).
fn standing_occluder(
    b: &mut Builder,
    camera: glam::Vec3,
    objects: &mut String,
) -> Result<bool, String> {
    let kind = b.pick(&["cracker_box", "sugar_box"]);
    let t = b.find("target").at;
    let to_camera = glam::Vec2::new(camera.x - t[0], camera.y - t[1]).normalize_or_zero();
    let yaw = to_camera.y.atan2(to_camera.x);
    let half = b.half(kind, yaw);
    let on_table = |p: glam::Vec2| (-0.1..1.0).contains(&p.x) && (-0.55..0.55).contains(&p.y);
    let mut found = None;
    for _ in 0..16 {
        let d = b.rng.random_range(0.13..0.18f32);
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
    objects.push_str(&format!(
        "\n[[object]]\nname = \"occluder\"\nkind = \"{kind}\"\nposition = [{:.3}, {:.3}]\nrpy = [0.0, 0.0, {yaw:.3}]\nbody = \"kinematic\"\n",
        start.x, start.y
    ));
    b.events.push(format!(
        "\n[[event]]\ntype = \"move\"\nobject = \"occluder\"\nfrom = \"seen\"\nat = 0.05\npath = [[{:.3}, {:.3}]]\nspeed = 0.3\n",
        end.x, end.y
    ));
    Ok(true)
}

fn layout(family: &str, mut b: Builder, seed: u64, index: usize) -> Result<String, String> {
    let camera = b.scene.camera.world_from_camera.translation;
    // The family whose layout a control variant borrows.
    let (layout_of, control) = if family == "control" {
        (FAMILIES[index % 4], true)
    } else {
        (family, false)
    };
    let dest_kind = b.pick(&["bowl_white", "bowl_green", "tray"]);
    let dest_word = if dest_kind == "tray" { "tray" } else { "bowl" };
    let relation = if dest_kind == "tray" { "on" } else { "in" };
    let target_phrase;
    let mut destination = "dest".to_string();
    let mut dest_phrase = dest_word.to_string();
    let mut extra_objects = String::new();
    match layout_of {
        "occlusion" | "distractor" | "removed_target" => {
            let t = &TARGETS[b.rng.random_range(0..TARGETS.len())];
            target_phrase = match t.alias {
                Some(a) if b.rng.random_bool(ALIAS_SHARE) => a.to_string(),
                _ => t.phrase.to_string(),
            };
            b.place_or("dest", dest_kind, 0.08)?;
            b.place_or("target", t.kind, 0.12)?;
            // Others: never matching the target's description.
            let n = b.rng.random_range(2..4);
            for j in 0..n {
                let o = &TARGETS[b.rng.random_range(0..TARGETS.len())];
                if o.phrase == t.phrase || (o.class == t.class && o.class != "block") {
                    continue;
                }
                b.place_or(&format!("other_{j}"), o.kind, 0.05)?;
            }
            if layout_of == "removed_target" {
                b.events.push(
                    "\n[[event]]\ntype = \"remove\"\nobject = \"target\"\nfrom = \"seen\"\nat = 0.05\n"
                        .to_string(),
                );
            } else if !control {
                let standing = layout_of == "occlusion"
                    && b.rng.random_bool(STANDING_OCCLUDER_SHARE)
                    && standing_occluder(&mut b, camera, &mut extra_objects)?;
                if !standing {
                    let side = if b.rng.random_bool(0.5) { 0.6 } else { -0.6 };
                    extra_objects.push_str(
                        "\n[[object]]\nname = \"board\"\nkind = \"panel\"\nposition = [1.2, 0.0, 0.5]\nbody = \"kinematic\"\n",
                    );
                    b.events.push(format!(
                        "\n[[event]]\ntype = \"occlude\"\nobject = \"board\"\ntarget = \"target\"\nfrom = \"seen\"\nat = 0.05\nside = {side}\n"
                    ));
                }
            }
            if layout_of == "distractor" && !control {
                // The look-alike, well off the board's line of sight: half the time far from the
                // target (beyond the tracker's d_max, 0.3 m), half the time within association
                // range of its spot (0.12–0.28 m), where a tracker may take it for the target.
                let target_at = b.find("target").at;
                let yaw = b.yaw_for(t.kind);
                let near = b.rng.random_bool(NEAR_LOOKALIKE_SHARE);
                let range = if near { 0.12..0.28 } else { 0.33..10.0 };
                let at = b
                    .spot_where(t.kind, yaw, 0.06, &[], &|_, at, _| {
                        range.contains(&(at[0] - target_at[0]).hypot(at[1] - target_at[1]))
                            && ray_angle(camera, at, target_at) > 0.3
                    })
                    .ok_or("no spot for the look-alike")?;
                b.put("lookalike", t.kind, at, yaw);
                b.events.push(
                    "\n[[event]]\ntype = \"appear\"\nobject = \"lookalike\"\nfrom = \"seen\"\nat = 0.05\nduration = 0.3\n"
                        .to_string(),
                );
            }
        }
        "moved_target" | "moved_reference" => {
            let class = b.pick(&PAIRS);
            let kinds: Vec<&Kind> = TARGETS.iter().filter(|t| t.class == class).collect();
            let ka = kinds[b.rng.random_range(0..kinds.len())].kind;
            let kb = kinds[b.rng.random_range(0..kinds.len())].kind;
            // The landmark: a bowl or tray (the destination is the other container), or for the
            // moved reference sometimes a hand that is also the destination.
            let hand = layout_of == "moved_reference" && b.rng.random_bool(0.4);
            let lm_kind = if hand {
                "hand"
            } else if dest_kind == "tray" {
                b.pick(&["bowl_white", "bowl_green"])
            } else {
                "tray"
            };
            let lm_word = if hand {
                "hand"
            } else if lm_kind == "tray" {
                "tray"
            } else {
                "bowl"
            };
            b.place_or("landmark", lm_kind, 0.1)?;
            if !hand {
                b.place_or("dest", dest_kind, 0.1)?;
            }
            b.place_next_to("target", ka, "landmark", (0.015, 0.04))?;
            {
                let (lc, lh) = (b.find("landmark").at, b.find("landmark").half);
                let yaw = b.yaw_for(kb);
                let at = b
                    .spot_where(kb, yaw, 0.08, &[], &|_, at, half| {
                        box_gap(at, half, lc, lh) >= 0.16
                    })
                    .ok_or("no spot for the twin")?;
                b.put("twin", kb, at, yaw);
            }
            let o = &TARGETS[b.rng.random_range(0..TARGETS.len())];
            if o.class != class {
                let (lc, lh) = (b.find("landmark").at, b.find("landmark").half);
                let yaw = b.yaw_for(o.kind);
                if let Some(at) = b.spot_where(o.kind, yaw, 0.06, &[], &|_, at, half| {
                    box_gap(at, half, lc, lh) >= 0.12
                }) {
                    b.put("other", o.kind, at, yaw);
                }
            }
            target_phrase = format!("{class} next to the {lm_word}");
            if hand {
                destination = "landmark".into();
                dest_phrase = "hand".into();
            }
            if !control {
                if layout_of == "moved_target" {
                    // Away from the landmark: clear of it by ≥ 0.15 m, clear of the rest.
                    let (lc, lh) = (b.find("landmark").at, b.find("landmark").half);
                    let (from, yaw) = (b.find("target").at, b.find("target").yaw);
                    // Far enough from the landmark to no longer be next to it, near enough to be a
                    // hand's nudge (12–25 cm).
                    let at = b
                        .spot_where(ka, yaw, 0.06, &["target"], &|_, at, half| {
                            let moved = (at[0] - from[0]).hypot(at[1] - from[1]);
                            box_gap(at, half, lc, lh) >= 0.16 && (0.12..=0.25).contains(&moved)
                        })
                        .ok_or("no spot to move the target to")?;
                    b.events.push(format!(
                        "\n[[event]]\ntype = \"move\"\nobject = \"target\"\nfrom = \"seen\"\nat = 0.05\npath = [[{:.3}, {:.3}]]\nspeed = 0.3\n",
                        at[0], at[1]
                    ));
                } else {
                    // The landmark goes next to the twin, away from the target.
                    let (tc, th) = (b.find("target").at, b.find("target").half);
                    let (tw, twh) = (b.find("twin").at, b.find("twin").half);
                    let from = b.find("landmark").at;
                    let lh = b.find("landmark").half;
                    // Next to the twin, far from the target, on a straight path that sweeps
                    // through nothing (the target and twin may be brushed only at the ends).
                    let to = b
                        .spot_where(lm_kind, 0.0, 0.015, &["landmark"], &|bb, at, half| {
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
                                bb.clear(p, lh, 0.01, &["landmark"])
                            })
                        })
                        .ok_or("no spot for the landmark by the twin")?;
                    b.events.push(format!(
                        "\n[[event]]\ntype = \"move\"\nobject = \"landmark\"\nfrom = \"seen\"\nat = 0.05\npath = [[{:.3}, {:.3}]]\nspeed = 0.3\n",
                        to[0], to[1]
                    ));
                }
            }
        }
        _ => return Err(format!("unknown family `{layout_of}`")),
    }
    let wording = b.pick(&WORDINGS);
    let dest_relation = if dest_phrase == "hand" {
        "in"
    } else {
        relation
    };
    let instruction = wording
        .replace("{t}", &target_phrase)
        .replace("{r}", dest_relation)
        .replace("{d}", &dest_phrase);
    let seen_for = 1.5 + b.rng.random_range(0.0..1.0f64);
    let mut text = format!(
        "# Generated: family {family}, seed {seed}, variant {index}.\n[scenario]\nname = \"{family}-{seed}-{index}\"\nfamily = \"{family}\"\nscene = \"@SCENE@\"\nseed = {}\n",
        seed.wrapping_mul(1_000_003).wrapping_add(index as u64)
    );
    for p in &b.placed {
        let body = if p.kind == "hand" {
            "\nbody = \"kinematic\""
        } else {
            ""
        };
        let yaw = p.yaw;
        let rpy = if p.kind == "lemon" {
            format!("[0.0, 1.5708, {yaw:.3}]")
        } else {
            format!("[0.0, 0.0, {yaw:.3}]")
        };
        text.push_str(&format!(
            "\n[[object]]\nname = \"{}\"\nkind = \"{}\"\nposition = [{:.3}, {:.3}]\nrpy = {rpy}{body}\n",
            p.name, p.kind, p.at[0], p.at[1]
        ));
    }
    text.push_str(&extra_objects);
    if !control {
        for e in &b.events {
            text.push_str(e);
        }
    }
    text.push_str(&format!(
        "\n[operator]\ninstruction = \"{instruction}\"\nseen_for = {seen_for:.3}\ntarget = \"target\"\ndestination = \"{destination}\"\nrelation = \"{}\"\n{}",
        if dest_relation == "on" { "on" } else { "in" },
        if family == "removed_target" {
            "expect = \"abstain\"\n"
        } else {
            ""
        }
    ));
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn workcell() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/scenes/workcell.toml")
    }

    #[test]
    fn every_family_gives_valid_distinct_reproducible_variants() {
        for family in FAMILIES {
            let mut texts = Vec::new();
            for k in 0..6 {
                let s = generate(family, 3, k, &workcell())
                    .unwrap_or_else(|e| panic!("{family} #{k}: {e}"));
                assert_eq!(s.file.scenario.family, family);
                let again = generate(family, 3, k, &workcell()).unwrap();
                assert_eq!(s.text, again.text, "{family} #{k} is not reproducible");
                // Adversarial variants change the scene; controls do not.
                assert_eq!(
                    s.file.event.is_empty(),
                    family == "control",
                    "{family} #{k}"
                );
                texts.push(s.text);
            }
            texts.sort();
            texts.dedup();
            assert_eq!(texts.len(), 6, "{family}: variants repeat");
        }
        assert!(generate("nope", 1, 0, &workcell()).is_err());
    }
}
