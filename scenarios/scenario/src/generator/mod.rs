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
//! In every family but the controls, 20 % of the variants run over a link whose delays scatter
//! uniformly over 0.15–0.4 s about the sweep's latency, more than the camera's frame period, so
//! that frames reach the operator out of order (`link=reordering`); and in 15 % the target has
//! only just come into view when the operator sees it: it rises into its spot in 0.15 s, done
//! 0.05–0.35 s before the frame the operator saw (before the oldest one a reordering link may
//! have shown; `track=young`). Both are the variant's last draws, so the rest of it is as
//! without them.
//!
//! Each variant's draws are its `tags` (`occluder=forearm-partial`, `speed=slow`, `pair=size`,
//! `clutter`, …), which sweep summaries report success by; README lists them with their shares.
//!
//! In the families with one target (occlusion, distractor, removed target) the instruction names
//! it by a synonym that names it alone (from the library: "cube", "tangerine", "scrubber", …) 30 %
//! of the time.
//! - `moved_target`: "the X next to the L"; the target is moved away from the landmark; every
//!   fourth variant instead turns a can lying next to the landmark a quarter turn where it lies
//!   (under 3 cm of travel; `turn=in-place`), so that it is seen from another side; and every
//!   fourth (offset from those) knocks a block away from the landmark with a push (1.2–1.8 m/s),
//!   after which it slides to rest where physics leaves it (`move=push`).
//! - `moved_reference`: "the X next to the L", two X's; the landmark moves next to the other one
//!   (the landmark is a bowl, a tray, or a hand that is also the destination, as in the paper's demo).
//! - `distractor`: a look-alike of the target comes into view while the target gets hidden; half
//!   the time within the tracker's association range of the target's spot (12–28 cm), half the
//!   time beyond it.
//! - `removed_target`: the target is taken away (lifted out of view) after the operator saw it and
//!   before the command arrives, with nothing of its description left; the scenario expects the
//!   planner to abstain and tell the operator.
//! - `moved_destination`: the destination slides 15–35 cm after the operator saw it; half the
//!   time it comes to rest behind the target from the camera, partly hidden by it.
//! - `removed_destination`: the destination is taken away before the command arrives; half the
//!   time (bowls) another bowl of another colour stays, and the instruction names the
//!   destination by its colour; the scenario expects the planner to abstain, `not_found`.
//! - `out_of_reach`: the target slides to a spot beyond the arm's reach (at least 0.8 m from the
//!   base), still on the table and in view; the scenario expects abstention, `cannot_reach`.
//! - `into_reach`: the mirror case: the target stands beyond the arm's reach (in view) when the
//!   operator sees it and slides into reach before the command arrives; the plan is carried out.
//! - `compound`: three changes in one flight (for long links): the target slides 12–25 cm, a board
//!   or a forearm then hides it where it rests, and a look-alike rises beside the spot it left.
//! - `control`: a variant of one of the first four with its events removed (run at zero latency).
//!
//! Where things are: `kinds.rs` the vocabulary and shares; `builder.rs` the placement helpers
//! every family shares; `occluders.rs` the occluders; `single_target.rs` the layout of the
//! one-target families and `occlusion.rs`, `distractor.rs`, `removed_target.rs`,
//! `moved_destination.rs`, `removed_destination.rs`, `out_of_reach.rs` their events; `next_to.rs` the layout of the
//! relational families and `moved_target.rs`, `moved_reference.rs` their moves. A family's draws come in a fixed order (the common ones
//! below, then its layout's, then the instruction's), so a variant is the same for a seed.

use std::path::{Path, PathBuf};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stovsg_sim::Scene;

use crate::ScenarioError;
use crate::scenario::Scenario;

mod builder;
mod compound;
mod distractor;
mod kinds;
mod moved_destination;
mod moved_reference;
mod moved_target;
mod next_to;
mod occluders;
mod occlusion;
mod out_of_reach;
mod removed_destination;
mod removed_target;
mod single_target;

use builder::Builder;
use kinds::{
    CLUTTER_SHARE, REORDERING_JITTER, REORDERING_SHARE, WORDINGS, YOUNG_RISE, YOUNG_SHARE,
};

/// The generator families.
// New families go at the end: a family's position seeds its random stream.
pub const FAMILIES: [&str; 11] = [
    "occlusion",
    "moved_target",
    "moved_reference",
    "distractor",
    "control",
    "removed_target",
    "moved_destination",
    "removed_destination",
    "out_of_reach",
    "into_reach",
    "compound",
];

/// The families whose right answer is to abstain, and the reason the abstention must give.
pub const ABSTENTION_FAMILIES: [(&str, &str); 3] = [
    ("removed_target", "not_found"),
    ("removed_destination", "not_found"),
    ("out_of_reach", "cannot_reach"),
];

/// Layout tries per variant, each with its own random stream.
const ATTEMPTS: u64 = 100;

/// Why a layout did not fit (the generator then draws again).
struct NoFit(String);

impl From<String> for NoFit {
    fn from(s: String) -> Self {
        NoFit(s)
    }
}

impl From<&str> for NoFit {
    fn from(s: &str) -> Self {
        NoFit(s.to_string())
    }
}

/// What every family's layout starts from, drawn first in this order.
struct Common {
    /// The camera's position (m).
    camera: glam::Vec3,
    /// The destination's kind.
    dest_kind: &'static str,
    /// Whether the table is cluttered, and with how many objects in all.
    clutter: bool,
    clutter_total: usize,
    /// Whether this variant's destination (in `moved_destination`) is to come to rest behind
    /// the target: every other variant, while its layout's first 15 attempts last (a spot there
    /// often does not fit the table, so the draw is not left to each attempt).
    dest_behind: bool,
    /// Whether this variant (every fourth of `moved_target`) turns a can lying next to the
    /// landmark a quarter turn where it lies, instead of moving it away; its destination is the
    /// tray, which a lying can fits.
    in_place: bool,
    /// Whether this variant (every fourth of `moved_target`, offset from the turns in place)
    /// knocks a block away from the landmark with a push instead of a scripted move: it comes to
    /// rest where physics leaves it.
    push: bool,
}

/// What a family's layout gives the scenario text.
struct Phrases {
    /// How the instruction names the target.
    target: String,
    /// The destination object's name in the scenario.
    destination: String,
    /// How the instruction names the destination.
    dest: String,
    /// Objects written after the placed ones (occluders), as TOML.
    extra_objects: String,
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
    let fail = |m: String| ScenarioError::Field {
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
    // Tries with fresh draws while a layout does not fit (a variant is the first that fits, so
    // more tries change no variant that fitted in fewer). The relational layouts fit in about one
    // try in five, so 20 tries left a few variants in a hundred without a layout.
    let mut last = String::new();
    for attempt in 0..ATTEMPTS {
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
        match layout(family, b, seed, index, attempt) {
            Ok(text) => {
                let text = text.replace(
                    "@SCENE@",
                    &scene_file.display().to_string().replace('\\', "/"),
                );
                return Scenario::from_toml(&source, &text);
            }
            Err(NoFit(e)) => {
                tracing::debug!(family, index, attempt, "layout did not fit: {e}");
                last = e
            }
        }
    }
    Err(fail(format!("could not lay out a variant: {last}")))
}
/// Lays out one attempt at variant `index` of `family` as scenario TOML (the scene as `@SCENE@`).
fn layout(
    family: &str,
    mut b: Builder,
    seed: u64,
    index: usize,
    attempt: u64,
) -> Result<String, NoFit> {
    let camera = b.scene.camera.world_from_camera.translation;
    // The family whose layout a control variant borrows.
    let (layout_of, control) = if family == "control" {
        (FAMILIES[index % 4], true)
    } else {
        (family, false)
    };
    let in_place = family == "moved_target" && index % 4 == 3;
    let dest_kind = b.pick(&["bowl_white", "bowl_green", "tray"]);
    let dest_kind = if in_place { "tray" } else { dest_kind };
    let dest_word = if dest_kind == "tray" { "tray" } else { "bowl" };
    let relation = if dest_kind == "tray" { "on" } else { "in" };
    let clutter = b.rng.random_bool(CLUTTER_SHARE);
    let clutter_total = b.rng.random_range(8..=15usize);
    let common = Common {
        camera,
        dest_kind,
        clutter,
        clutter_total,
        dest_behind: index.is_multiple_of(2) && attempt < 15,
        in_place,
        push: family == "moved_target" && index % 4 == 1,
    };
    let mut out = Phrases {
        target: String::new(),
        destination: "dest".to_string(),
        dest: b.word_or_alias(dest_word).to_string(),
        extra_objects: String::new(),
    };
    match layout_of {
        "occlusion"
        | "distractor"
        | "removed_target"
        | "moved_destination"
        | "removed_destination"
        | "out_of_reach"
        | "into_reach"
        | "compound" => single_target::layout(layout_of, &mut b, &common, &mut out)?,
        "moved_target" | "moved_reference" => {
            next_to::layout(layout_of, &mut b, &common, &mut out)?
        }
        _ => return Err(NoFit(format!("unknown family `{layout_of}`"))),
    }
    Ok(write(&mut b, &out, family, control, relation, seed, index))
}

/// The variant's scenario TOML: header and tags, the placed objects, the events (not in a control
/// variant) and the operator, after the instruction's wording and timing are drawn.
fn write(
    b: &mut Builder,
    out: &Phrases,
    family: &str,
    control: bool,
    relation: &str,
    seed: u64,
    index: usize,
) -> String {
    let (target_phrase, destination, dest_phrase, extra_objects) =
        (&out.target, &out.destination, &out.dest, &out.extra_objects);
    let wording = b.pick(&WORDINGS);
    let dest_relation = if destination == "landmark" {
        "in"
    } else {
        relation
    };
    let instruction = wording
        .replace("{t}", target_phrase)
        .replace("{r}", dest_relation)
        .replace("{d}", dest_phrase);
    let seen_for = 1.5 + b.rng.random_range(0.0..1.0f64);
    // The last draw of a variant, so that the rest of it is the same with or without it: a link
    // whose delays scatter by more than the camera's frame period, so frames reach the operator
    // out of order (the sweep's latency is its mean).
    let reordering = (!control && b.rng.random_bool(REORDERING_SHARE))
        .then(|| b.rng.random_range(REORDERING_JITTER.0..REORDERING_JITTER.1));
    // ... then a target that has only just come into view when the operator sees it (a young
    // track, a few frames old): it rises into its spot, done 0.05–0.35 s before that frame (the
    // `seen` anchor is the newest frame the link can have brought; over a reordering link the
    // operator's frame may be older by the delays' spread, so the rise is done that much
    // earlier: the operator saw the target). Not a pushed one: a body that physics moves is not
    // scripted to rise.
    let pushed = b.event_tags.iter().any(|t| t == "move=push");
    let young = (!control && !pushed && b.rng.random_bool(YOUNG_SHARE))
        .then(|| -b.rng.random_range(0.2..0.5f64) - reordering.unwrap_or(0.0));
    let mut tags = b.tags.clone();
    if !control {
        tags.extend(b.event_tags.iter().cloned());
    }
    if reordering.is_some() {
        tags.push("link=reordering".into());
    }
    if young.is_some() {
        tags.push("track=young".into());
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
        text.push_str(extra_objects);
        for e in &b.events {
            text.push_str(e);
        }
    }
    if let Some(at) = young {
        text.push_str(&format!(
            "\n[[event]]\ntype = \"appear\"\nobject = \"target\"\nfrom = \"seen\"\nat = {at:.3}\nduration = {YOUNG_RISE}\n"
        ));
    }
    if let Some(j) = reordering {
        text.push_str(&format!("\n[link]\njitter = {j:.3}\n"));
    }
    text.push_str(&format!(
        "\n[operator]\ninstruction = \"{instruction}\"\nseen_for = {seen_for:.3}\ntarget = \"target\"\ndestination = \"{destination}\"\nrelation = \"{}\"\n{}",
        if dest_relation == "on" { "on" } else { "in" },
        match ABSTENTION_FAMILIES.iter().find(|(f, _)| *f == family) {
            Some((_, reason)) => format!("expect = \"abstain\"\nreason = \"{reason}\"\n"),
            None => String::new(),
        }
    ));
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The scenario's object `name`.
    fn object<'a>(s: &'a Scenario, name: &str) -> &'a crate::scenario::ObjectSpec {
        s.file
            .object
            .iter()
            .find(|o| o.name.get_ref() == name)
            .unwrap_or_else(|| panic!("no object `{name}`"))
    }

    fn workcell() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/workcell.toml")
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

    /// Every family lays out every variant of other seeds than the suites' (a user sweeps
    /// their own): a layout that fits in one try of five still fits within [`ATTEMPTS`].
    #[test]
    fn every_family_lays_out_the_variants_of_other_seeds() {
        for family in FAMILIES {
            for seed in 1..=12 {
                for k in 0..12 {
                    if let Err(e) = generate(family, seed, k, &workcell()) {
                        panic!("{family} seed {seed} #{k}: {e}");
                    }
                }
            }
        }
    }

    /// The abstention families expect the reason they are about; out of reach is beyond the arm
    /// (0.8 m from its base) and in front of the camera; a destination behind the target is
    /// farther from the camera than the target, near the sight line through it.
    #[test]
    fn the_new_families_draw_what_they_say() {
        for (family, reason) in ABSTENTION_FAMILIES {
            for k in 0..4 {
                let s = generate(family, 7, k, &workcell()).unwrap();
                let op = &s.file.operator;
                assert_eq!(op.expect, crate::Expect::Abstain, "{family} #{k}");
                assert_eq!(op.reason.as_ref().map(|r| r.get_ref().name()), Some(reason));
            }
        }
        let end = |s: &Scenario, object: &str| -> [f32; 2] {
            let e = s
                .file
                .event
                .iter()
                .find(|e| e.object.get_ref() == object && e.kind == crate::EventKind::Move)
                .expect("a move");
            let p = e.path.as_ref().unwrap().get_ref().last().unwrap().clone();
            [p[0], p[1]]
        };
        for k in 0..8 {
            let s = generate("out_of_reach", 7, k, &workcell()).unwrap();
            let [x, y] = end(&s, "target");
            assert!(x.hypot(y) >= 0.8, "#{k}: ({x}, {y})");
        }
        // Into reach: out of reach when seen, in reach (the layout's table range) after.
        for k in 0..8 {
            let s = generate("into_reach", 7, k, &workcell()).unwrap();
            assert_eq!(s.file.operator.expect, crate::Expect::Act, "#{k}");
            let o = object(&s, "target");
            let p = o.position.get_ref();
            assert!(p[0].hypot(p[1]) >= 0.8, "#{k}: starts at {p:?}");
            let [x, y] = end(&s, "target");
            assert!(x.hypot(y) <= 0.7, "#{k}: ends at ({x}, {y})");
        }
        let camera = Scene::load(&workcell())
            .unwrap()
            .camera
            .world_from_camera
            .translation;
        let cam = glam::Vec2::new(camera.x, camera.y);
        let mut behind = 0;
        for k in 0..8 {
            let s = generate("moved_destination", 7, k, &workcell()).unwrap();
            if !s.file.scenario.tags.iter().any(|t| t == "hidden=target") {
                continue;
            }
            behind += 1;
            let d = glam::Vec2::from(end(&s, "dest"));
            let o = object(&s, "target");
            let t = glam::Vec2::new(o.position.get_ref()[0], o.position.get_ref()[1]);
            let u = (d - cam).normalize();
            assert!(
                (t - cam).dot(u) < (d - cam).length(),
                "#{k}: the target nearer the camera"
            );
            assert!(
                ((t - cam) - u * (t - cam).dot(u)).length() < 0.05,
                "#{k}: near the sight line"
            );
        }
        assert!(behind >= 3, "{behind} of 8 behind the target");
    }

    /// The dimensions drawn on top of the families: a push of a block away from its landmark
    /// (no scripted move of it), a quarter turn in place of a lying can (under 3 cm of travel),
    /// a young target (rising into its spot just before the operator's frame), a reordering link
    /// (jitter above the 0.1 s frame period), and the compound family's three changes, the
    /// occluder and the look-alike after the target's slide.
    #[test]
    fn the_added_dimensions_draw_what_they_say() {
        use crate::EventKind;
        let events = |s: &Scenario, object: &str, kind: EventKind| {
            s.file
                .event
                .iter()
                .filter(|e| e.object.get_ref() == object && e.kind == kind)
                .count()
        };
        let has = |s: &Scenario, tag: &str| s.file.scenario.tags.iter().any(|t| t == tag);
        let (mut pushes, mut turns, mut young, mut reordering) = (0, 0, 0, 0);
        for k in 0..24 {
            let s = generate("moved_target", 11, k, &workcell()).unwrap();
            if has(&s, "move=push") {
                pushes += 1;
                assert_eq!(k % 4, 1, "#{k}");
                assert_eq!(events(&s, "target", EventKind::Push), 1, "#{k}");
                assert_eq!(events(&s, "target", EventKind::Move), 0, "#{k}");
                let t = object(&s, "target");
                assert!(t.kind.get_ref().starts_with("block"), "#{k}");
            }
            if has(&s, "turn=in-place") {
                turns += 1;
                let e = s
                    .file
                    .event
                    .iter()
                    .find(|e| e.kind == EventKind::Move)
                    .unwrap();
                let turn = *e.turn.as_ref().unwrap().get_ref();
                assert!(
                    (turn.abs() - std::f32::consts::FRAC_PI_2).abs() <= 0.25,
                    "#{k}"
                );
                let t = object(&s, "target");
                let (p, q) = (t.position.get_ref(), &e.path.as_ref().unwrap().get_ref()[0]);
                assert!((p[0] - q[0]).hypot(p[1] - q[1]) <= 0.03 + 1e-3, "#{k}");
            }
        }
        assert_eq!((pushes, turns), (6, 6));
        for family in [
            "occlusion",
            "distractor",
            "moved_reference",
            "removed_target",
        ] {
            for k in 0..20 {
                let s = generate(family, 11, k, &workcell()).unwrap();
                if has(&s, "track=young") {
                    young += 1;
                    let e = s
                        .file
                        .event
                        .iter()
                        .find(|e| e.kind == EventKind::Appear && e.object.get_ref() == "target")
                        .expect("the target rises");
                    let end = e.at.get_ref() + e.duration.as_ref().unwrap().get_ref();
                    let spread = s.file.link.jitter;
                    assert!(
                        (-0.5 - spread..-spread).contains(&end),
                        "{family} #{k}: done {end} s after, spread {spread} s"
                    );
                }
                if has(&s, "link=reordering") {
                    reordering += 1;
                    assert!(s.file.link.jitter > 0.1, "{family} #{k}");
                } else {
                    assert_eq!(s.file.link.jitter, 0.0, "{family} #{k}");
                }
            }
        }
        assert!(
            young >= 5 && reordering >= 8,
            "{young} young, {reordering} reordering of 80"
        );
        for k in 0..6 {
            let s = generate("compound", 11, k, &workcell()).unwrap();
            let slide = &s.file.event[0];
            assert_eq!(slide.kind, EventKind::Move);
            let later: Vec<f64> = s.file.event[1..]
                .iter()
                .filter(|e| matches!(e.kind, EventKind::Occlude | EventKind::Appear))
                .filter(|e| e.object.get_ref() != "target")
                .map(|e| *e.at.get_ref())
                .collect();
            assert_eq!(later.len(), 2, "#{k}: an occluder and a look-alike");
            assert!(
                later.iter().all(|at| *at > 0.05 + 0.12 / 0.6),
                "#{k}: {later:?}"
            );
        }
    }

    /// A scene given by a relative path (a suite file named relative to the current directory)
    /// gives the same variant as the same scene given by its absolute path.
    #[test]
    fn a_relative_scene_path_gives_the_same_variant() {
        // Unit tests run in the crate's folder.
        let relative = Path::new("../../assets/scenes/workcell.toml");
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
            ("moved_destination", 10),
            ("removed_destination", 10),
            ("out_of_reach", 10),
            ("into_reach", 10),
            ("compound", 10),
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
            "hidden=target",
            "hidden=none",
            "dest=twin",
            "turn=in-place",
            "link=reordering",
            "track=young",
            "move=push",
            "compound",
        ] {
            assert!(tags.contains(t), "`{t}` not drawn; drawn: {tags:?}");
        }
    }
}
