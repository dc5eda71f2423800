//! `bench graph` and `bench encoders`: perception's figures.

use std::path::{Path, PathBuf};

use anyhow::Result;

use crate::cli::Globals;
use crate::cli::common::assets_root;

/// Graph update, lifting and assignment times.
pub(super) fn graph(scene: &Path, json: bool) -> Result<()> {
    let b = stovsg_bench::graph_bench(scene)?;
    if json {
        outln!("{}", serde_json::to_string(&b)?);
    } else {
        outln!(
            "graph update ({} objects): {:.3} ms; lifting a 640x480 frame ({} masks): {:.3} ms ({:.3} ms without the depth filter); 100x100 assignment: {:.0} µs",
            b.objects,
            b.update_ms,
            b.lifted_masks,
            b.lift_frame_ms,
            b.lift_frame_unfiltered_ms,
            b.assignment_100_us
        );
    }
    Ok(())
}

pub(super) fn encoders(scene: PathBuf, json: bool, g: &Globals) -> Result<()> {
    let clip = match &g.clip {
        Some(_) => Some(g.encoders()?.visual),
        None => None,
    };
    let library = assets_root()?.join("objects/everyday.toml");
    let stovsg_bench::encoders::EncodersBench {
        text,
        classes,
        visual,
    } = stovsg_bench::encoders::run(&library, &scene, clip.as_deref())?;
    if json {
        outln!(
            "{}",
            serde_json::json!({"text": text, "classes": classes, "visual": visual})
        );
        return Ok(());
    }
    for c in &classes {
        outln!(
            "{}: class matching at floor {:.2}, margin {:.2}: {} of {} absent referents matched another label (highest similarity {:.2}); {} of {} paraphrases missed (lowest similarity to their label {:.2})",
            c.encoder,
            c.floor,
            c.margin,
            c.false_matches,
            c.absent.len(),
            c.absent_max,
            c.misses,
            c.paraphrases.len(),
            c.paraphrase_min
        );
        for (q, best, s, d) in c.absent.iter().filter(|a| a.2 >= c.floor - 0.1) {
            outln!("  absent {q:?}: closest `{best}` {s:.2} -> {d}");
        }
        for (q, want, best, s, d) in &c.paraphrases {
            outln!("  {q:?} ({want}): {s:.2}, best `{best}` -> {d}");
        }
    }
    for r in &text {
        outln!(
            "{} ({} d): {:.3} ms per new label, {:.2} µs cached; {} of {} queries rank the intended label first (mean rank {:.2})",
            r.encoder,
            r.dim,
            r.label_ms,
            r.cached_label_us,
            r.top1,
            r.queries.len(),
            r.mean_rank
        );
        for q in &r.queries {
            let top: Vec<String> = q.top.iter().map(|(l, s)| format!("{l} {s:.2}")).collect();
            outln!(
                "  {:34} -> {:7} rank {:2}   top: {}",
                format!("{:?}", q.query),
                q.intended,
                q.rank,
                top.join(", ")
            );
        }
    }
    for r in &visual {
        outln!(
            "{}: {:.3} ms per mask ({} masks)",
            r.encoder,
            r.mask_ms,
            r.masks
        );
    }
    Ok(())
}
