//! The LVLM planner against a local OpenAI-compatible server started by the test, with scripted
//! replies: a valid plan, malformed JSON, a hallucinated track id, a reply slower than the timeout,
//! a 500 before success, and servers that refuse JSON mode or `max_tokens`.

use std::time::Duration;

use stovsg_perception::subgraph::{AlignmentOut, CurrentOut, NodeOut, SCHEMA, Subgraph};
use stovsg_perception::tracking::TrackId;
use stovsg_planner::{Action, LvlmConfig, LvlmError, LvlmPlanner};
use stovsg_tests::chat_server::{Scripted, ok, server};

fn subgraph() -> Subgraph {
    let node = |t: u64, class: &str, c: [f32; 3]| NodeOut {
        track: TrackId(t),
        class: class.into(),
        aliases: vec![],
        colour: None,
        volume: None,
        seen: true,
        moved: false,
        gone: false,
        centroid: c,
        size: [0.07, 0.07, 0.07],
        score: Some(0.8),
        reason: "top_k".into(),
        relations: vec![],
        relations_now: vec![],
        history: vec![],
        latest: CurrentOut {
            t: 1.0,
            centroid: c,
            size: [0.07, 0.07, 0.07],
            footprint: None,
            source: "its latest view".into(),
        },
        visible_now: true,
    };
    Subgraph {
        schema: SCHEMA.into(),
        command: "put the orange in the hand".into(),
        issued_at: 5.5,
        alignment: AlignmentOut {
            frame: 10,
            capture_time: 5.0,
            latency: 0.5,
            newest_frame: 12,
        },
        nodes: vec![
            node(2, "orange", [0.5, -0.2, 0.036]),
            node(5, "hand", [0.5, 0.12, 0.05]),
        ],
        dynamics: vec![],
    }
}

const VALID: &str = r#"{"actions": [
  {"action": "pick", "target": 2, "centroid": [0.5, -0.2, 0.036], "size": [0.07, 0.07, 0.07]},
  {"action": "place", "destination": {"kind": "object", "track": 5, "centroid": [0.5, 0.12, 0.05], "size": [0.07, 0.07, 0.07], "relation": "in"}}],
  "grounding": [{"phrase": "the orange", "track": 2, "why": "only orange next to the hand"}]}"#;

fn planner(url: String) -> LvlmPlanner {
    LvlmPlanner::new(LvlmConfig {
        base_url: url,
        model: "scripted".into(),
        api_key: Some("sk-test-secret".into()),
        timeout: Duration::from_millis(400),
        max_retries: 1,
        backoff: Duration::from_millis(10),
        max_reasks: 2,
        ..LvlmConfig::default()
    })
    .unwrap()
}

#[test]
fn a_valid_reply_becomes_a_plan_and_the_request_carries_graph_and_images() {
    let (url, seen) = server(vec![ok(VALID)]);
    let p = planner(url);
    let plan = p
        .plan(
            &subgraph(),
            "Grasp the orange next to the hand, then place it in the hand",
            5.5,
            &[vec![137, 80, 78, 71]],
        )
        .unwrap()
        .plan()
        .cloned()
        .expect("a plan, not an abstention");
    assert!(matches!(
        plan.actions[0],
        Action::Pick {
            target: TrackId(2),
            ..
        }
    ));
    assert_eq!(plan.planner, "lvlm:scripted");
    let body: serde_json::Value = serde_json::from_str(&seen.lock().unwrap()[0]).unwrap();
    assert_eq!(body["model"], "scripted");
    assert_eq!(body["response_format"]["type"], "json_object");
    let parts = &body["messages"][1]["content"];
    assert!(
        parts[0]["text"].as_str().unwrap().contains("\"track\":5"),
        "{parts}"
    );
    assert!(parts[0]["text"].as_str().unwrap().contains("5.500"));
    assert_eq!(
        parts[1]["image_url"]["url"],
        "data:image/png;base64,iVBORw=="
    );
    // The key is sent, never logged in the config's Debug output.
    assert!(!format!("{:?}", p.config()).contains("sk-test-secret"));
}

#[test]
fn malformed_and_hallucinated_replies_are_asked_again_then_refused() {
    let hallucinated = VALID.replace("\"target\": 2", "\"target\": 99");
    let (url, seen) = server(vec![
        ok("here is your plan: pick the orange"),
        ok(&hallucinated),
        ok(VALID),
    ]);
    let plan = planner(url)
        .plan(&subgraph(), "put the orange in the hand", 5.5, &[])
        .unwrap()
        .plan()
        .cloned()
        .expect("a plan, not an abstention");
    assert!(matches!(
        plan.actions[0],
        Action::Pick {
            target: TrackId(2),
            ..
        }
    ));
    let bodies = seen.lock().unwrap();
    assert_eq!(bodies.len(), 3);
    assert!(
        bodies[1].contains("rejected") && bodies[1].contains("not a valid plan JSON"),
        "{}",
        bodies[1]
    );
    assert!(
        bodies[2].contains("track 99 is not in the scene graph"),
        "{}",
        bodies[2]
    );
    drop(bodies);
    // Always wrong: a typed error, no plan.
    let out_of_reach = VALID.replace("[0.5, -0.2, 0.036]", "[3.0, -0.2, 0.036]");
    let (url, _) = server(vec![
        ok(&out_of_reach),
        ok(&out_of_reach),
        ok("{\"actions\": [{\"action\": \"fly\"}]}"),
    ]);
    let e = planner(url).plan(&subgraph(), "x", 5.5, &[]).unwrap_err();
    assert!(matches!(e, LvlmError::InvalidPlan { asks: 3, .. }), "{e}");
}

#[test]
fn slow_servers_time_out_and_server_errors_are_retried() {
    let slow = || Scripted {
        status: 200,
        content: VALID.into(),
        delay_ms: 1200,
    };
    let (url, _) = server(vec![slow(), slow()]);
    let e = planner(url).plan(&subgraph(), "x", 5.5, &[]).unwrap_err();
    assert!(matches!(e, LvlmError::Timeout { attempts: 2, .. }), "{e}");
    let (url, seen) = server(vec![
        Scripted {
            status: 500,
            content: "{\"error\": \"busy\"}".into(),
            delay_ms: 0,
        },
        ok(VALID),
    ]);
    planner(url).plan(&subgraph(), "x", 5.5, &[]).unwrap();
    assert_eq!(seen.lock().unwrap().len(), 2);
    // A client error is not retried; nobody listening is a connection error.
    let (url, _) = server(vec![Scripted {
        status: 400,
        content: "{\"error\": \"bad model\"}".into(),
        delay_ms: 0,
    }]);
    assert!(matches!(
        planner(url).plan(&subgraph(), "x", 5.5, &[]),
        Err(LvlmError::Http {
            status: 400,
            attempts: 1,
            ..
        })
    ));
    let e = planner("http://127.0.0.1:9/v1".into())
        .plan(&subgraph(), "x", 5.5, &[])
        .unwrap_err();
    assert!(
        matches!(e, LvlmError::Connection { attempts: 2, .. }),
        "{e}"
    );
}

#[test]
fn a_server_without_json_mode_is_asked_without_it_and_a_reasoning_models_thoughts_are_dropped() {
    // LM Studio's answer to `response_format: json_object`.
    let refusal = r#"{"error": "'response_format.type' must be 'json_schema' or 'text'"}"#;
    let thinking = format!("<think>\nThe orange is track 2, the hand track 5.\n</think>\n{VALID}");
    let (url, seen) = server(vec![
        Scripted {
            status: 400,
            content: refusal.into(),
            delay_ms: 0,
        },
        ok(&thinking),
        ok(VALID),
    ]);
    let p = planner(url);
    for _ in 0..2 {
        let d = p.plan(&subgraph(), "put the orange in the hand", 5.5, &[]);
        assert!(d.unwrap().plan().is_some());
    }
    let bodies: Vec<serde_json::Value> = seen
        .lock()
        .unwrap()
        .iter()
        .map(|b| serde_json::from_str(b).unwrap())
        .collect();
    assert_eq!(bodies.len(), 3, "one refusal, then one request per plan");
    assert_eq!(bodies[0]["response_format"]["type"], "json_object");
    // Asked again at once without it, and not again for the client's later requests.
    assert!(bodies[1].get("response_format").is_none(), "{}", bodies[1]);
    assert!(bodies[2].get("response_format").is_none(), "{}", bodies[2]);
    assert_eq!(bodies[1]["messages"], bodies[0]["messages"]);
    // OpenAI's newer models: the length under its other name.
    let (url, seen) = server(vec![
        Scripted {
            status: 400,
            content: r#"{"error": {"message": "Unsupported parameter: 'max_tokens' is not supported with this model. Use 'max_completion_tokens' instead.", "param": "max_tokens"}}"#.into(),
            delay_ms: 0,
        },
        ok(VALID),
    ]);
    assert!(planner(url).plan(&subgraph(), "x", 5.5, &[]).is_ok());
    let second: serde_json::Value = serde_json::from_str(&seen.lock().unwrap()[1]).unwrap();
    assert!(second.get("max_tokens").is_none(), "{second}");
    assert_eq!(second["max_completion_tokens"], 1024);
    assert_eq!(second["response_format"]["type"], "json_object");
    // A second refusal is the server's error, not a loop.
    let (url, seen) = server(vec![
        Scripted {
            status: 400,
            content: refusal.into(),
            delay_ms: 0,
        },
        Scripted {
            status: 400,
            content: refusal.into(),
            delay_ms: 0,
        },
    ]);
    let e = planner(url).plan(&subgraph(), "x", 5.5, &[]).unwrap_err();
    assert!(matches!(e, LvlmError::Http { status: 400, .. }), "{e}");
    assert_eq!(seen.lock().unwrap().len(), 2);
}

#[test]
fn an_abstention_reply_is_an_abstention_and_a_reply_with_both_is_asked_again() {
    let (url, _) = server(vec![
        ok(r#"{"abstain": {"reason": "not_found", "detail": "no orange"}, "actions": []}"#),
        ok(r#"{"abstain": {"reason": "not_found", "detail": "no orange in the graph"}}"#),
    ]);
    let d = planner(url)
        .plan(&subgraph(), "put the lemon in the hand", 5.5, &[])
        .unwrap();
    match d {
        stovsg_planner::Decision::Abstain(a) => {
            assert_eq!(a.reason, stovsg_planner::AbstainReason::NotFound);
            assert_eq!(a.detail, "no orange in the graph");
        }
        other => panic!("{other:?}"),
    }
}
