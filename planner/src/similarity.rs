//! The paper's plan-similarity metric (zero-latency ablation): actions linearised into imperative
//! sentences, embedded with the text encoder, and compared at sequence level.
//!
//! Sequence similarity: the mean, over aligned positions, of the cosine similarity of the two
//! plans' sentence embeddings, divided by the longer length (so missing or extra steps cost).

use stovsg_perception::features::{EncodeError, TextEncoder};
use stovsg_perception::tracking::cosine;

use crate::plan::{Action, Destination, PlaceRelation, Plan};

/// The imperative sentence of an action, naming objects by the class the plan grounded them to.
pub fn sentence(action: &Action, class_of: &dyn Fn(u64) -> String) -> String {
    match action {
        Action::Pick { target, .. } => format!("pick up the {}", class_of(target.0)),
        Action::Place { destination } => match destination {
            Destination::Object {
                track, relation, ..
            } => {
                let rel = match relation {
                    PlaceRelation::In => "in",
                    PlaceRelation::On => "on",
                    PlaceRelation::NextTo => "next to",
                };
                format!("place it {rel} the {}", class_of(track.0))
            }
            Destination::Point { .. } => "place it on the table".to_string(),
        },
    }
}

/// Similarity in [−1, 1] of two plans' sentence sequences.
pub fn plan_similarity(
    a: &[String],
    b: &[String],
    text: &dyn TextEncoder,
) -> Result<f64, EncodeError> {
    let n = a.len().max(b.len());
    if n == 0 {
        return Ok(1.0);
    }
    let mut sum = 0.0;
    for (x, y) in a.iter().zip(b) {
        sum += cosine(&text.encode(x)?, &text.encode(y)?);
    }
    Ok(sum / n as f64)
}

/// The sentences of a plan, with object classes from its grounding notes.
pub fn sentences(plan: &Plan, class_of: &dyn Fn(u64) -> String) -> Vec<String> {
    plan.actions.iter().map(|a| sentence(a, class_of)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;
    use stovsg_perception::features::LexicalEncoder;
    use stovsg_perception::tracking::TrackId;

    #[test]
    fn identical_plans_score_one_and_missing_steps_cost() {
        let e = LexicalEncoder::default();
        let class = |t: u64| {
            if t == 1 {
                "orange".to_string()
            } else {
                "hand".to_string()
            }
        };
        let pick = Action::Pick {
            target: TrackId(1),
            centroid: Vec3::ZERO,
            size: Vec3::ONE,
            footprint: None,
        };
        let place = Action::Place {
            destination: Destination::Object {
                track: TrackId(2),
                centroid: Vec3::ZERO,
                size: Vec3::ONE,
                relation: PlaceRelation::In,
            },
        };
        let a = vec![sentence(&pick, &class), sentence(&place, &class)];
        assert_eq!(a, ["pick up the orange", "place it in the hand"]);
        let sim = |x: &[String], y: &[String]| plan_similarity(x, y, &e).unwrap();
        assert!((sim(&a, &a) - 1.0).abs() < 1e-9);
        // Half the plan: at most one half.
        assert!(sim(&a, &a[..1]) <= 0.5 + 1e-9);
        // Another object scores lower than the same one.
        let other = vec!["pick up the banana".to_string(), a[1].clone()];
        assert!(sim(&a, &other) < 0.95);
        assert_eq!(sim(&[], &[]), 1.0);
    }
}
