//! The summary as Markdown (`summary.md`): the gate, then a table per measure.

use stovsg_episode::Outcome;

use crate::summary::{Cell, Summary, median_and_extreme};

/// The summary as Markdown.
pub fn markdown(s: &Summary) -> String {
    let mut out = format!(
        "# Sweep `{}`: {} episodes\n\nEncoders: text {}; image {}.\n\n",
        s.suite,
        s.episodes,
        s.text_encoders.join(", "),
        s.visual_encoders.join(", ")
    );
    let planners: Vec<&String> = s.planners.keys().collect();
    let mut families: Vec<&String> = s.families.values().flat_map(|m| m.keys()).collect();
    families.sort();
    families.dedup();
    out.push_str("Success rate (successes / episodes) by family and one-way latency.\n\n");
    let pct = |c: &Cell| format!("{:.1} % ({}/{})", 100.0 * c.rate, c.successes, c.episodes);
    table(&mut out, s, &planners, &families, &pct);
    out.push_str("\n\nOutcomes (precedence in `scenarios/episode/src/record.rs`):\n\n| planner |");
    for c in Outcome::ALL {
        out.push_str(&format!(" {} |", c.name()));
    }
    out.push_str("\n|---|");
    for _ in Outcome::ALL {
        out.push_str("---|");
    }
    out.push('\n');
    for p in &planners {
        out.push_str(&format!("| {p} |"));
        for c in Outcome::ALL {
            let n = s.planners[*p].outcomes.get(c.name()).copied().unwrap_or(0);
            out.push_str(&format!(" {n} |"));
        }
        out.push('\n');
    }
    let ratio = |a: usize, b: usize| {
        if b == 0 {
            "–".to_string()
        } else {
            format!("{:.0} % ({a}/{b})", 100.0 * a as f64 / b as f64)
        }
    };
    type Stage<'a> = (&'a str, &'a dyn Fn(&Cell) -> String);
    let error = |c: &Cell| match (c.grounding_error(0.5), c.grounding_error(0.95)) {
        (Some(m), Some(p)) => format!("{:.1} / {:.1}", 100.0 * m, 100.0 * p),
        _ => "–".into(),
    };
    let similarity = |c: &Cell| match c.mean_similarity() {
        Some(v) => format!("{v:.4} ({})", c.similarity_judged),
        None => "–".into(),
    };
    let signed = |v: &[f64]| match median_and_extreme(v) {
        Some((m, x)) => format!("{:+.0} / {:+.0}", 1000.0 * m, 1000.0 * x),
        None => "–".into(),
    };
    let alignment = |c: &Cell| signed(&c.alignment_errors);
    let tags = |c: &Cell| signed(&c.tag_errors);
    let stages: [Stage; 10] = [
        (
            "Grounding correct (the planned track is the intended instance; of the episodes with a judged plan)",
            &|c| ratio(c.grounding_correct, c.grounding_judged),
        ),
        (
            "Grounding error, median / 95th percentile (cm; planned against true centroid at execution start, correctly grounded episodes)",
            &error,
        ),
        (
            "Held (the intended object lifted clear of the table between both fingers; of the episodes that acted)",
            &|c| ratio(c.held, c.acted),
        ),
        (
            "Placed (the intended object at the destination; of the episodes that acted)",
            &|c| ratio(c.placed, c.placement_judged),
        ),
        (
            "Collateral (bodies other than the target moved beyond the tolerance or lost, summed)",
            &|c| c.collateral.to_string(),
        ),
        (
            "Subgraph recall, target (the task subgraph for the command holds the intended object; of the episodes whose operator scene held it; built whatever the planner)",
            &|c| ratio(c.target_recalled, c.recall_judged),
        ),
        (
            "Subgraph recall, destination (likewise for the destination)",
            &|c| ratio(c.destination_recalled, c.destination_judged),
        ),
        (
            "Alignment error, median / farthest from zero (ms): the capture of the frame graph the command was aligned to minus that of the frame the operator really saw (compute latency and clock error move it; 0 without either)",
            &alignment,
        ),
        (
            "Latency-tag error, median / farthest from zero (ms): the aligned frame's estimated tag minus its true latency",
            &tags,
        ),
        (
            "Plan similarity to the operator's intended plan, mean (episodes with steps): the paper's metric, one embedding per plan text, cosine at the sequence level",
            &similarity,
        ),
    ];
    for (title, value) in stages {
        out.push_str(&format!("\n{title}:\n\n"));
        table(&mut out, s, &planners, &families, value);
    }
    let mut tags: Vec<&String> = s.tags.values().flat_map(|m| m.keys()).collect();
    tags.sort();
    tags.dedup();
    if !tags.is_empty() {
        out.push_str(
            "\nBy scenario tag (what the generator drew; all families, latencies together): success, and grounding error median / 95th percentile (cm):\n\n| tag |",
        );
        for p in &planners {
            out.push_str(&format!(" {p} | {p} error |"));
        }
        out.push_str("\n|---|");
        for _ in &planners {
            out.push_str("---|---|");
        }
        out.push('\n');
        for t in tags {
            out.push_str(&format!("| {t} |"));
            for p in &planners {
                match s.tags.get(*p).and_then(|m| m.get(t)) {
                    Some(c) => out.push_str(&format!(" {} | {} |", pct(c), error(c))),
                    None => out.push_str(" – | – |"),
                }
            }
            out.push('\n');
        }
    }
    if !s.gate.is_empty() {
        out.push_str(&format!(
            "\nGate: **{}**\n\n| check | success | threshold | |\n|---|---|---|---|\n",
            if s.gate_pass { "pass" } else { "FAIL" }
        ));
        for c in &s.gate {
            out.push_str(&format!(
                "| {} | {:.1} % | {} {:.0} % | {} |\n",
                c.name,
                100.0 * c.value,
                c.op,
                100.0 * c.threshold,
                if c.pass { "pass" } else { "**fail**" }
            ));
        }
    }
    out
}

/// One Markdown table of `value` per family × latency (rows) and planner (columns), with each
/// family's and the planners' totals.
fn table(
    out: &mut String,
    s: &Summary,
    planners: &[&String],
    families: &[&String],
    value: &dyn Fn(&Cell) -> String,
) {
    out.push_str("| family | latency (s) |");
    for p in planners {
        out.push_str(&format!(" {p} |"));
    }
    out.push_str("\n|---|---|");
    for _ in planners {
        out.push_str("---|");
    }
    out.push('\n');
    let cell = |c: Option<&Cell>| c.map(value).unwrap_or_else(|| "–".into());
    for f in families {
        let mut lats: Vec<&String> = s
            .cells
            .values()
            .filter_map(|m| m.get(*f))
            .flat_map(|m| m.keys())
            .collect();
        lats.sort_by(|a, b| {
            a.parse::<f64>()
                .unwrap_or(0.0)
                .total_cmp(&b.parse::<f64>().unwrap_or(0.0))
        });
        lats.dedup();
        for l in lats {
            out.push_str(&format!("| {f} | {l} |"));
            for p in planners {
                let c = s
                    .cells
                    .get(*p)
                    .and_then(|m| m.get(*f))
                    .and_then(|m| m.get(l));
                out.push_str(&format!(" {} |", cell(c)));
            }
            out.push('\n');
        }
        out.push_str(&format!("| **{f}** | all |"));
        for p in planners {
            out.push_str(&format!(
                " **{}** |",
                cell(s.families.get(*p).and_then(|m| m.get(*f)))
            ));
        }
        out.push('\n');
    }
    out.push_str("| **all** | all |");
    for p in planners {
        out.push_str(&format!(" **{}** |", cell(s.planners.get(*p))));
    }
    out.push('\n');
}
