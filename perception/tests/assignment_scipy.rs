//! The assignment solver against scipy's `linear_sum_assignment` on stored matrices.

use stovsg_perception::assignment::{CostMatrix, solve, total_cost};

#[test]
fn matches_scipy_on_stored_matrices() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/lsap_reference.json"
    ))
    .unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let cases = v["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 6);
    for c in cases {
        let rows = c["rows"].as_u64().unwrap() as usize;
        let cols = c["cols"].as_u64().unwrap() as usize;
        let cost: Vec<f64> = serde_json::from_value(c["cost"].clone()).unwrap();
        let m = CostMatrix::new(rows, cols, cost).unwrap();
        let p = solve(&m).unwrap();
        let want: Vec<(usize, usize)> = c["row_ind"]
            .as_array()
            .unwrap()
            .iter()
            .zip(c["col_ind"].as_array().unwrap())
            .map(|(r, c)| (r.as_u64().unwrap() as usize, c.as_u64().unwrap() as usize))
            .collect();
        let total = c["total"].as_f64().unwrap();
        assert!(
            (total_cost(&m, &p) - total).abs() < 1e-9,
            "{rows}x{cols}: {} vs scipy {total}",
            total_cost(&m, &p)
        );
        assert_eq!(p, want, "{rows}x{cols}: a different optimum than scipy's");
    }
}
