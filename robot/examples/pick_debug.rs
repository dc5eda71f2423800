// Temporary: trace one trial.
use stovsg_robot::*;
fn main() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(0);
    let r = pick_bench::run(&root.join("assets"), n + 1, 1, |_| {}).unwrap();
    let t = &r.results[n];
    println!("{} {:14} ok={} err={:.3} {:?}", t.trial, t.object, t.success, t.placement_error, t.failure);
}
