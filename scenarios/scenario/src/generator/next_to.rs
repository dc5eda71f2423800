//! The layout the relational families share (moved target, moved reference): "the X next to the
//! L" with two X's, the landmark L and the destination, each family's move, and objects kept
//! away from the landmark.

use rand::RngExt;

use super::builder::{Builder, Description, box_gap};
use super::kinds::{EXTRAS, Kind, PAIRS, TARGETS};
use super::{Common, NoFit, Phrases, moved_reference, moved_target};

/// Lays out a variant of `family` (`moved_target` or `moved_reference`).
pub(super) fn layout(
    family: &str,
    b: &mut Builder,
    c: &Common,
    out: &mut Phrases,
) -> Result<(), NoFit> {
    let class = b.pick(&PAIRS);
    // A turn in place is of a can lying (an elongated object seen from another side after it).
    // A push is of a block (a ball or a lying can would roll off the table).
    let class = if c.in_place {
        "can"
    } else if c.push {
        "block"
    } else {
        class
    };
    let kinds: Vec<Kind> = TARGETS
        .iter()
        .copied()
        .filter(|t| t.class == class)
        .collect();
    let ka = b.pick(&kinds);
    let kb = b.pick(&kinds);
    // The landmark: a bowl or tray (the destination is the other container), or for the
    // moved reference sometimes a hand that is also the destination.
    let hand = family == "moved_reference" && b.rng.random_bool(0.4);
    let lm_kind = if hand {
        "hand"
    } else if c.dest_kind == "tray" {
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
    if family == "moved_reference" {
        b.event_tags.push(format!("landmark={lm_word}"));
    }
    b.place_or("landmark", lm_kind, false, 0.1)?;
    if !hand {
        b.place_or("dest", c.dest_kind, false, 0.1)?;
    }
    let final_dest = if hand { lm_kind } else { c.dest_kind };
    let lying_a = c.in_place || b.draw_lying(&ka, Some(final_dest));
    if lying_a {
        b.tags.push("pose=lying".into());
    }
    if c.in_place {
        moved_target::place_for_turn(b, &ka)?;
    } else {
        b.place_next_to("target", ka.kind, lying_a, "landmark", (0.015, 0.04))?;
    }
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
    out.target = format!("{class_word} next to the {lm_phrase}");
    if hand {
        out.destination = "landmark".into();
        out.dest = lm_phrase.into();
    }
    if c.in_place {
        moved_target::turn_in_place(b, &ka)?;
    } else if c.push {
        moved_target::push(b)?;
    } else if family == "moved_target" {
        moved_target::events(b, &ka, lying_a)?;
    } else {
        moved_reference::events(b, lm_kind)?;
    }
    // Nothing else next to the landmark (it would change what "next to" picks).
    let (lc, lh) = (b.find("landmark").at, b.find("landmark").half);
    let others: Vec<Kind> = TARGETS
        .iter()
        .chain(&EXTRAS)
        .copied()
        .filter(|o| !desc.matches(o))
        .collect();
    let n = if c.clutter {
        c.clutter_total.saturating_sub(b.objects())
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
        if !c.clutter {
            break;
        }
    }
    if c.clutter {
        if b.objects() < 8 {
            return Err(NoFit(format!(
                "only {} objects fit the clutter",
                b.objects()
            )));
        }
        b.tags.push("clutter".into());
    }
    Ok(())
}
