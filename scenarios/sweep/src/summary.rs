//! The summary of a sweep: success and per-stage counts by planner × family × latency, by
//! planner × family, by planner and by scenario tag, and the suite's gate checked against them.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use stovsg_episode::EpisodeRecord;

use crate::suite::Gate;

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
    /// [`stovsg_episode::SubgraphRecall`]).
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
pub(crate) fn median_and_extreme(v: &[f64]) -> Option<(f64, f64)> {
    let (first, last) = (v.first()?, v.last()?);
    let extreme = if first.abs() > last.abs() {
        *first
    } else {
        *last
    };
    Some((stovsg_core::quantile_sorted(v, 0.5)?, extreme))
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
        stovsg_core::quantile_sorted(&self.grounding_errors, q)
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
        for f in &g.changed_world {
            check(
                format!("grounded, {f}"),
                &rate("grounded", std::slice::from_ref(f)),
                ">=",
                g.aware_min_family,
            );
        }
        if let Some(min) = g.subgraph_min_family {
            for f in g.gated() {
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
        if g.aware_at_least_naive {
            // Never worse than a planner that looks only at the present, family by family.
            for f in g.gated().chain(&g.control) {
                let (aware, naive) = (
                    rate("grounded", std::slice::from_ref(f)),
                    rate("naive", std::slice::from_ref(f)),
                );
                s.gate.push(Check {
                    name: format!(
                        "grounded ≥ naive, {f} ({}/{} vs {}/{})",
                        aware.successes, aware.episodes, naive.successes, naive.episodes
                    ),
                    value: aware.rate,
                    op: ">=".into(),
                    threshold: naive.rate,
                    pass: aware.episodes > 0 && aware.rate >= naive.rate,
                });
            }
        }
        s.gate_pass = s.gate.iter().all(|c| c.pass);
    } else {
        s.gate_pass = true;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Shard, SweepError, SweepInfo, markdown, read_shards, svg_plot, write_outputs};
    use stovsg_episode::{EpisodeConfig, EpisodeMetrics, Outcome};
    use stovsg_latency::LatencyModel;
    use stovsg_scenario::Anchors;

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
            changed_world: vec![],
            control: vec!["control".into()],
            aware_at_least_naive: false,
            subgraph_min_family: None,
            subgraph_recall_min: None,
        }
    }

    /// The changed-world families are gated for the latency-aware planner with no naive
    /// ceiling, and `aware_at_least_naive` fails a family where naive does better.
    #[test]
    fn the_gate_holds_the_latency_aware_planner_to_the_naive_one() {
        let mut g = gate();
        g.changed_world = vec!["moved_destination".into()];
        g.aware_at_least_naive = true;
        let mut r = Vec::new();
        for k in 0..10 {
            r.push(record(r.len(), "grounded", "occlusion", 0.5, true));
            r.push(record(r.len(), "naive", "occlusion", 0.5, false));
            r.push(record(r.len(), "grounded", "moved_destination", 0.5, k > 0));
            r.push(record(r.len(), "naive", "moved_destination", 0.5, true));
        }
        for p in ["grounded", "naive"] {
            r.push(record(r.len(), p, "control", 0.0, true));
        }
        let s = summarise("t", &r, Some(&g));
        let failed: Vec<&str> = s
            .gate
            .iter()
            .filter(|c| !c.pass)
            .map(|c| c.name.as_str())
            .collect();
        // 9/10 clears aware_min_family, but naive's 10/10 is better: only that check fails.
        assert_eq!(
            failed,
            ["grounded ≥ naive, moved_destination (9/10 vs 10/10)"],
            "{:#?}",
            s.gate
        );
        assert!(
            s.gate
                .iter()
                .any(|c| c.name == "grounded, moved_destination (9/10)" && c.pass)
        );
        assert!(
            s.gate
                .iter()
                .any(|c| c.name == "grounded ≥ naive, occlusion (10/10 vs 0/10)" && c.pass)
        );
        // Equal is not worse.
        r.retain(|x| x.config.family != "moved_destination" || x.metrics.success);
        r.push(record(r.len(), "grounded", "moved_destination", 0.5, true));
        assert!(summarise("t", &r, Some(&g)).gate_pass);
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
        assert!(matches!(read_shards(&dirs), Err(SweepError::Mismatch(_))));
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
        assert!("3/3".parse::<Shard>().is_err() && "1/4".parse::<Shard>().is_ok());
    }
}
