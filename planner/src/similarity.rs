//! The paper's plan-similarity metric (its zero-latency ablation, §V): each action sequence is
//! linearised into imperative sentences, normalised, and encoded, and the cosine similarity is
//! taken at the sequence level: one embedding per plan text (its sentences joined), one cosine.

use stovsg_perception::features::cosine;
use stovsg_perception::features::{EncodeError, TextEncoder};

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

/// A plan's text: its sentences normalised (lower case, single spaces, each ended by a full
/// stop) and joined.
pub fn plan_text(sentences: &[String]) -> String {
    sentences
        .iter()
        .map(|s| {
            let s = s.to_lowercase();
            let words: Vec<&str> = s
                .split_whitespace()
                .map(|w| w.trim_end_matches(['.', ',', ';', '!']))
                .filter(|w| !w.is_empty())
                .collect();
            format!("{}.", words.join(" "))
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Similarity in [−1, 1] of two plans' sentence sequences: the cosine of their texts'
/// embeddings (see [`plan_text`]). Two empty plans are the same (1); an empty plan and another
/// share nothing (0).
pub fn plan_similarity(
    a: &[String],
    b: &[String],
    text: &dyn TextEncoder,
) -> Result<f64, EncodeError> {
    match (a.is_empty(), b.is_empty()) {
        (true, true) => Ok(1.0),
        (true, false) | (false, true) => Ok(0.0),
        _ => Ok(cosine(
            &text.encode(&plan_text(a))?,
            &text.encode(&plan_text(b))?,
        )),
    }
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
        assert!((sim(&a, &a) - 1.0).abs() < 1e-6);
        // Normalisation: case, spacing and full stops do not count.
        let shouted = vec![
            "Pick up  the ORANGE.".to_string(),
            "place it in the hand".into(),
        ];
        assert_eq!(
            plan_text(&shouted),
            "pick up the orange. place it in the hand."
        );
        assert!((sim(&a, &shouted) - 1.0).abs() < 1e-6);
        // A missing step and another object each cost.
        let half = sim(&a, &a[..1]);
        let other = vec!["pick up the banana".to_string(), a[1].clone()];
        assert!(half < 0.95 && sim(&a, &other) < 0.95, "{half}");
        assert_eq!(sim(&[], &[]), 1.0);
        assert_eq!(sim(&a, &[]), 0.0);
    }
}
