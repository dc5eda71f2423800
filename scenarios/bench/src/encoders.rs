//! `stovsg bench encoders`: how open-vocabulary queries rank the object library's labels with each
//! text encoder ("coffee cup" should find the mug, "citrus" the orange), and what an encoder
//! costs per node (a detection's label; an image crop).

use std::path::Path;
use std::time::Instant;

use serde::Serialize;
use stovsg_perception::features::cosine;
use stovsg_perception::features::{TextEncoder, VisualEncoder};

use stovsg_core::median;

/// Queries and the label each should rank first. None of them is a label of the library, and
/// the synonyms the library lists are not used: only the encoder can connect them.
pub const QUERIES: &[(&str, &str)] = &[
    ("coffee cup", "mug"),
    ("citrus", "orange"),
    ("something to drink coffee from", "mug"),
    ("a soda", "can"),
    ("cell phone", "phone"),
    ("a tool for driving nails", "hammer"),
    ("tennis ball", "ball"),
    ("a place to put fruit", "bowl"),
    ("a sour yellow fruit", "lemon"),
    ("a long yellow fruit", "banana"),
    ("a cube", "block"),
    ("a serving platter", "tray"),
];

/// One query's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct QueryRank {
    /// The query.
    pub query: String,
    /// The label it should find.
    pub intended: String,
    /// Its rank among the labels (1 = first).
    pub rank: usize,
    /// The three best labels with their cosine similarity.
    pub top: Vec<(String, f64)>,
}

/// One encoder's figures.
#[derive(Clone, Debug, Serialize)]
pub struct TextEncoderReport {
    /// Encoder name.
    pub encoder: String,
    /// Embedding dimension.
    pub dim: usize,
    /// Median time to embed one label the first time (ms).
    pub label_ms: f64,
    /// Median time per label once the cache has it (µs); what a node costs in the pipeline.
    pub cached_label_us: f64,
    /// Queries whose intended label ranks first.
    pub top1: usize,
    /// Mean rank of the intended label.
    pub mean_rank: f64,
    /// Every query.
    pub queries: Vec<QueryRank>,
}

/// One image encoder's cost per node.
#[derive(Clone, Debug, Serialize)]
pub struct VisualEncoderReport {
    /// Encoder name.
    pub encoder: String,
    /// Median time per mask of a rendered tabletop frame (ms).
    pub mask_ms: f64,
    /// Masks in the frame.
    pub masks: usize,
}

/// Ranks the labels for every query with `enc` and times it (pass an encoder without a cache:
/// the first embedding of each label is what is timed as uncached).
pub fn text_report(enc: &dyn TextEncoder, labels: &[String]) -> anyhow::Result<TextEncoderReport> {
    let mut times = Vec::new();
    let mut embedded = Vec::new();
    for l in labels {
        let t = Instant::now();
        let v = enc.encode(l)?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        embedded.push((l.clone(), v));
    }
    let label_ms = median(times);
    let cache = stovsg_perception::learned::CachedText::new(enc);
    for l in labels {
        cache.encode(l)?;
    }
    let mut cached = Vec::new();
    for _ in 0..20 {
        for l in labels {
            let t = Instant::now();
            std::hint::black_box(cache.encode(l)?);
            cached.push(t.elapsed().as_secs_f64() * 1e6);
        }
    }
    let mut queries = Vec::new();
    for (q, intended) in QUERIES {
        let g = enc.encode(q)?;
        let mut scored: Vec<(String, f64)> = embedded
            .iter()
            .map(|(l, v)| (l.clone(), cosine(&g, v)))
            .collect();
        scored.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        let rank = scored
            .iter()
            .position(|(l, _)| l == intended)
            .map_or(labels.len() + 1, |p| p + 1);
        scored.truncate(3);
        queries.push(QueryRank {
            query: q.to_string(),
            intended: intended.to_string(),
            rank,
            top: scored,
        });
    }
    Ok(TextEncoderReport {
        encoder: enc.name().to_string(),
        dim: embedded.first().map_or(0, |(_, v)| v.len()),
        label_ms,
        cached_label_us: median(cached),
        top1: queries.iter().filter(|q| q.rank == 1).count(),
        mean_rank: queries.iter().map(|q| q.rank as f64).sum::<f64>() / queries.len() as f64,
        queries,
    })
}

/// The distinct labels of the object library at `path`.
pub fn library_labels(path: &Path) -> anyhow::Result<Vec<String>> {
    let mut lib = stovsg_sim::library::ObjectLibrary::new();
    lib.load(path)?;
    let mut labels: Vec<String> = lib.iter().map(|k| k.label.clone()).collect();
    labels.sort();
    labels.dedup();
    Ok(labels)
}

/// Times `enc` on every object mask of a rendered frame of `scene`.
pub fn visual_report(enc: &dyn VisualEncoder, scene: &Path) -> anyhow::Result<VisualEncoderReport> {
    let (frame, masks) = crate::graph_bench::object_masks(scene)?;
    let mut times = Vec::new();
    for _ in 0..10 {
        for m in &masks {
            let t = Instant::now();
            std::hint::black_box(enc.encode(&frame, m)?);
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    Ok(VisualEncoderReport {
        encoder: enc.name().to_string(),
        mask_ms: median(times),
        masks: masks.len(),
    })
}

/// Paraphrases written for the class-matching calibration, held out from the library (neither a
/// label nor a listed synonym), each with the label it means.
pub const PARAPHRASES: &[(&str, &str)] = &[
    ("something to drink coffee from", "mug"),
    ("a sour yellow fruit", "lemon"),
    ("a long yellow fruit", "banana"),
    ("a tool for driving nails", "hammer"),
    ("a serving platter", "tray"),
    ("a teacup", "mug"),
    ("a red fruit", "apple"),
    ("a kitchen sponge", "sponge"),
    ("a beer can", "can"),
    ("a plastic bottle", "bottle"),
    ("a soup bowl", "bowl"),
    ("a wooden block", "block"),
    ("a telephone", "phone"),
    ("a felt-tip marker", "marker"),
    ("a mandarin", "orange"),
];

/// How one text encoder's class matching does at the planner's thresholds: every label of the
/// library asked for while absent (it must not match another label) and every paraphrase asked
/// for with the whole library present (it must match its label).
#[derive(Clone, Debug, Serialize)]
pub struct ClassCalibration {
    /// Encoder name.
    pub encoder: String,
    /// The thresholds in force for it.
    pub floor: f64,
    /// The margin in force.
    pub margin: f64,
    /// Absent referents: (query, the best other label, its similarity, the decision).
    pub absent: Vec<(String, String, f64, String)>,
    /// Paraphrases: (query, intended, the best label, its similarity, the decision).
    pub paraphrases: Vec<(String, String, String, f64, String)>,
    /// Absent referents that matched a label anyway.
    pub false_matches: usize,
    /// Paraphrases that did not match their label.
    pub misses: usize,
    /// The highest similarity of an absent referent to another label.
    pub absent_max: f64,
    /// The lowest similarity of a paraphrase to its label.
    pub paraphrase_min: f64,
}

fn decision_name(d: &stovsg_planner::ClassDecision) -> String {
    match d {
        stovsg_planner::ClassDecision::Match(l) => format!("match {l}"),
        stovsg_planner::ClassDecision::NotFound(_) => "not found".into(),
        stovsg_planner::ClassDecision::Ambiguous(..) => "ambiguous".into(),
    }
}

/// The class-matching calibration of `enc` on the library at `path` (labels with their
/// synonyms as aliases, as the ground-truth detector reports them).
pub fn class_calibration(enc: &dyn TextEncoder, path: &Path) -> anyhow::Result<ClassCalibration> {
    use stovsg_planner::grounded::rank_classes;
    let mut lib = stovsg_sim::library::ObjectLibrary::new();
    lib.load(path)?;
    let all = stovsg_perception::detector::aliases(
        lib.iter()
            .map(|k| (k.label.as_str(), k.synonyms.as_slice())),
    );
    let t = stovsg_planner::ClassThresholds::calibrated(enc.name());
    let cached = stovsg_perception::learned::CachedText::new(enc);
    let mut absent = Vec::new();
    for (label, words) in &all {
        // The library without this label.
        let others: stovsg_perception::detector::Aliases = all
            .iter()
            .filter(|(l, _)| *l != label)
            .map(|(l, a)| (l.clone(), a.clone()))
            .collect();
        for q in std::iter::once(label).chain(words) {
            let ranked = rank_classes(&cached, q, &others)?;
            let (best, score) = ranked.first().cloned().unwrap_or_default();
            absent.push((q.clone(), best, score, decision_name(&t.decide(&ranked))));
        }
    }
    let mut paraphrases = Vec::new();
    for (q, intended) in PARAPHRASES {
        let ranked = rank_classes(&cached, q, &all)?;
        let score = ranked
            .iter()
            .find(|(l, _)| l == intended)
            .map_or(0.0, |x| x.1);
        let best = ranked.first().map(|x| x.0.clone()).unwrap_or_default();
        paraphrases.push((
            q.to_string(),
            intended.to_string(),
            best,
            score,
            decision_name(&t.decide(&ranked)),
        ));
    }
    Ok(ClassCalibration {
        encoder: enc.name().to_string(),
        floor: t.floor,
        margin: t.margin,
        false_matches: absent.iter().filter(|a| a.3.starts_with("match")).count(),
        misses: paraphrases
            .iter()
            .filter(|p| p.4 != format!("match {}", p.1))
            .count(),
        absent_max: absent.iter().map(|a| a.2).fold(0.0, f64::max),
        paraphrase_min: paraphrases.iter().map(|p| p.3).fold(1.0, f64::min),
        absent,
        paraphrases,
    })
}

/// Every encoder's figures: the text encoders' query ranks and calibration (lexical, and MiniLM
/// when its model is in `models/`), the image encoders' time per mask.
#[derive(Clone, Debug, Serialize)]
pub struct EncodersBench {
    /// Per text encoder: the library's query ranks and time per label.
    pub text: Vec<TextEncoderReport>,
    /// Per text encoder: class matching of absent referents and paraphrases.
    pub classes: Vec<ClassCalibration>,
    /// Per image encoder: time per mask (the colour histogram, and `clip` when given).
    pub visual: Vec<VisualEncoderReport>,
}

/// Runs the encoder benchmarks on the object library at `library`, the image encoders on the
/// first frame of `scene`.
pub fn run(
    library: &Path,
    scene: &Path,
    clip: Option<&dyn VisualEncoder>,
) -> anyhow::Result<EncodersBench> {
    use stovsg_perception::features::{ColourHistogram, LexicalEncoder};
    use stovsg_perception::learned::{SentenceEncoder, models_dir};
    let labels = library_labels(library)?;
    let lexical = LexicalEncoder::default();
    let mut text = vec![text_report(&lexical, &labels)?];
    let mut classes = vec![class_calibration(&lexical, library)?];
    match SentenceEncoder::load(&models_dir().join("all-MiniLM-L6-v2")) {
        Ok(m) => {
            text.push(text_report(&m, &labels)?);
            classes.push(class_calibration(&m, library)?);
        }
        Err(e) => tracing::warn!("MiniLM not benchmarked: {e}"),
    }
    let mut visual = vec![visual_report(&ColourHistogram::default(), scene)?];
    if let Some(enc) = clip {
        visual.push(visual_report(enc, scene)?);
    }
    Ok(EncodersBench {
        text,
        classes,
        visual,
    })
}
