//! The `subgraph` planner through `stovsg serve-planner` over HTTP: the LVLM planner's whole
//! path (prompt, image part, reply parsing, validation) against the deterministic stand-in gives
//! the in-process `subgraph` planner's results, episode for episode.

use std::time::Duration;

use stovsg_episode::{EpisodeRecord, PlannerChoice};
use stovsg_perception::learned::Encoders;
use stovsg_planner::serve::PlannerServer;
use stovsg_planner::{LvlmConfig, SubgraphPlanner};
use stovsg_sweep::suite::{self, Overrides};
use stovsg_sweep::{self as sweep, Shard};

fn run(planner: &str, lvlm: Option<LvlmConfig>) -> Vec<EpisodeRecord> {
    let enc = Encoders::lexical();
    let mut s = suite::load(
        "smoke",
        &Overrides {
            planners: Some(vec![planner.into()]),
            latencies: Some(vec![1.0]),
            seeds: None,
            ..Default::default()
        },
        &enc,
    )
    .unwrap();
    // One variant of each family (every other scenario), to keep the test short.
    s.episodes
        .retain(|e| e.scenario.file.scenario.name.ends_with("-0"));
    if let Some(cfg) = lvlm {
        for e in &mut s.episodes {
            e.planner = PlannerChoice::Lvlm(cfg.clone());
        }
    }
    sweep::run(&s, Shard::all(), 2, &|_| {}).unwrap().0
}

#[test]
fn the_lvlm_path_against_serve_planner_reproduces_the_subgraph_planner() {
    let direct = run("subgraph", None);
    let families: std::collections::BTreeSet<&str> =
        direct.iter().map(|r| r.config.family.as_str()).collect();
    assert!(
        families.len() >= 5,
        "every family of the smoke suite: {families:?}"
    );
    let enc = Encoders::lexical();
    let server = PlannerServer::start(
        "127.0.0.1:0",
        SubgraphPlanner::new(enc.text.clone(), None),
        2,
    )
    .unwrap();
    let cfg = LvlmConfig {
        base_url: server.base_url.clone(),
        model: stovsg_planner::serve::MODEL.into(),
        timeout: Duration::from_secs(30),
        ..LvlmConfig::default()
    };
    let via_http = run("subgraph", Some(cfg));
    assert_eq!(direct.len(), via_http.len());
    for (a, b) in direct.iter().zip(&via_http) {
        let (ma, mb) = (&a.metrics, &b.metrics);
        let what = format!("{} at {} s", a.config.scenario, a.config.latency);
        assert_eq!(b.config.planner, "lvlm", "{what}");
        assert_eq!(
            (ma.outcome, ma.success),
            (mb.outcome, mb.success),
            "{what}: {:?} / {:?}",
            ma.outcome_detail,
            mb.outcome_detail
        );
        let actions =
            |m: &stovsg_episode::EpisodeMetrics| m.plan.as_ref().map(|p| p["actions"].clone());
        assert_eq!(actions(ma), actions(mb), "{what}: the same actions");
        assert_eq!(ma.abstained, mb.abstained, "{what}");
        assert_eq!(ma.grounding, mb.grounding, "{what}");
        assert_eq!(ma.subgraph, mb.subgraph, "{what}");
    }
}
