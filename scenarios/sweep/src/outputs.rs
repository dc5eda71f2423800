//! A sweep's output folder: the records sorted by index, the summary as Markdown and JSON, the
//! plots as SVG and PNG, and `sweep.json`.

use std::io::Write;
use std::path::Path;

use stovsg_episode::EpisodeRecord;

use crate::summary::{Summary, summarise};
use crate::{SweepInfo, markdown, svg_plot};

/// Writes `episodes.jsonl` (sorted by index), `summary.md`, `summary.json`, `plots/*.svg` (and the
/// same plots as `plots/*.png`) and `sweep.json` into `out`.
pub fn write_outputs(
    out: &Path,
    info: &SweepInfo,
    records: &mut [EpisodeRecord],
) -> std::io::Result<Summary> {
    std::fs::create_dir_all(out.join("plots"))?;
    records.sort_by_key(|r| r.index);
    // Written aside and renamed over the journal, so a kill now leaves one or the other whole.
    let tmp = out.join("episodes.jsonl.tmp");
    let mut f = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
    for r in records.iter() {
        writeln!(f, "{}", serde_json::to_string(r)?)?;
    }
    f.flush()?;
    drop(f);
    std::fs::rename(&tmp, out.join("episodes.jsonl"))?;
    let s = summarise(&info.suite, records, info.gate.as_ref());
    std::fs::write(out.join("summary.md"), markdown(&s))?;
    std::fs::write(out.join("summary.json"), serde_json::to_string_pretty(&s)?)?;
    std::fs::write(out.join("sweep.json"), serde_json::to_string_pretty(info)?)?;
    let mut families: Vec<&String> = s.families.values().flat_map(|m| m.keys()).collect();
    families.sort();
    families.dedup();
    let raster = stovsg_formats::Rasteriser::new();
    for fam in families {
        let svg = svg_plot(&s, fam);
        std::fs::write(out.join("plots").join(format!("{fam}.svg")), &svg)?;
        let png = raster.png(&svg, 2.0).map_err(std::io::Error::other)?;
        std::fs::write(out.join("plots").join(format!("{fam}.png")), png)?;
    }
    Ok(s)
}
