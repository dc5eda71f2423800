fn main() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(10);
    let t = std::time::Instant::now();
    let r = stovsg_robot::pick_bench::run(&root.join("assets"), n, 1, |_| {}).unwrap();
    for t in &r.results { println!("{} {:14} ok={} err={:.3} dist={:.3} slip={:.4} t={:.1} {:?}", t.trial, t.object, t.success, t.placement_error, t.disturbance, t.slip, t.sim_time, t.failure); }
    println!("{}/{} failures {:?} wall {:.1}s", r.successes, r.trials, r.failures, t.elapsed().as_secs_f64());
}
