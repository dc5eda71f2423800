//! The generator's vocabulary: the object kinds it places (targets and extras), their names,
//! aliases and colours, the wordings of instructions, and the shares of each random choice.

/// A graspable object the generator uses: kind, how the operator names it, class word, another
/// name for it from the library's synonyms (one that names it alone), its colour word (blocks),
/// and the share of placements lying on its side.
#[derive(Clone, Copy)]
pub(super) struct Kind {
    pub(super) kind: &'static str,
    pub(super) phrase: &'static str,
    pub(super) class: &'static str,
    pub(super) alias: Option<&'static str>,
    pub(super) colour: Option<&'static str>,
    pub(super) lies: f64,
}

pub(super) const fn k(kind: &'static str, phrase: &'static str, class: &'static str) -> Kind {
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
pub(super) const ALIAS_SHARE: f64 = 0.3;
/// Share of distractor variants whose look-alike appears within the tracker's association range
/// of the target's spot.
pub(super) const NEAR_LOOKALIKE_SHARE: f64 = 0.5;
/// Share of moved-target variants where a look-alike rises next to the spot the target left.
pub(super) const OLD_SPOT_LOOKALIKE_SHARE: f64 = 0.3;
/// Share of single-target variants whose target has a same-class twin told apart only by colour
/// or by size (half each).
pub(super) const PAIR_SHARE: f64 = 0.35;
/// Share of variants with a cluttered table (8–15 objects in all).
pub(super) const CLUTTER_SHARE: f64 = 0.25;
/// Share of scripted moves that are slow (4–8 cm/s) rather than fast (0.25–0.6 m/s).
pub(super) const SLOW_SHARE: f64 = 0.5;
/// Share of moved-target and moved-reference moves that also turn the object (0.4–1.2 rad).
pub(super) const TURN_SHARE: f64 = 0.5;
/// Share of variants (not controls) over a link that reorders frames, and the spread of its
/// delays (s, uniform about the sweep's latency; the camera's frame period is 0.1 s).
pub(super) const REORDERING_SHARE: f64 = 0.2;
/// See [`REORDERING_SHARE`].
pub(super) const REORDERING_JITTER: (f64, f64) = (0.15, 0.4);
/// Share of variants (not controls) whose target has only just come into view when the operator
/// sees it, and how long it takes to rise into its spot (s).
pub(super) const YOUNG_SHARE: f64 = 0.15;
/// See [`YOUNG_SHARE`].
pub(super) const YOUNG_RISE: f64 = 0.15;

/// Targets: low enough not to hide each other from the camera, graspable from the top.
pub(super) const TARGETS: [Kind; 10] = [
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
pub(super) const EXTRAS: [Kind; 6] = [
    k("block_red_small", "small red block", "block").colour("red"),
    k("block_blue_small", "small blue block", "block").colour("blue"),
    k("golf_ball", "golf ball", "ball"),
    k("phone", "phone", "phone"),
    k("marker", "marker", "marker").lies(1.0),
    k("screwdriver", "screwdriver", "screwdriver").lies(1.0),
];

/// Same-class pairs told apart by size: (larger, smaller).
pub(super) const SIZE_PAIRS: [(&str, &str); 3] = [
    ("block_red", "block_red_small"),
    ("block_blue", "block_blue_small"),
    ("tennis_ball", "golf_ball"),
];

/// Objects of which the scene may hold two alike (for "the X next to the L").
pub(super) const PAIRS: [&str; 5] = ["block", "apple", "orange", "ball", "can"];

/// Class-level synonyms of the library (words that name the class alone).
pub(super) const CLASS_ALIASES: [(&str, &[&str]); 6] = [
    ("block", &["cube", "toy block"]),
    ("can", &["tin"]),
    ("bowl", &["dish", "basin"]),
    ("tray", &["platter"]),
    ("hand", &["palm"]),
    ("ball", &[]),
];

pub(super) const WORDINGS: [&str; 7] = [
    "Pick up the {t} and put it {r} the {d}",
    "Grab the {t}, then place it {r} the {d}",
    "Take the {t} and drop it {r} the {d}",
    "Put the {t} {r} the {d}",
    "Move the {t} {r} the {d}",
    "Could you grab the {t} and put it {r} the {d}, please?",
    "Please fetch the {t} and place it {r} the {d}",
];

/// Where objects may be placed (m): reachable from the top, seen by the camera.
pub(super) const X_RANGE: (f32, f32) = (0.28, 0.62);
pub(super) const Y_RANGE: (f32, f32) = (-0.30, 0.30);

pub(super) fn kind_of(name: &str) -> Kind {
    TARGETS
        .iter()
        .chain(&EXTRAS)
        .copied()
        .find(|k| k.kind == name)
        .expect("a generator kind")
}
