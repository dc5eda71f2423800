//! The layout the families with one target share (occlusion, distractor, removed target, moved
//! and removed destination, out of and into reach, compound): the
//! target, maybe a same-class twin told apart by colour or size only, the destination, each
//! family's events, and objects that never match the target's description.

use rand::RngExt;

use super::builder::{Builder, Description};
use super::kinds::{ALIAS_SHARE, EXTRAS, Kind, PAIR_SHARE, SIZE_PAIRS, TARGETS, kind_of};
use super::{
    Common, NoFit, Phrases, compound, distractor, moved_destination, occlusion, out_of_reach,
    removed_destination, removed_target,
};

/// Lays out a variant of `family` (`occlusion`, `distractor`, `removed_target`,
/// `moved_destination`, `removed_destination`, `out_of_reach`, `into_reach` or `compound`).
pub(super) fn layout(
    family: &str,
    b: &mut Builder,
    c: &Common,
    out: &mut Phrases,
) -> Result<(), NoFit> {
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
    out.target = phrase;
    b.place_or("dest", c.dest_kind, false, 0.08)?;
    // A taken destination may leave one of its class but another colour behind; the instruction
    // then names the destination by its colour.
    if family == "removed_destination" && c.dest_kind != "tray" && b.rng.random_bool(0.5) {
        let (other, colour) = if c.dest_kind == "bowl_white" {
            ("bowl_green", "white")
        } else {
            ("bowl_white", "green")
        };
        b.place_or("dest_twin", other, false, 0.08)?;
        b.tags.push("dest=twin".into());
        out.dest = format!("{colour} {}", out.dest);
    }
    let lying = b.draw_lying(&t, Some(c.dest_kind));
    if lying {
        b.tags.push("pose=lying".into());
    }
    b.place_or("target", t.kind, lying, 0.12)?;
    if let Some(tw) = twin {
        let lying = b.draw_lying(&tw, None);
        b.place_or("twin", tw.kind, lying, 0.06)?;
    }
    match family {
        "removed_target" => removed_target::events(b),
        "removed_destination" => removed_destination::events(b),
        "moved_destination" => moved_destination::events(b, c.camera, c.dest_behind)?,
        "out_of_reach" => out_of_reach::events(b)?,
        "into_reach" => out_of_reach::into_reach(b)?,
        "compound" => compound::events(b, c.camera, &t, &mut out.extra_objects)?,
        "occlusion" => occlusion::events(b, c.camera, &mut out.extra_objects)?,
        "distractor" => distractor::events(b, c.camera, &t, &mut out.extra_objects)?,
        _ => {}
    }
    if c.clutter {
        b.clutter(c.clutter_total, &desc)?;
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
    Ok(())
}
