//! Compute latency and clock error change what the planner is given, by how much they should:
//! a detector taking 1 s per frame leaves the planner a graph up to a second older, and a clock
//! offset of 200 ms that nobody estimates aligns the command to a scene 200 ms later than the one
//! the operator saw; estimated over the link (NTP-style probes), the offset costs nothing.

use stovsg_episode::{EpisodeMetrics, PlannerChoice};
use stovsg_latency::{ClockSpec, ComputeSpec, ComputeTime, SyncMode};
use stovsg_scenario::Scenario;

fn episode(change: impl Fn(&mut Scenario)) -> EpisodeMetrics {
    let path = stovsg_tests::repo_root().join("assets/scenarios/occlusion_after_command.toml");
    let mut s = Scenario::load(&path).unwrap();
    change(&mut s);
    stovsg_tests::run_scenario(s, PlannerChoice::Subgraph)
}

/// The scenario's camera period (10 Hz), and a hair.
const FRAME: f64 = 0.1 + 1e-9;

#[test]
fn a_slow_detector_and_an_unestimated_clock_offset_change_the_planners_input() {
    let base = episode(|_| {});
    let t = &base.timings;
    assert!((t.arrived_at - 4.0).abs() < 1e-9);
    // The scenario: 1 s each way, issued at 3 s; the operator saw the frame of 2 s.
    assert_eq!(t.operator_capture, Some(2.0));
    assert_eq!(
        t.seen_capture, t.operator_capture,
        "aligned to what was seen"
    );
    assert_eq!(t.newest_capture, Some(t.arrived_at));
    assert_eq!(base.clock.latency_error, Some(0.0));
    assert_eq!(base.compute.dropped, 0);
    assert!(base.success, "{:?}", base.outcome_detail);

    // The detector takes 1 s per frame: one frame in ten gets a graph, a second late.
    let slow = episode(|s| {
        s.file.compute = ComputeSpec {
            detector: ComputeTime::Fixed { seconds: 1.0 },
            ..Default::default()
        }
    });
    let t = &slow.timings;
    let processed = slow.compute.detector.runs;
    assert!(
        slow.compute.dropped >= 8 * processed,
        "{} dropped, {processed} processed",
        slow.compute.dropped
    );
    assert_eq!(slow.compute.detector.mean, 1.0);
    // The newest graph at the arrival is a second older than without compute latency…
    let staleness = base.timings.newest_capture.unwrap() - t.newest_capture.unwrap();
    assert!(
        (1.0 - FRAME..=1.0 + FRAME).contains(&staleness),
        "{staleness}"
    );
    // …and the frame the command is aligned to is the newest processed one the operator had
    // seen: at most a detector period before what they saw.
    let lag = t.operator_capture.unwrap() - t.seen_capture.unwrap();
    assert!((0.0..=1.0 + FRAME).contains(&lag), "{lag}");
    assert_eq!(slow.clock.latency_error, Some(0.0));

    // The operator's clock runs 200 ms ahead and the robot does not estimate it.
    let offset = |sync| {
        move |s: &mut Scenario| {
            s.file.clocks = ClockSpec {
                offset: 0.2,
                sync,
                ..Default::default()
            }
        }
    };
    let unsynced = episode(offset(SyncMode::None));
    let t = &unsynced.timings;
    assert_eq!(unsynced.clock.offset_estimate, Some(0.0));
    assert!((unsynced.clock.issued_operator - 3.2).abs() < 1e-9);
    // Aligned 200 ms (two frames at 10 Hz) after the frame the operator saw.
    let ahead = t.seen_capture.unwrap() - t.operator_capture.unwrap();
    assert!((0.2 - FRAME..=0.2 + FRAME).contains(&ahead), "{ahead}");

    // Estimated by probes over the same (steady) link, the offset is found and nothing changes.
    let synced = episode(offset(SyncMode::Ntp));
    assert_eq!(synced.clock.offset_estimate, Some(0.2));
    assert_eq!(synced.timings.seen_capture, base.timings.seen_capture);
    assert_eq!(synced.plan, base.plan);
    assert_eq!(synced.outcome, base.outcome);
}
