//! Sweeps: a suite's episodes run in parallel (rayon), written as JSON lines, summarised by
//! family × latency × planner (Markdown, JSON, SVG plots) and checked against the suite's gate.
//! `--shard i/n` runs every n-th episode so one sweep can be spread over machines; `merge`
//! combines the shards' folders into one summary.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::episode::{EpisodeOutcome, EpisodeSpec, run_episode};
use crate::metrics::{EpisodeRecord, Outcome, Profile};
use crate::suite::{Gate, Suite};

/// One shard of a sweep: episodes with `index % count == index_of_shard`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard (0-based).
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// Parses `i/n` (0 ≤ i < n).
    pub fn parse(s: &str) -> Result<Shard, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("shard `{s}`: expected i/n, e.g. 0/4"))?;
        let (index, count): (usize, usize) = (
            i.trim()
                .parse()
                .map_err(|_| format!("shard `{s}`: `{i}` is not a number"))?,
            n.trim()
                .parse()
                .map_err(|_| format!("shard `{s}`: `{n}` is not a number"))?,
        );
        if count == 0 || index >= count {
            return Err(format!("shard `{s}`: need 0 ≤ i < n"));
        }
        Ok(Shard { index, count })
    }

    /// The whole sweep.
    pub fn all() -> Shard {
        Shard { index: 0, count: 1 }
    }
}

/// What a sweep folder says about itself (`sweep.json`), so shards can be merged.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepInfo {
    /// Suite name.
    pub suite: String,
    /// Episodes in the whole suite.
    pub total_episodes: usize,
    /// This folder's shard.
    pub shard: Shard,
    /// The gate.
    pub gate: Option<Gate>,
    /// A hash of every episode's key, seed and latency: folders with different ones are not
    /// shards (or parts) of one sweep.
    #[serde(default)]
    pub fingerprint: String,
    /// The command line that ran the sweep (after the program name), for `--resume`.
    #[serde(default)]
    pub command: Vec<String>,
}

/// The fingerprint of a suite's episodes (see [`SweepInfo::fingerprint`]).
pub fn fingerprint(episodes: &[EpisodeSpec]) -> String {
    let mut h = crc32fast::Hasher::new();
    for e in episodes {
        h.update(
            format!(
                "{}|{:?}|{:?}\n",
                crate::journal::episode_key(e),
                e.seed,
                e.latency
            )
            .as_bytes(),
        );
    }
    format!("{}-{:08x}", episodes.len(), h.finalize())
}

/// Success and per-stage counts of one group.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Episodes.
    pub episodes: usize,
    /// Successes (`success` or `abstained_correctly`).
    pub successes: usize,
    /// Success rate.
    pub rate: f64,
    /// Episodes by outcome.
    pub outcomes: BTreeMap<String, usize>,
    /// Episodes whose planner abstained.
    pub abstained: usize,
    /// Episodes whose planned track could be judged against the intended instance.
    pub grounding_judged: usize,
    /// Of those, grounded on the intended instance.
    pub grounding_correct: usize,
    /// Episodes whose plan ran on the arm.
    pub acted: usize,
    /// Of those, the intended object was held (lifted clear of the table between both fingers).
    pub held: usize,
    /// Of those with a destination, the intended object ended there.
    pub placed: usize,
    /// Acted episodes with a destination to judge.
    pub placement_judged: usize,
    /// Bodies moved or lost as collateral, summed over the episodes.
    pub collateral: usize,
    /// Grounding centroid errors (m) of the episodes grounded on the intended instance, sorted.
    #[serde(default)]
    pub grounding_errors: Vec<f64>,
    /// Episodes whose operator scene held the intended target (see
    /// [`crate::metrics::SubgraphRecall`]).
    #[serde(default)]
    pub recall_judged: usize,
    /// Of those, the target was in the task subgraph.
    #[serde(default)]
    pub target_recalled: usize,
    /// Episodes whose operator scene held the intended destination.
    #[serde(default)]
    pub destination_judged: usize,
    /// Of those, the destination was in the task subgraph.
    #[serde(default)]
    pub destination_recalled: usize,
    /// Episodes with a plan similarity (those whose planner gave steps).
    #[serde(default)]
    pub similarity_judged: usize,
    /// The sum of their plan similarities.
    #[serde(default)]
    pub similarity_sum: f64,
    /// Alignment errors (s), sorted: the capture of the frame the planner aligned the command to
    /// minus that of the frame the operator really saw.
    #[serde(default)]
    pub alignment_errors: Vec<f64>,
    /// Latency-tag errors (s), sorted: the aligned frame's tag minus its true latency.
    #[serde(default)]
    pub tag_errors: Vec<f64>,
}

fn insert_sorted(v: &mut Vec<f64>, x: f64) {
    let at = v.partition_point(|y| *y <= x);
    v.insert(at, x);
}

/// The median and the value farthest from zero of sorted values.
fn median_and_extreme(v: &[f64]) -> Option<(f64, f64)> {
    let (first, last) = (v.first()?, v.last()?);
    let extreme = if first.abs() > last.abs() {
        *first
    } else {
        *last
    };
    Some((v[v.len() / 2], extreme))
}

impl Cell {
    /// The share of judged episodes whose task subgraph held the target (`None` if none judged).
    pub fn target_recall(&self) -> Option<f64> {
        (self.recall_judged > 0).then(|| self.target_recalled as f64 / self.recall_judged as f64)
    }

    /// The share of judged episodes whose task subgraph held the destination.
    pub fn destination_recall(&self) -> Option<f64> {
        (self.destination_judged > 0)
            .then(|| self.destination_recalled as f64 / self.destination_judged as f64)
    }

    /// The mean plan similarity of the episodes whose planner gave steps.
    pub fn mean_similarity(&self) -> Option<f64> {
        (self.similarity_judged > 0).then(|| self.similarity_sum / self.similarity_judged as f64)
    }

    /// The `q`-quantile (0..=1, nearest rank) of the grounding errors, if any.
    pub fn grounding_error(&self, q: f64) -> Option<f64> {
        let e = &self.grounding_errors;
        (!e.is_empty()).then(|| e[((e.len() - 1) as f64 * q).round() as usize])
    }

    fn add(&mut self, r: &EpisodeRecord) {
        let m = &r.metrics;
        self.episodes += 1;
        if m.success {
            self.successes += 1;
        }
        *self.outcomes.entry(m.outcome.name().into()).or_default() += 1;
        self.abstained += m.abstained.is_some() as usize;
        if let Some(c) = m.grounding.correct {
            self.grounding_judged += 1;
            self.grounding_correct += c as usize;
            if let (true, Some(e)) = (c, m.grounding.error_m) {
                let at = self.grounding_errors.partition_point(|x| *x <= e);
                self.grounding_errors.insert(at, e);
            }
        }
        if m.timings.execution_start.is_some() {
            self.acted += 1;
            self.held +=
                (m.grasp.held && m.grasp.instance.as_deref() == Some(&m.intended)) as usize;
            if let Some(ok) = m.placement.ok {
                self.placement_judged += 1;
                self.placed += ok as usize;
            }
        }
        self.collateral += m.collateral.len();
        if let Some(t) = m.subgraph.target {
            self.recall_judged += 1;
            self.target_recalled += t as usize;
        }
        if let (Some(a), Some(b)) = (m.timings.seen_capture, m.timings.operator_capture) {
            insert_sorted(&mut self.alignment_errors, a - b);
        }
        if let Some(e) = m.clock.latency_error {
            insert_sorted(&mut self.tag_errors, e);
        }
        if let Some(p) = m.plan_similarity {
            self.similarity_judged += 1;
            self.similarity_sum += p;
        }
        if let Some(d) = m.subgraph.destination {
            self.destination_judged += 1;
            self.destination_recalled += d as usize;
        }
        self.rate = self.successes as f64 / self.episodes as f64;
    }
}

/// One gate check.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// What is checked.
    pub name: String,
    /// Measured success rate.
    pub value: f64,
    /// `>=` or `<=`.
    pub op: String,
    /// Threshold.
    pub threshold: f64,
    /// Whether it holds.
    pub pass: bool,
}

/// The summary of a sweep.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Suite.
    pub suite: String,
    /// Episodes summarised.
    pub episodes: usize,
    /// The text encoders the episodes used (one, unless shards ran with different models).
    pub text_encoders: Vec<String>,
    /// The image encoders the episodes used.
    pub visual_encoders: Vec<String>,
    /// By planner → family → latency (formatted, s).
    pub cells: BTreeMap<String, BTreeMap<String, BTreeMap<String, Cell>>>,
    /// By planner → family.
    pub families: BTreeMap<String, BTreeMap<String, Cell>>,
    /// By planner.
    pub planners: BTreeMap<String, Cell>,
    /// By planner → scenario tag (what the generator drew: `occluder=forearm`, `speed=slow`, …).
    #[serde(default)]
    pub tags: BTreeMap<String, BTreeMap<String, Cell>>,
    /// Gate checks (empty without a gate).
    pub gate: Vec<Check>,
    /// Whether every check holds.
    pub gate_pass: bool,
}

fn latency_key(l: f64) -> String {
    format!("{l:.2}")
}

/// Summarises records.
pub fn summarise(suite: &str, records: &[EpisodeRecord], gate: Option<&Gate>) -> Summary {
    let mut s = Summary {
        suite: suite.into(),
        episodes: records.len(),
        ..Default::default()
    };
    for r in records {
        for (list, name) in [
            (&mut s.text_encoders, &r.config.text_encoder),
            (&mut s.visual_encoders, &r.config.visual_encoder),
        ] {
            if !list.contains(name) {
                list.push(name.clone());
            }
        }
    }
    for r in records {
        let (p, f) = (&r.config.planner, &r.config.group());
        s.cells
            .entry(p.clone())
            .or_default()
            .entry(f.clone())
            .or_default()
            .entry(latency_key(r.config.latency))
            .or_default()
            .add(r);
        s.families
            .entry(p.clone())
            .or_default()
            .entry(f.clone())
            .or_default()
            .add(r);
        s.planners.entry(p.clone()).or_default().add(r);
        for t in &r.config.tags {
            s.tags
                .entry(p.clone())
                .or_default()
                .entry(t.clone())
                .or_default()
                .add(r);
        }
    }
    if let Some(g) = gate {
        let rate = |planner: &str, families: &[String]| {
            let mut c = Cell::default();
            for r in records {
                if r.config.planner == planner
                    && r.config.axis.is_none()
                    && families.contains(&r.config.family)
                {
                    c.add(r);
                }
            }
            c
        };
        let mut check = |name: String, c: &Cell, op: &str, threshold: f64| {
            let pass = c.episodes > 0
                && if op == ">=" {
                    c.rate >= threshold
                } else {
                    c.rate <= threshold
                };
            s.gate.push(Check {
                name: format!("{name} ({}/{})", c.successes, c.episodes),
                value: c.rate,
                op: op.into(),
                threshold,
                pass,
            });
        };
        check(
            "grounded, adversarial families overall".into(),
            &rate("grounded", &g.adversarial),
            ">=",
            g.aware_min_overall,
        );
        for f in &g.adversarial {
            check(
                format!("grounded, {f}"),
                &rate("grounded", std::slice::from_ref(f)),
                ">=",
                g.aware_min_family,
            );
        }
        for f in &g.adversarial {
            check(
                format!("naive, {f}"),
                &rate("naive", std::slice::from_ref(f)),
                "<=",
                g.naive_max_adversarial,
            );
        }
        // Where the right answer is to refuse, the latency-aware planner must abstain; a naive
        // planner that cannot see the referent abstains too, so it has no ceiling there.
        for f in &g.abstention {
            check(
                format!("grounded, {f} (abstained correctly)"),
                &rate("grounded", std::slice::from_ref(f)),
                ">=",
                g.aware_min_family,
            );
        }
        if let Some(min) = g.subgraph_min_family {
            for f in g.adversarial.iter().chain(&g.abstention) {
                check(
                    format!("subgraph, {f}"),
                    &rate("subgraph", std::slice::from_ref(f)),
                    ">=",
                    min,
                );
            }
        }
        let mut controlled = vec!["grounded", "naive"];
        if g.subgraph_min_family.is_some() {
            controlled.push("subgraph");
        }
        for p in controlled {
            check(
                format!("{p}, control"),
                &rate(p, &g.control),
                ">=",
                g.control_min,
            );
        }
        if let Some(min) = g.subgraph_recall_min {
            // Built in every episode alike; counted once, in the subgraph planner's episodes.
            let (mut judged, mut recalled) = (0, 0);
            for r in records.iter().filter(|r| {
                r.config.planner == "subgraph"
                    && r.config.axis.is_none()
                    && g.adversarial.contains(&r.config.family)
            }) {
                if let Some(t) = r.metrics.subgraph.target {
                    judged += 1;
                    recalled += t as usize;
                }
            }
            let c = Cell {
                episodes: judged,
                successes: recalled,
                rate: if judged > 0 {
                    recalled as f64 / judged as f64
                } else {
                    0.0
                },
                ..Default::default()
            };
            check(
                "subgraph recall of the target, adversarial families (subgraph episodes)".into(),
                &c,
                ">=",
                min,
            );
        }
        s.gate_pass = s.gate.iter().all(|c| c.pass);
    } else {
        s.gate_pass = true;
    }
    s
}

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
    out.push_str("\n\nOutcomes (precedence in `scenarios/src/metrics.rs`):\n\n| planner |");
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

/// An SVG plot of success rate against latency, one line per planner, for one family.
pub fn svg_plot(s: &Summary, family: &str) -> String {
    let (w, h, left, bottom, top, right) = (480.0, 320.0, 56.0, 44.0, 30.0, 110.0);
    let (pw, ph) = (w - left - right, h - top - bottom);
    let mut lats: Vec<f64> = s
        .cells
        .values()
        .filter_map(|m| m.get(family))
        .flat_map(|m| m.keys())
        .filter_map(|k| k.parse().ok())
        .collect();
    lats.sort_by(f64::total_cmp);
    lats.dedup();
    let (lo, hi) = (
        lats.first().copied().unwrap_or(0.0),
        lats.last().copied().unwrap_or(1.0),
    );
    // Latencies spread over decades: a log axis when they start above zero.
    let log = lo > 0.0 && hi / lo > 4.0;
    let fx = |l: f64| {
        let t = if hi == lo {
            0.5
        } else if log {
            (l.ln() - lo.ln()) / (hi.ln() - lo.ln())
        } else {
            (l - lo) / (hi - lo)
        };
        left + t * pw
    };
    let fy = |r: f64| top + (1.0 - r) * ph;
    let mut out = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n\
         <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n\
         <text x=\"{}\" y=\"18\" text-anchor=\"middle\" font-size=\"14\">{family}: success vs latency</text>\n",
        left + pw / 2.0
    );
    out.push_str(&format!(
        "<rect x=\"{left}\" y=\"{top}\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"#444\"/>\n"
    ));
    for k in 0..=4 {
        let r = k as f64 / 4.0;
        out.push_str(&format!(
            "<line x1=\"{left}\" x2=\"{}\" y1=\"{y}\" y2=\"{y}\" stroke=\"#ddd\"/><text x=\"{}\" y=\"{}\" text-anchor=\"end\">{:.0} %</text>\n",
            left + pw,
            left - 6.0,
            fy(r) + 4.0,
            100.0 * r,
            y = fy(r)
        ));
    }
    for l in &lats {
        out.push_str(&format!(
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{l}</text>\n",
            fx(*l),
            top + ph + 16.0
        ));
    }
    out.push_str(&format!(
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">one-way latency (s){}</text>\n",
        left + pw / 2.0,
        h - 8.0,
        if log { ", log scale" } else { "" }
    ));
    let colours = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"];
    for (k, (p, fams)) in s.cells.iter().enumerate() {
        let Some(m) = fams.get(family) else { continue };
        let mut pts: Vec<(f64, f64)> = m
            .iter()
            .filter_map(|(l, c)| l.parse::<f64>().ok().map(|l| (l, c.rate)))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let colour = colours[k % colours.len()];
        let path: Vec<String> = pts
            .iter()
            .map(|(l, r)| format!("{:.1},{:.1}", fx(*l), fy(*r)))
            .collect();
        out.push_str(&format!(
            "<polyline fill=\"none\" stroke=\"{colour}\" stroke-width=\"2\" points=\"{}\"/>\n",
            path.join(" ")
        ));
        for (l, r) in &pts {
            out.push_str(&format!(
                "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"{colour}\"/>\n",
                fx(*l),
                fy(*r)
            ));
        }
        let ly = top + 14.0 + 18.0 * k as f64;
        out.push_str(&format!(
            "<line x1=\"{}\" x2=\"{}\" y1=\"{ly}\" y2=\"{ly}\" stroke=\"{colour}\" stroke-width=\"2\"/><text x=\"{}\" y=\"{}\">{p}</text>\n",
            left + pw + 10.0,
            left + pw + 30.0,
            left + pw + 36.0,
            ly + 4.0
        ));
    }
    out.push_str("</svg>\n");
    out
}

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
    let raster = crate::raster::Rasteriser::new();
    for fam in families {
        let svg = svg_plot(&s, fam);
        std::fs::write(out.join("plots").join(format!("{fam}.svg")), &svg)?;
        let png = raster.png(&svg, 2.0).map_err(std::io::Error::other)?;
        std::fs::write(out.join("plots").join(format!("{fam}.png")), png)?;
    }
    Ok(s)
}

/// Runs the shard's episodes of `suite` on `jobs` threads, calling `progress` after each.
pub fn run(
    suite: &Suite,
    shard: Shard,
    jobs: usize,
    progress: &(dyn Fn(&EpisodeOutcome) + Sync),
) -> Result<(Vec<EpisodeRecord>, Profile), rayon::ThreadPoolBuildError> {
    run_except(suite, shard, jobs, &Default::default(), progress)
}

/// [`run`], leaving out the episodes whose index is in `done` (already recorded).
pub fn run_except(
    suite: &Suite,
    shard: Shard,
    jobs: usize,
    done: &std::collections::HashSet<usize>,
    progress: &(dyn Fn(&EpisodeOutcome) + Sync),
) -> Result<(Vec<EpisodeRecord>, Profile), rayon::ThreadPoolBuildError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()?;
    let mine: Vec<_> = suite
        .episodes
        .iter()
        .filter(|e| e.index % shard.count == shard.index && !done.contains(&e.index))
        .collect();
    let outcomes: Vec<EpisodeOutcome> = pool.install(|| {
        mine.par_iter()
            .map(|e| {
                let o = run_episode(e);
                progress(&o);
                o
            })
            .collect()
    });
    // Each worker's renderer goes now, not in a thread-local destructor racing the process's exit.
    pool.broadcast(|_| crate::episode::release_renderer());
    let mut total = Profile::default();
    for o in &outcomes {
        total.add(&o.profile);
    }
    Ok((outcomes.into_iter().map(|o| o.record).collect(), total))
}

/// Why shards could not be merged.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    /// A file could not be read or parsed.
    #[error("{file}: {message}")]
    File {
        /// File.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The folders are not shards of one sweep.
    #[error("{0}")]
    Mismatch(String),
}

/// Reads shard folders and returns their info (shared) and all records.
pub fn read_shards(dirs: &[PathBuf]) -> Result<(SweepInfo, Vec<EpisodeRecord>), MergeError> {
    let mut info: Option<SweepInfo> = None;
    let mut records: BTreeMap<usize, EpisodeRecord> = BTreeMap::new();
    for d in dirs {
        let f = d.join("sweep.json");
        let text = std::fs::read_to_string(&f).map_err(|e| MergeError::File {
            file: f.clone(),
            message: e.to_string(),
        })?;
        let i: SweepInfo = serde_json::from_str(&text).map_err(|e| MergeError::File {
            file: f.clone(),
            message: e.to_string(),
        })?;
        if let Some(first) = &info
            && !first.fingerprint.is_empty()
            && !i.fingerprint.is_empty()
            && first.fingerprint != i.fingerprint
        {
            return Err(MergeError::Mismatch(format!(
                "{} is a shard of another sweep of `{}`: its episodes (scenarios, planners, \
                 seeds, latencies) differ, fingerprint {} against {}",
                d.display(),
                i.suite,
                i.fingerprint,
                first.fingerprint
            )));
        }
        if let Some(first) = &info
            && (first.suite != i.suite || first.total_episodes != i.total_episodes)
        {
            return Err(MergeError::Mismatch(format!(
                "{} is a shard of `{}` ({} episodes), not of `{}` ({} episodes)",
                d.display(),
                i.suite,
                i.total_episodes,
                first.suite,
                first.total_episodes
            )));
        }
        info.get_or_insert(i);
        let f = d.join("episodes.jsonl");
        let text = std::fs::read_to_string(&f).map_err(|e| MergeError::File {
            file: f.clone(),
            message: e.to_string(),
        })?;
        for (k, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let r: EpisodeRecord = serde_json::from_str(line).map_err(|e| MergeError::File {
                file: f.clone(),
                message: format!("line {}: {e}", k + 1),
            })?;
            if let Some(old) = records.get(&r.index)
                && old != &r
            {
                return Err(MergeError::Mismatch(format!(
                    "episode {} differs between shards ({}: line {})",
                    r.index,
                    f.display(),
                    k + 1
                )));
            }
            records.insert(r.index, r);
        }
    }
    let mut info = info.ok_or_else(|| MergeError::Mismatch("no folders to merge".into()))?;
    info.shard = Shard::all();
    Ok((info, records.into_values().collect()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::LatencyModel;
    use crate::metrics::{EpisodeConfig, EpisodeMetrics};
    use crate::scenario::Anchors;

    fn record(index: usize, planner: &str, family: &str, latency: f64, ok: bool) -> EpisodeRecord {
        EpisodeRecord {
            index,
            config: EpisodeConfig {
                scenario: format!("s{index}"),
                source: "test".into(),
                family: family.into(),
                planner: planner.into(),
                latency,
                downlink: LatencyModel::Fixed { latency },
                uplink: LatencyModel::Fixed { latency },
                seed: index as u64,
                instruction: "Pick up the block".into(),
                anchors: Anchors {
                    seen: 1.0,
                    issue: 1.0 + latency,
                    arrival: 1.0 + 2.0 * latency,
                },
                camera_rate: 10.0,
                sensor_noise: true,
                detector_noise: true,
                text_encoder: "lexical-hash".into(),
                visual_encoder: "colour-histogram".into(),
                tags: vec![format!("k={}", index / 2 % 2)],
                detector: "ground-truth".into(),
                compute: Default::default(),
                clocks: Default::default(),
                axis: None,
            },
            metrics: EpisodeMetrics {
                success: ok,
                outcome: if ok {
                    Outcome::Success
                } else {
                    Outcome::NoPlan
                },
                ..Default::default()
            },
        }
    }

    fn gate() -> Gate {
        Gate {
            aware_min_overall: 0.95,
            aware_min_family: 0.9,
            naive_max_adversarial: 0.5,
            control_min: 0.95,
            adversarial: vec!["occlusion".into()],
            abstention: vec![],
            control: vec!["control".into()],
            subgraph_min_family: None,
            subgraph_recall_min: None,
        }
    }

    #[test]
    fn the_gate_counts_by_planner_and_family() {
        let mut r = Vec::new();
        for k in 0..20 {
            r.push(record(r.len(), "grounded", "occlusion", 0.5, true));
            r.push(record(r.len(), "naive", "occlusion", 0.5, k < 10));
        }
        for _ in 0..4 {
            r.push(record(r.len(), "grounded", "control", 0.0, true));
            r.push(record(r.len(), "naive", "control", 0.0, true));
        }
        let s = summarise("t", &r, Some(&gate()));
        assert!(s.gate_pass, "{:#?}", s.gate);
        assert_eq!(s.cells["naive"]["occlusion"]["0.50"].successes, 10);
        // Every record counts once under each of its tags.
        let naive = &s.tags["naive"];
        assert_eq!(naive["k=0"].episodes + naive["k=1"].episodes, 24);
        assert_eq!(naive["k=1"].episodes, 12);
        // One more naive success in the adversarial family takes it over 50 %.
        r.push(record(r.len(), "naive", "occlusion", 1.0, true));
        let s = summarise("t", &r, Some(&gate()));
        assert!(!s.gate_pass);
        let failed: Vec<&str> = s
            .gate
            .iter()
            .filter(|c| !c.pass)
            .map(|c| c.name.as_str())
            .collect();
        assert_eq!(failed, ["naive, occlusion (11/21)"]);
        let md = markdown(&s);
        assert!(
            md.contains("| occlusion | 1.00 |") && md.contains("FAIL") && md.contains("| k=1 |"),
            "{md}"
        );
        let svg = svg_plot(&s, "occlusion");
        assert!(svg.starts_with("<svg") && svg.matches("<polyline").count() == 2);
    }

    #[test]
    fn the_subgraph_rows_of_the_gate_and_axis_episodes_kept_apart() {
        let mut g = gate();
        g.subgraph_min_family = Some(0.9);
        g.subgraph_recall_min = Some(0.98);
        let mut r = Vec::new();
        for k in 0..10 {
            for p in ["grounded", "subgraph"] {
                let mut x = record(r.len(), p, "occlusion", 0.5, true);
                x.metrics.subgraph.target = Some(k > 0 || p == "grounded");
                r.push(x);
            }
            r.push(record(r.len(), "naive", "occlusion", 0.5, false));
            // On an axis: grouped apart, never in the gate (all failures here).
            let mut x = record(r.len(), "subgraph", "occlusion", 0.5, false);
            x.config.axis = Some("detector fixed 1.000 s".into());
            r.push(x);
        }
        for p in ["grounded", "naive", "subgraph"] {
            r.push(record(r.len(), p, "control", 0.0, true));
        }
        let s = summarise("t", &r, Some(&g));
        let check = |name: &str| s.gate.iter().find(|c| c.name.starts_with(name)).unwrap();
        assert!(check("subgraph, occlusion (10/10)").pass);
        assert!(check("subgraph, control (1/1)").pass);
        // One subgraph episode of ten missed the target: 90 %, below 98 %; counted once.
        let recall = check("subgraph recall of the target");
        assert!(
            !recall.pass && (recall.value - 0.9).abs() < 1e-9,
            "{recall:?}"
        );
        assert!(s.families["subgraph"].contains_key("occlusion @ detector fixed 1.000 s"));
        assert_eq!(s.families["subgraph"]["occlusion"].episodes, 10);
    }

    #[test]
    fn shards_merge_into_the_whole_sweep() {
        let all: Vec<EpisodeRecord> = (0..7)
            .map(|k| record(k, "grounded", "occlusion", 0.25 * k as f64, k % 3 != 0))
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let mut dirs = Vec::new();
        for i in 0..3 {
            let d = dir.path().join(format!("shard{i}"));
            let info = SweepInfo {
                suite: "t".into(),
                total_episodes: 7,
                shard: Shard { index: i, count: 3 },
                gate: None,
                fingerprint: "7-aaaa".into(),
                command: Vec::new(),
            };
            let mut mine: Vec<EpisodeRecord> =
                all.iter().filter(|r| r.index % 3 == i).cloned().collect();
            write_outputs(&d, &info, &mut mine).unwrap();
            dirs.push(d);
        }
        let (info, merged) = read_shards(&dirs).unwrap();
        assert_eq!(merged, all);
        assert_eq!(info.shard, Shard::all());
        let whole = summarise("t", &all, None);
        assert_eq!(summarise("t", &merged, None), whole);
        // A folder of another sweep is refused.
        let other = dir.path().join("other");
        let info = SweepInfo {
            suite: "u".into(),
            total_episodes: 7,
            shard: Shard::all(),
            gate: None,
            fingerprint: "7-aaaa".into(),
            command: Vec::new(),
        };
        write_outputs(&other, &info, &mut all.clone()).unwrap();
        dirs.push(other.clone());
        assert!(matches!(read_shards(&dirs), Err(MergeError::Mismatch(_))));
        // So is a shard of the same suite run with other seeds (another fingerprint).
        let reseeded = dir.path().join("reseeded");
        let info = SweepInfo {
            suite: "t".into(),
            total_episodes: 7,
            shard: Shard { index: 0, count: 3 },
            gate: None,
            fingerprint: "7-bbbb".into(),
            command: Vec::new(),
        };
        write_outputs(&reseeded, &info, &mut Vec::new()).unwrap();
        dirs.pop();
        dirs.push(reseeded);
        let e = read_shards(&dirs).unwrap_err().to_string();
        assert!(
            e.contains("its episodes (scenarios, planners, seeds, latencies) differ"),
            "{e}"
        );
        assert!(Shard::parse("3/3").is_err() && Shard::parse("1/4").is_ok());
    }
}
