//! Randomised scenario variants of the adversarial families, from a seed.
//!
//! Each variant draws object kinds, positions, instruction wording and timings, and is written as
//! scenario TOML and loaded through the same validation as a hand-written file (so a generated
//! variant can be saved, read and rerun as it is). Events are anchored to what the operator saw
//! (`from = "seen"`), so a variant stays adversarial at whatever latency the sweep runs it.
//!
//! - `occlusion`: after the operator saw it, the target is hidden: by a box standing on the table
//!   slid in front of it (hiding it from the bottom up, wholly or in part; 45 %, where the layout
//!   leaves room), by a person's forearm reaching in across the line of sight (35 %, on it or
//!   shifted to hide a part), or by a board sliding in through the air.
//!
//! Each variant's draws are its `tags` (`occluder=forearm-partial`, `speed=slow`, `pair=size`,
//! `clutter`, …), which sweep summaries report success by; README lists them with their shares.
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

/// A graspable object the generator uses: kind, how the operator names it, class word, another
/// name for it from the library's synonyms (one that names it alone), its colour word (blocks),
/// and the share of placements lying on its side.
#[derive(Clone, Copy)]
struct Kind {
    kind: &'static str,
    phrase: &'static str,
    class: &'static str,
    alias: Option<&'static str>,
    colour: Option<&'static str>,
    lies: f64,
}

const fn k(kind: &'static str, phrase: &'static str, class: &'static str) -> Kind {
    Kind {
        kind,
        phrase,
        class,
        alias: None,
        colour: None,
        lies: 0.0,
    }
}

impl Kind {
    const fn alias(mut self, alias: &'static str) -> Kind {
        self.alias = Some(alias);
        self
    }
    const fn colour(mut self, colour: &'static str) -> Kind {
        self.colour = Some(colour);
        self
    }
    const fn lies(mut self, share: f64) -> Kind {
        self.lies = share;
        self
    }
}

/// Share of instructions that name the target (and, in the relational families, the class,
/// the landmark and the destination) by an alias instead of the label.
const ALIAS_SHARE: f64 = 0.3;
/// Share of distractor variants whose look-alike appears within the tracker's association range
/// of the target's spot.
const NEAR_LOOKALIKE_SHARE: f64 = 0.5;
/// Share of moved-target variants where a look-alike rises next to the spot the target left.
const OLD_SPOT_LOOKALIKE_SHARE: f64 = 0.3;
/// Share of single-target variants whose target has a same-class twin told apart only by colour
/// or by size (half each).
const PAIR_SHARE: f64 = 0.35;
/// Share of variants with a cluttered table (8–15 objects in all).
const CLUTTER_SHARE: f64 = 0.25;
/// Share of scripted moves that are slow (4–8 cm/s) rather than fast (0.25–0.6 m/s).
const SLOW_SHARE: f64 = 0.5;
/// Share of moved-target and moved-reference moves that also turn the object (0.4–1.2 rad).
const TURN_SHARE: f64 = 0.5;

/// Targets: low enough not to hide each other from the camera, graspable from the top.
const TARGETS: [Kind; 10] = [
    k("block_red", "red block", "block")
        .alias("red cube")
        .colour("red"),
    k("block_blue", "blue block", "block")
        .alias("blue cube")
        .colour("blue"),
    k("block_green", "green block", "block")
        .alias("green cube")
        .colour("green"),
    k("block_yellow", "yellow block", "block")
        .alias("yellow cube")
        .colour("yellow"),
    k("apple", "apple", "apple").alias("red apple"),
    k("orange", "orange", "orange").alias("tangerine"),
    k("tennis_ball", "tennis ball", "ball"),
    k("sponge", "sponge", "sponge").alias("scrubber"),
    k("soda_can", "can", "can").alias("soda can").lies(0.35),
    k("lemon", "lemon", "lemon").lies(1.0),
];

/// Kinds that are not targets on their own: the small twins of the size pairs and flat or thin
/// clutter.
const EXTRAS: [Kind; 6] = [
    k("block_red_small", "small red block", "block").colour("red"),
    k("block_blue_small", "small blue block", "block").colour("blue"),
    k("golf_ball", "golf ball", "ball"),
    k("phone", "phone", "phone"),
    k("marker", "marker", "marker").lies(1.0),
    k("screwdriver", "screwdriver", "screwdriver").lies(1.0),
];

/// Same-class pairs told apart by size: (larger, smaller).
const SIZE_PAIRS: [(&str, &str); 3] = [
    ("block_red", "block_red_small"),
    ("block_blue", "block_blue_small"),
    ("tennis_ball", "golf_ball"),
];

/// Objects of which the scene may hold two alike (for "the X next to the L").
const PAIRS: [&str; 5] = ["block", "apple", "orange", "ball", "can"];

/// Class-level synonyms of the library (words that name the class alone).
const CLASS_ALIASES: [(&str, &[&str]); 6] = [
    ("block", &["cube", "toy block"]),
    ("can", &["tin"]),
    ("bowl", &["dish", "basin"]),
    ("tray", &["platter"]),
    ("hand", &["palm"]),
    ("ball", &[]),
];

const WORDINGS: [&str; 7] = [
    "Pick up the {t} and put it {r} the {d}",
    "Grab the {t}, then place it {r} the {d}",
    "Take the {t} and drop it {r} the {d}",
    "Put the {t} {r} the {d}",
    "Move the {t} {r} the {d}",
    "Could you grab the {t} and put it {r} the {d}, please?",
    "Please fetch the {t} and place it {r} the {d}",
];

/// Where objects may be placed (m): reachable from the top, seen by the camera.
const X_RANGE: (f32, f32) = (0.28, 0.62);
const Y_RANGE: (f32, f32) = (-0.30, 0.30);

fn kind_of(name: &str) -> Kind {
    TARGETS
        .iter()
        .chain(&EXTRAS)
        .copied()
        .find(|k| k.kind == name)
        .expect("a generator kind")
}

/// What the instruction says of the target: its class, and the colour or size word when it has
/// one. Another object matches it when it is of the class and (if a colour is said) that colour.
struct Description {
    class: &'static str,
    colour: Option<&'static str>,
}

impl Description {
    fn matches(&self, o: &Kind) -> bool {
        o.class == self.class && self.colour.is_none_or(|c| o.colour == Some(c))
    }
}

struct Placed {
    name: String,
    kind: String,
    at: [f32; 2],
    yaw: f32,
    lying: bool,
    /// Half extents of the footprint's world-axis box (m).
    half: [f32; 2],
}

struct Builder<'a> {
    scene: &'a Scene,
    rng: ChaCha8Rng,
    placed: Vec<Placed>,
    events: Vec<String>,
    /// What the variant exercises (`[scenario] tags`): static ones (the layout), and those of
    /// the events (dropped with the events in a control variant).
    tags: Vec<String>,
    event_tags: Vec<String>,
}

/// Where an occluder ends up: a box about `centre`, turned by `yaw` about the vertical, of half
/// extents `half` along its turned axes (m).
struct Shadow {
    centre: glam::Vec3,
    yaw: f32,
    half: glam::Vec3,
}

impl Shadow {
    /// Whether the sight line from `camera` to `p` passes through the box grown by `grow` (m).
    fn hides(&self, camera: glam::Vec3, p: glam::Vec3, grow: f32) -> bool {
        let to_local = glam::Quat::from_rotation_z(-self.yaw);
        (0..=60).any(|s| {
            let q = camera + (p - camera) * (s as f32 / 60.0);
            let l = to_local * (q - self.centre);
            l.abs().cmple(self.half + glam::Vec3::splat(grow)).all()
        })
    }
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
    fn yaw_for(&mut self, kind: &str, lying: bool) -> f32 {
        if kind.starts_with("block") || lying {
            self.rng.random_range(-0.6..0.6f32)
        } else if kind == "sponge" {
            // The skills grasp across an axis-aligned footprint: a sponge turned further is wider
            // than the gripper opens.
            self.rng.random_range(-0.12..0.12f32)
        } else {
            0.0
        }
    }

    /// Half extents of the body's shape (m).
    fn shape_half(&self, kind: &str) -> glam::Vec3 {
        self.scene
            .library
            .get(kind)
            .map(|k| k.shape.half_extents())
            .unwrap_or(glam::Vec3::splat(0.05))
    }

    fn half(&self, kind: &str, yaw: f32, lying: bool) -> [f32; 2] {
        let h = self.shape_half(kind);
        // Lying on its side (pitch 90°): the body's z axis is along x before the yaw.
        let (x, y) = if lying { (h.z, h.y) } else { (h.x, h.y) };
        // A round footprint is the same turned or not.
        let yaw = if !lying && self.round(kind) { 0.0 } else { yaw };
        let (c, s) = (yaw.cos().abs(), yaw.sin().abs());
        [c * x + s * y, s * x + c * y]
    }

    /// Whether `kind` standing has a round footprint (turning it changes nothing on the table).
    fn round(&self, kind: &str) -> bool {
        self.scene.library.get(kind).is_some_and(|k| {
            matches!(
                k.shape,
                stovsg_sim::Shape::Sphere { .. } | stovsg_sim::Shape::Cylinder { .. }
            ) || matches!(
                k.interior.map(|i| i.section),
                Some(stovsg_sim::shape::Section::Round { .. })
            )
        })
    }

    /// Whether `kind` (lying or not) fits the destination `dest` with 4 cm to spare: its longest
    /// horizontal side within the container's narrowest inner span (a tray's shorter side), with
    /// room for the 2 cm a placement may be off on either side (a 12 cm can lying does not go in
    /// a 15 cm bowl: its end lands on the rim).
    fn fits_in(&self, kind: &str, lying: bool, dest: &str) -> bool {
        let h = self.shape_half(kind);
        let long = 2.0 * if lying { h.z.max(h.y) } else { h.x.max(h.y) };
        let span = match self.scene.library.get(dest).and_then(|d| d.interior) {
            Some(i) => match i.section {
                stovsg_sim::shape::Section::Round { radius } => 2.0 * radius,
                stovsg_sim::shape::Section::Rect { half } => 2.0 * half[0].min(half[1]),
            },
            None => {
                let d = self.shape_half(dest);
                2.0 * d.x.min(d.y)
            }
        };
        long + 0.04 <= span
    }

    /// Whether `k` lies on its side this time (drawn from its share, when it then fits `dest`).
    fn draw_lying(&mut self, k: &Kind, dest: Option<&str>) -> bool {
        let lies = k.lies > 0.0 && self.rng.random_bool(k.lies);
        lies && dest.is_none_or(|d| self.fits_in(k.kind, true, d))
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

    /// A spot for a footprint of half extents `half` where `ok` holds and that is clear of the
    /// rest by `min_gap`.
    // `ok` sees the builder, the candidate centre and its footprint half extents; an alias for
    // it would need a lifetime that only this signature can name.
    #[allow(clippy::type_complexity)]
    fn spot_for(
        &mut self,
        half: [f32; 2],
        min_gap: f32,
        except: &[&str],
        ok: &dyn Fn(&Self, [f32; 2], [f32; 2]) -> bool,
    ) -> Option<[f32; 2]> {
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

    /// As [`Builder::spot_for`] for `kind` at `yaw`.
    #[allow(clippy::type_complexity)]
    fn spot_where(
        &mut self,
        kind: &str,
        yaw: f32,
        lying: bool,
        min_gap: f32,
        except: &[&str],
        ok: &dyn Fn(&Self, [f32; 2], [f32; 2]) -> bool,
    ) -> Option<[f32; 2]> {
        let half = self.half(kind, yaw, lying);
        self.spot_for(half, min_gap, except, ok)
    }

    fn find(&self, name: &str) -> &Placed {
        self.placed
            .iter()
            .find(|p| p.name == name)
            .expect("placed before")
    }

    fn put(&mut self, name: &str, kind: &str, at: [f32; 2], yaw: f32, lying: bool) {
        let half = self.half(kind, yaw, lying);
        self.placed.push(Placed {
            name: name.into(),
            kind: kind.into(),
            at,
            yaw,
            lying,
            half,
        });
    }

    /// Places `kind` anywhere clear of the rest by `min_gap`.
    fn place_or(
        &mut self,
        name: &str,
        kind: &str,
        lying: bool,
        min_gap: f32,
    ) -> Result<(), String> {
        let yaw = self.yaw_for(kind, lying);
        let at = self
            .spot_where(kind, yaw, lying, min_gap, &[], &|_, _, _| true)
            .ok_or_else(|| format!("no free spot for `{name}`"))?;
        self.put(name, kind, at, yaw, lying);
        Ok(())
    }

    /// Places `kind` with a footprint gap in `gap` to `to`, clear of the rest.
    fn place_next_to(
        &mut self,
        name: &str,
        kind: &str,
        lying: bool,
        to: &str,
        gap: (f32, f32),
    ) -> Result<(), String> {
        let yaw = self.yaw_for(kind, lying);
        let (c, h) = {
            let o = self.find(to);
            (o.at, o.half)
        };
        let at = self
            .spot_where(kind, yaw, lying, 0.05, &[to], &|_, at, half| {
                let g = box_gap(at, half, c, h);
                g >= gap.0 && g <= gap.1
            })
            .ok_or_else(|| format!("no spot for `{name}` next to `{to}`"))?;
        self.put(name, kind, at, yaw, lying);
        Ok(())
    }

    /// Objects placed (not counting reserved footprints).
    fn objects(&self) -> usize {
        self.placed.iter().filter(|p| !p.kind.is_empty()).count()
    }

    /// Keeps a footprint free (a path something moves along) for the objects placed after.
    fn reserve(&mut self, at: [f32; 2], half: [f32; 2]) {
        self.placed.push(Placed {
            name: "_reserved".into(),
            kind: String::new(),
            at,
            yaw: 0.0,
            lying: false,
            half,
        });
    }

    /// The centre of the placed object `name` as it rests (m).
    fn centre(&self, name: &str) -> glam::Vec3 {
        let p = self.find(name);
        let h = self.shape_half(&p.kind);
        let z = if p.lying { h.x } else { h.z };
        glam::Vec3::new(p.at[0], p.at[1], z)
    }

    fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[self.rng.random_range(0..xs.len())]
    }

    /// `word`, or 30 % of the time one of its class-level aliases.
    fn word_or_alias(&mut self, word: &'static str) -> &'static str {
        let aliases = CLASS_ALIASES
            .iter()
            .find(|(w, _)| *w == word)
            .map_or(&[][..], |(_, a)| *a);
        if !aliases.is_empty() && self.rng.random_bool(ALIAS_SHARE) {
            self.tags.push("words=alias".into());
            self.pick(aliases)
        } else {
            word
        }
    }

    /// A scripted move's speed (m/s), slow or fast, tagged.
    fn speed(&mut self) -> f64 {
        if self.rng.random_bool(SLOW_SHARE) {
            self.event_tags.push("speed=slow".into());
            self.rng.random_range(0.04..0.08)
        } else {
            self.event_tags.push("speed=fast".into());
            self.rng.random_range(0.25..0.6)
        }
    }

    /// A `move` of `object` to the resting spot `to`, anchored just after the operator's frame, at
    /// `speed` (m/s), turning by `turn` (rad) when not zero.
    fn push_move(&mut self, object: &str, to: [f32; 2], speed: f64, turn: f32) {
        let turn = if turn != 0.0 {
            format!("turn = {turn:.3}\n")
        } else {
            String::new()
        };
        self.events.push(format!(
            "\n[[event]]\ntype = \"move\"\nobject = \"{object}\"\nfrom = \"seen\"\nat = 0.05\npath = [[{:.3}, {:.3}]]\nspeed = {speed:.3}\n{turn}",
            to[0], to[1]
        ));
    }

    /// Tags a move as turning or sliding.
    fn tag_move(&mut self, turn: f32) {
        let kind = if turn != 0.0 { "turn" } else { "slide" };
        self.event_tags.push(format!("move={kind}"));
    }

    /// A scripted move's turn (rad, 0 half the time).
    fn turn(&mut self) -> f32 {
        if self.rng.random_bool(TURN_SHARE) {
            let side = if self.rng.random_bool(0.5) { 1.0 } else { -1.0 };
            side * self.rng.random_range(0.4..1.2f32)
        } else {
            0.0
        }
    }

    /// Fills the table up to `total` objects (as many as fit, at least 8) of kinds that do not
    /// match `desc`, 4 cm apart.
    fn clutter(&mut self, total: usize, desc: &Description) -> Result<(), String> {
        let kinds: Vec<Kind> = TARGETS
            .iter()
            .chain(&EXTRAS)
            .filter(|o| !desc.matches(o))
            .copied()
            .collect();
        let mut j = 0;
        let mut misses = 0;
        while self.objects() < total && misses < 12 {
            let o = self.pick(&kinds);
            let lying = self.draw_lying(&o, None);
            if self
                .place_or(&format!("clutter_{j}"), o.kind, lying, 0.04)
                .is_ok()
            {
                j += 1;
            } else {
                misses += 1;
            }
        }
        if self.objects() < 8 {
            return Err(format!("only {} objects fit the clutter", self.objects()));
        }
        self.tags.push("clutter".into());
        Ok(())
    }
}

/// Generates variant `index` of `family` from `seed`. `scene_file` is the base scene file (the
/// work cell; a relative path is taken from the current directory); `source` names the variant in
/// records and errors.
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
    // The variant's text names its scene, and a variant has no file of its own that a relative
    // path could be resolved against: name the scene by its absolute path.
    let scene_file = &std::path::absolute(scene_file)
        .map_err(|e| fail(format!("scene {}: {e}", scene_file.display())))?;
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
            tags: Vec::new(),
            event_tags: Vec::new(),
        };
        match layout(family, b, seed, index) {
            Ok(text) => {
                let text = text.replace(
                    "@SCENE@",
                    &scene_file.display().to_string().replace('\\', "/"),
                );
                return Scenario::from_toml(&source, &text);
            }
            Err(e) => {
                tracing::debug!(family, index, attempt, "layout did not fit: {e}");
                last = e
            }
        }
    }
    Err(fail(format!("could not lay out a variant: {last}")))
}

/// A box standing on the table (a cracker box or a sugar box), slid along it in front of the
/// target (between it and the camera, its face 5–10 cm from the target, broadside on), from 20 cm
/// to one side, on a path clear of everything (8 tries for each kind, in a random order): the
/// target is hidden from the bottom up, wholly or in part. `false` when the layout leaves no room
/// for either (the caller then uses a board).
fn standing_occluder(
    b: &mut Builder,
    camera: glam::Vec3,
    objects: &mut String,
) -> Result<bool, String> {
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
fn board_occluder(b: &mut Builder, camera: glam::Vec3, objects: &mut String) -> Shadow {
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
fn shadow_at(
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
fn forearm_occluder(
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
    let clutter = b.rng.random_bool(CLUTTER_SHARE);
    let clutter_total = b.rng.random_range(8..=15usize);
    let target_phrase;
    let mut destination = "dest".to_string();
    let mut dest_phrase = b.word_or_alias(dest_word).to_string();
    let mut extra_objects = String::new();
    match layout_of {
        "occlusion" | "distractor" | "removed_target" => {
            // The target, and maybe a same-class twin told apart by colour or size only.
            let pair = b.rng.random_bool(PAIR_SHARE);
            let (t, twin, desc) = if !pair {
                let t = b.pick(&TARGETS);
                let phrase = match t.alias {
                    Some(a) if b.rng.random_bool(ALIAS_SHARE) => {
                        b.tags.push("words=alias".into());
                        a.to_string()
                    }
                    _ => t.phrase.to_string(),
                };
                let desc = Description {
                    class: t.class,
                    colour: t.colour.filter(|_| t.class == "block"),
                };
                (t, None, (phrase, desc))
            } else if b.rng.random_bool(0.5) {
                // By colour: two blocks.
                let blocks: Vec<Kind> = TARGETS
                    .iter()
                    .copied()
                    .filter(|k| k.class == "block")
                    .collect();
                let t = b.pick(&blocks);
                let others: Vec<Kind> = blocks
                    .iter()
                    .chain(EXTRAS.iter().filter(|k| k.class == "block"))
                    .copied()
                    .filter(|k| k.colour != t.colour)
                    .collect();
                let twin = b.pick(&others);
                let colour = t.colour.expect("blocks have colours");
                let word = b.word_or_alias("block");
                b.tags.push("pair=colour".into());
                (
                    t,
                    Some(twin),
                    (
                        format!("{colour} {word}"),
                        Description {
                            class: "block",
                            colour: Some(colour),
                        },
                    ),
                )
            } else {
                // By size: a larger and a smaller one of a class (and colour).
                let (big, small) = b.pick(&SIZE_PAIRS);
                let small_target = b.rng.random_bool(0.5);
                let (t, twin) = if small_target {
                    (kind_of(small), kind_of(big))
                } else {
                    (kind_of(big), kind_of(small))
                };
                let size = if small_target {
                    b.pick(&["small", "smaller", "little"])
                } else {
                    b.pick(&["big", "larger", "bigger"])
                };
                let word = b.word_or_alias(t.class);
                let colour = t.colour.filter(|_| b.rng.random_bool(0.5));
                b.tags.push("pair=size".into());
                let phrase = match colour {
                    Some(c) => format!("{size} {c} {word}"),
                    None => format!("{size} {word}"),
                };
                (
                    t,
                    Some(twin),
                    (
                        phrase,
                        Description {
                            class: t.class,
                            colour,
                        },
                    ),
                )
            };
            let (phrase, desc) = desc;
            target_phrase = phrase;
            b.place_or("dest", dest_kind, false, 0.08)?;
            let lying = b.draw_lying(&t, Some(dest_kind));
            if lying {
                b.tags.push("pose=lying".into());
            }
            b.place_or("target", t.kind, lying, 0.12)?;
            if let Some(tw) = twin {
                let lying = b.draw_lying(&tw, None);
                b.place_or("twin", tw.kind, lying, 0.06)?;
            }
            if layout_of == "removed_target" {
                b.events.push(
                    "\n[[event]]\ntype = \"remove\"\nobject = \"target\"\nfrom = \"seen\"\nat = 0.05\n"
                        .to_string(),
                );
            } else if layout_of == "occlusion" {
                // Standing box or bin (where the layout leaves room), a forearm (whole or in
                // part), or a board.
                let draw = b.rng.random_range(0.0..1.0f64);
                if draw < 0.45 {
                    if !standing_occluder(&mut b, camera, &mut extra_objects)? {
                        board_occluder(&mut b, camera, &mut extra_objects);
                    }
                } else if draw < 0.8 {
                    let partial = b.rng.random_bool(0.5);
                    forearm_occluder(&mut b, camera, partial, &mut extra_objects);
                } else {
                    board_occluder(&mut b, camera, &mut extra_objects);
                }
            }
            if layout_of == "distractor" {
                let shadow = if b.rng.random_bool(0.5) {
                    board_occluder(&mut b, camera, &mut extra_objects)
                } else {
                    forearm_occluder(&mut b, camera, false, &mut extra_objects)
                };
                // The look-alike, in view past the occluder: half the time far from
                // the target (beyond the tracker's d_max, 0.3 m), half the time within
                // association range of its spot (0.12–0.28 m), where a tracker may take it for
                // the target.
                let target_at = b.find("target").at;
                let lying = b.draw_lying(&t, None);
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
                            && [z, 2.0 * z].iter().all(|&pz| {
                                !shadow.hides(camera, glam::Vec3::new(at[0], at[1], pz), 0.01)
                            })
                    })
                    .ok_or("no spot for the look-alike")?;
                b.put("lookalike", t.kind, at, yaw, lying);
                b.events.push(
                    "\n[[event]]\ntype = \"appear\"\nobject = \"lookalike\"\nfrom = \"seen\"\nat = 0.05\nduration = 0.3\n"
                        .to_string(),
                );
            }
            if clutter {
                b.clutter(clutter_total, &desc)?;
            } else {
                // Others: never matching the target's description.
                let n = b.rng.random_range(2..4);
                for j in 0..n {
                    let o = b.pick(&TARGETS);
                    if desc.matches(&o) || o.phrase == t.phrase {
                        continue;
                    }
                    let lying = b.draw_lying(&o, None);
                    b.place_or(&format!("other_{j}"), o.kind, lying, 0.05)?;
                }
            }
        }
        "moved_target" | "moved_reference" => {
            let class = b.pick(&PAIRS);
            let kinds: Vec<Kind> = TARGETS
                .iter()
                .copied()
                .filter(|t| t.class == class)
                .collect();
            let ka = b.pick(&kinds);
            let kb = b.pick(&kinds);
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
            if layout_of == "moved_reference" {
                b.event_tags.push(format!("landmark={lm_word}"));
            }
            b.place_or("landmark", lm_kind, false, 0.1)?;
            if !hand {
                b.place_or("dest", dest_kind, false, 0.1)?;
            }
            let final_dest = if hand { lm_kind } else { dest_kind };
            let lying_a = b.draw_lying(&ka, Some(final_dest));
            if lying_a {
                b.tags.push("pose=lying".into());
            }
            b.place_next_to("target", ka.kind, lying_a, "landmark", (0.015, 0.04))?;
            {
                let (lc, lh) = (b.find("landmark").at, b.find("landmark").half);
                let lying = b.draw_lying(&kb, None);
                let yaw = b.yaw_for(kb.kind, lying);
                let at = b
                    .spot_where(kb.kind, yaw, lying, 0.08, &[], &|_, at, half| {
                        box_gap(at, half, lc, lh) >= 0.16
                    })
                    .ok_or("no spot for the twin")?;
                b.put("twin", kb.kind, at, yaw, lying);
            }
            let desc = Description {
                class,
                colour: None,
            };
            let class_word = b.word_or_alias(class);
            let lm_phrase = b.word_or_alias(lm_word);
            target_phrase = format!("{class_word} next to the {lm_phrase}");
            if hand {
                destination = "landmark".into();
                dest_phrase = lm_phrase.into();
            }
            if layout_of == "moved_target" {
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
                for s in 1..=10 {
                    let f = s as f32 / 10.0;
                    b.reserve(
                        [
                            from[0] + f * (at[0] - from[0]),
                            from[1] + f * (at[1] - from[1]),
                        ],
                        if turn != 0.0 {
                            [swept[0].max(swept[1]); 2]
                        } else {
                            swept
                        },
                    );
                }
                b.tag_move(turn);
                b.push_move("target", at, speed, turn);
                if b.rng.random_bool(OLD_SPOT_LOOKALIKE_SHARE) {
                    // A look-alike rises right beside the spot the target left (1.5–5 cm from its
                    // old footprint), off the target's path.
                    let lying = b.draw_lying(&ka, None);
                    let lyaw = b.yaw_for(ka.kind, lying);
                    // (Clear of the target's path: the reserved footprints along it.)
                    let spot =
                        b.spot_where(ka.kind, lyaw, lying, 0.02, &["target"], &|_, p, half| {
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
            } else {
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
                    for s in 1..=10 {
                        let f = s as f32 / 10.0;
                        b.reserve(
                            [
                                from[0] + f * (to[0] - from[0]),
                                from[1] + f * (to[1] - from[1]),
                            ],
                            if turning { [r, r] } else { lh },
                        );
                    }
                    // Nothing else comes next to it there either.
                    let end = b.half(lm_kind, turn, false);
                    b.reserve(to, [end[0] + 0.08, end[1] + 0.08]);
                }
                b.tag_move(turn);
                b.push_move("landmark", to, speed, turn);
            }
            // Nothing else next to the landmark (it would change what "next to" picks).
            let (lc, lh) = (b.find("landmark").at, b.find("landmark").half);
            let others: Vec<Kind> = TARGETS
                .iter()
                .chain(&EXTRAS)
                .copied()
                .filter(|o| !desc.matches(o))
                .collect();
            let n = if clutter {
                clutter_total.saturating_sub(b.objects())
            } else {
                1
            };
            let mut misses = 0;
            let mut j = 0;
            while j < n && misses < 12 {
                let o = b.pick(&others);
                let lying = b.draw_lying(&o, None);
                let yaw = b.yaw_for(o.kind, lying);
                match b.spot_where(o.kind, yaw, lying, 0.04, &[], &|_, at, half| {
                    box_gap(at, half, lc, lh) >= 0.12
                }) {
                    Some(at) => {
                        b.put(&format!("other_{j}"), o.kind, at, yaw, lying);
                        j += 1;
                    }
                    None => misses += 1,
                }
                if !clutter {
                    break;
                }
            }
            if clutter {
                if b.objects() < 8 {
                    return Err(format!("only {} objects fit the clutter", b.objects()));
                }
                b.tags.push("clutter".into());
            }
        }
        _ => return Err(format!("unknown family `{layout_of}`")),
    }
    let wording = b.pick(&WORDINGS);
    let dest_relation = if destination == "landmark" {
        "in"
    } else {
        relation
    };
    let instruction = wording
        .replace("{t}", &target_phrase)
        .replace("{r}", dest_relation)
        .replace("{d}", &dest_phrase);
    let seen_for = 1.5 + b.rng.random_range(0.0..1.0f64);
    let mut tags = b.tags.clone();
    if !control {
        tags.extend(b.event_tags.iter().cloned());
    }
    tags.sort();
    tags.dedup();
    let mut text = format!(
        "# Generated: family {family}, seed {seed}, variant {index}.\n[scenario]\nname = \"{family}-{seed}-{index}\"\nfamily = \"{family}\"\nscene = \"@SCENE@\"\nseed = {}\ntags = [{}]\n",
        seed.wrapping_mul(1_000_003).wrapping_add(index as u64),
        tags.iter()
            .map(|t| format!("\"{t}\""))
            .collect::<Vec<_>>()
            .join(", ")
    );
    // Reserved footprints are no objects; a look-alike is brought in by an event, so a control
    // variant (no events) leaves it out.
    for p in b
        .placed
        .iter()
        .filter(|p| !(p.kind.is_empty() || control && p.name == "lookalike"))
    {
        let body = if p.kind == "hand" {
            "\nbody = \"kinematic\""
        } else {
            ""
        };
        let yaw = p.yaw;
        let rpy = if p.lying {
            format!("[0.0, 1.5708, {yaw:.3}]")
        } else {
            format!("[0.0, 0.0, {yaw:.3}]")
        };
        text.push_str(&format!(
            "\n[[object]]\nname = \"{}\"\nkind = \"{}\"\nposition = [{:.3}, {:.3}]\nrpy = {rpy}{body}\n",
            p.name, p.kind, p.at[0], p.at[1]
        ));
    }
    if !control {
        text.push_str(&extra_objects);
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

    /// A scene given by a relative path (a suite file named relative to the current directory)
    /// gives the same variant as the same scene given by its absolute path.
    #[test]
    fn a_relative_scene_path_gives_the_same_variant() {
        // Unit tests run in the crate's folder.
        let relative = Path::new("../assets/scenes/workcell.toml");
        assert!(relative.is_relative() && relative.is_file());
        let absolute = std::path::absolute(relative).unwrap();
        for family in FAMILIES {
            let r = generate(family, 5, 1, relative).unwrap_or_else(|e| panic!("{family}: {e}"));
            let a = generate(family, 5, 1, &absolute).unwrap();
            assert_eq!(r.text, a.text, "{family}");
        }
    }

    #[test]
    fn the_ci_suite_draws_every_dimension() {
        // The ci suite's seed and variant counts (assets/scenarios/ci.toml).
        let mut tags = std::collections::BTreeSet::new();
        for (family, n) in [
            ("occlusion", 16),
            ("moved_target", 16),
            ("moved_reference", 12),
            ("distractor", 16),
            ("removed_target", 10),
            ("control", 20),
        ] {
            for k in 0..n {
                let s = generate(family, 2026, k, &workcell()).unwrap();
                tags.extend(s.file.scenario.tags.clone());
            }
        }
        for t in [
            "occluder=board",
            "occluder=box",
            "occluder=forearm-full",
            "occluder=forearm-partial",
            "speed=slow",
            "speed=fast",
            "move=turn",
            "move=slide",
            "pose=lying",
            "pair=colour",
            "pair=size",
            "clutter",
            "lookalike=near",
            "lookalike=far",
            "lookalike=old-spot",
            "landmark=hand",
            "landmark=bowl",
            "landmark=tray",
            "words=alias",
        ] {
            assert!(tags.contains(t), "`{t}` not drawn; drawn: {tags:?}");
        }
    }
}
