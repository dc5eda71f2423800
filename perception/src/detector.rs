//! Detectors: per frame, candidate objects with a box, a mask, an open-vocabulary label and a
//! score. The ground-truth detector reads the simulator's id image and adds a seeded, documented
//! noise model, so perception is tested against the errors a real detector makes.

use std::collections::HashMap;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use stovsg_core::InstanceId;
use stovsg_core::recording::RecordedInstance;

use crate::RgbdFrame;
use crate::lifting::Mask;

/// One detected object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// Bounding box (u_min, v_min, u_max, v_max), inclusive pixels.
    pub bbox: [u32; 4],
    /// Pixel mask.
    pub mask: Mask,
    /// Open-vocabulary label.
    pub label: String,
    /// Confidence in [0, 1].
    pub score: f32,
    /// Ground-truth instance the detection came from (ground-truth detector only; for evaluation,
    /// never used by the method). `None` for false positives and real detectors.
    pub gt_id: Option<stovsg_core::InstanceId>,
    /// Pairwise relations this detection proposes (what a detection–description LVLM gives).
    #[serde(default)]
    pub relations: Vec<RelationProposal>,
}

/// "This object `relation` a `partner`", with the image region where the two interact.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RelationProposal {
    /// The relation, this detection being the subject.
    pub relation: crate::spatial::Relation,
    /// Label of the partner object.
    pub partner: String,
    /// Interaction box (u_min, v_min, u_max, v_max), pixels.
    pub zone: [f32; 4],
}

/// Why a detector failed on a frame.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DetectError {
    /// A detector backed by a model or a server failed (its own message names the cause).
    #[error("detector {detector}, frame {frame}: {message}")]
    Backend {
        /// The detector's name.
        detector: String,
        /// Frame index.
        frame: u64,
        /// What went wrong.
        message: String,
    },
    /// The ground-truth detector needs an id image.
    #[error("frame {0} has no ground-truth id image")]
    NoIds(u64),
    /// The id image does not match the frame size.
    #[error("frame {frame}: id image has {got} pixels, expected {expected}")]
    IdSize {
        /// Frame index.
        frame: u64,
        /// Pixels present.
        got: usize,
        /// Pixels expected.
        expected: usize,
    },
}

/// A source of detections.
pub trait Detector: Send {
    /// Name written into results.
    fn name(&self) -> &str;
    /// The detections of one frame.
    fn detect(&mut self, frame: &RgbdFrame) -> Result<Vec<Detection>, DetectError>;
    /// The labels it reports with the other words that mean each (its class vocabulary), for
    /// the planners to match a referent against; empty when it has none (an open-vocabulary
    /// model names what it sees).
    fn vocabulary(&self) -> Aliases {
        Aliases::new()
    }
}

/// Label → the other words that mean it (synonyms), sorted and without duplicates.
pub type Aliases = std::collections::BTreeMap<String, Vec<String>>;

/// The aliases of labels from their synonyms: a synonym is an alias only when it names one label
/// (a word several labels list, like "fruit" or "tool", says what kind of thing, not which) and
/// is not itself a label.
pub fn aliases<'a>(labels: impl IntoIterator<Item = (&'a str, &'a [String])>) -> Aliases {
    let mut a = Aliases::new();
    for (label, synonyms) in labels {
        a.entry(label.to_string())
            .or_default()
            .extend(synonyms.iter().cloned());
    }
    let mut count: std::collections::BTreeMap<String, usize> = Default::default();
    for words in a.values_mut() {
        words.sort();
        words.dedup();
        for w in words.iter() {
            *count.entry(w.clone()).or_default() += 1;
        }
    }
    let labels: Vec<String> = a.keys().cloned().collect();
    for words in a.values_mut() {
        words.retain(|w| count[w] == 1 && !labels.contains(w));
    }
    a
}

/// What the ground-truth detector knows about an instance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InstanceLabel {
    /// Label.
    pub label: String,
    /// Synonyms.
    pub synonyms: Vec<String>,
}

/// The noise model of the ground-truth detector. Every probability is per object per frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GtNoise {
    /// Whether any noise is applied.
    pub enabled: bool,
    /// Miss probability of a fully visible, large object.
    pub miss_base: f64,
    /// Extra miss probability at full occlusion, scaled by occlusion² (occlusion = 1 − area / the
    /// largest area seen for that instance).
    pub miss_occlusion: f64,
    /// Objects smaller than this many pixels are missed with probability rising linearly to 1 at 0.
    pub small_area: usize,
    /// Probability of eroding the mask by one pixel, and (separately) of dilating it by one.
    pub mask_morph: f64,
    /// Probability of reporting a synonym instead of the label.
    pub synonym: f64,
    /// Probability of confusing the label with a similar class (one sharing a synonym).
    pub confusion: f64,
    /// Probability per frame of one false positive on the background.
    pub false_positive: f64,
    /// Smallest mask reported (pixels).
    pub min_area: usize,
}

impl Default for GtNoise {
    fn default() -> Self {
        Self {
            enabled: true,
            miss_base: 0.02,
            miss_occlusion: 0.6,
            small_area: 150,
            mask_morph: 0.3,
            synonym: 0.1,
            confusion: 0.02,
            false_positive: 0.03,
            min_area: 20,
        }
    }
}

impl GtNoise {
    /// No noise: every visible instance of at least `min_area` pixels, exact masks and labels.
    pub fn off() -> Self {
        Self {
            enabled: false,
            ..Self::default()
        }
    }
}

/// Detections read from the id image, with the noise model.
pub struct GroundTruthDetector {
    labels: HashMap<InstanceId, InstanceLabel>,
    /// Instances never reported (the table, the robot).
    pub ignore: Vec<InstanceId>,
    /// Noise model.
    pub noise: GtNoise,
    seed: u64,
    max_area: HashMap<InstanceId, usize>,
}

/// Erodes or dilates a mask by one pixel (4-neighbourhood), working in its bounding box.
fn morph(mask: &Mask, dilate: bool) -> Mask {
    let Some([u0, v0, u1, v1]) = mask.bbox() else {
        return mask.clone();
    };
    let (w, h) = (mask.width as i64, mask.height as i64);
    let (x0, y0) = ((u0 as i64 - 1).max(0), (v0 as i64 - 1).max(0));
    let (x1, y1) = ((u1 as i64 + 1).min(w - 1), (v1 as i64 + 1).min(h - 1));
    // The mask's pixels as flags over the grown box (one lookup per neighbour, no search).
    let bw = (x1 - x0 + 1) as usize;
    let mut flags = vec![false; bw * (y1 - y0 + 1) as usize];
    for &k in &mask.pixels {
        let (x, y) = ((k % mask.width) as i64, (k / mask.width) as i64);
        flags[(y - y0) as usize * bw + (x - x0) as usize] = true;
    }
    let set = |x: i64, y: i64| {
        x >= x0
            && y >= y0
            && x <= x1
            && y <= y1
            && flags[(y - y0) as usize * bw + (x - x0) as usize]
    };
    let mut pixels = Vec::with_capacity(mask.pixels.len() + 64);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let inside = set(x, y);
            let neigh = [(x - 1, y), (x + 1, y), (x, y - 1), (x, y + 1)];
            let keep = if dilate {
                inside || neigh.iter().any(|&(a, b)| set(a, b))
            } else {
                inside && neigh.iter().all(|&(a, b)| set(a, b))
            };
            if keep {
                pixels.push((y * w + x) as u32);
            }
        }
    }
    Mask {
        width: mask.width,
        height: mask.height,
        pixels,
    }
}

impl GroundTruthDetector {
    /// The detector for the instances of a simulated scene or a recording (`instances.json`):
    /// every object is reported under its label, bodies of other roles (the table, the robot's
    /// links) never are.
    pub fn for_instances(instances: &[RecordedInstance], noise: GtNoise, seed: u64) -> Self {
        let labels = instances
            .iter()
            .map(|i| {
                (
                    i.id,
                    InstanceLabel {
                        label: i.label.clone(),
                        synonyms: i.synonyms.clone(),
                    },
                )
            })
            .collect();
        let mut d = Self::new(labels, noise, seed);
        d.ignore = instances
            .iter()
            .filter(|i| !i.role.is_object())
            .map(|i| i.id)
            .collect();
        d
    }

    /// A detector for instances with the given labels, seeded for the episode.
    pub fn new(labels: HashMap<InstanceId, InstanceLabel>, noise: GtNoise, seed: u64) -> Self {
        Self {
            labels,
            ignore: Vec::new(),
            noise,
            seed,
            max_area: HashMap::new(),
        }
    }

    fn similar_label(&self, id: InstanceId, rng: &mut ChaCha8Rng) -> Option<String> {
        let me = self.labels.get(&id)?;
        let mut others: Vec<&str> = self
            .labels
            .iter()
            .filter(|(k, l)| {
                **k != id
                    && l.label != me.label
                    && l.synonyms.iter().any(|s| me.synonyms.contains(s))
            })
            .map(|(_, l)| l.label.as_str())
            .collect();
        others.sort();
        others.dedup();
        (!others.is_empty()).then(|| others[rng.random_range(0..others.len())].to_string())
    }
}

impl Detector for GroundTruthDetector {
    fn name(&self) -> &str {
        "ground-truth"
    }

    fn vocabulary(&self) -> Aliases {
        aliases(
            self.labels
                .values()
                .map(|l| (l.label.as_str(), l.synonyms.as_slice())),
        )
    }

    fn detect(&mut self, frame: &RgbdFrame) -> Result<Vec<Detection>, DetectError> {
        let ids = frame.ids.as_ref().ok_or(DetectError::NoIds(frame.index))?;
        let (w, h) = (frame.intrinsics.width, frame.intrinsics.height);
        if ids.len() != frame.intrinsics.pixel_count() {
            return Err(DetectError::IdSize {
                frame: frame.index,
                got: ids.len(),
                expected: frame.intrinsics.pixel_count(),
            });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0xde7e_c7ed);
        rng.set_stream(frame.index);
        // Id-image values are instance ids (0 is the background).
        let reported = |id: InstanceId| {
            id.0 != 0 && self.labels.contains_key(&id) && !self.ignore.contains(&id)
        };
        let masks: HashMap<InstanceId, Mask> =
            Mask::from_ids_where(ids, w, h, |id| reported(InstanceId(id)))
                .into_iter()
                .map(|(id, m)| (InstanceId(id), m))
                .collect();
        let mut present: Vec<InstanceId> = masks.keys().copied().collect();
        present.sort();
        let n = self.noise;
        let mut out = Vec::new();
        for id in present {
            let area = masks[&id].area();
            let best = self.max_area.entry(id).or_insert(0);
            *best = (*best).max(area);
            let occlusion = 1.0 - area as f64 / *best as f64;
            if area < n.min_area {
                continue;
            }
            let mut mask = masks[&id].clone();
            let mut label = self.labels[&id].label.clone();
            if n.enabled {
                let small = if area < n.small_area {
                    1.0 - area as f64 / n.small_area as f64
                } else {
                    0.0
                };
                let p_miss =
                    (n.miss_base + n.miss_occlusion * occlusion * occlusion + small).min(1.0);
                if rng.random_bool(p_miss) {
                    continue;
                }
                if rng.random_bool(n.mask_morph) {
                    mask = morph(&mask, false);
                }
                if rng.random_bool(n.mask_morph) {
                    mask = morph(&mask, true);
                }
                if rng.random_bool(n.confusion) {
                    if let Some(l) = self.similar_label(id, &mut rng) {
                        label = l;
                    }
                } else if rng.random_bool(n.synonym) {
                    let syn = &self.labels[&id].synonyms;
                    if !syn.is_empty() {
                        label = syn[rng.random_range(0..syn.len())].clone();
                    }
                }
            }
            let Some(bbox) = mask.bbox() else { continue };
            let score = if n.enabled {
                rng.random_range(0.6f32..0.99)
            } else {
                1.0
            };
            out.push(Detection {
                bbox,
                mask,
                label,
                score,
                gt_id: Some(id),
                relations: Vec::new(),
            });
        }
        if n.enabled && rng.random_bool(n.false_positive) && !self.labels.is_empty() {
            // A small square on the background, labelled as some known class.
            let (bw, bh) = (12u32.min(w), 12u32.min(h));
            let (u0, v0) = (rng.random_range(0..=w - bw), rng.random_range(0..=h - bh));
            let mut mask = Mask::empty(w, h);
            for v in v0..v0 + bh {
                for u in u0..u0 + bw {
                    let k = v * w + u;
                    let id = ids[k as usize];
                    if id == 0 || self.ignore.contains(&InstanceId(id)) {
                        mask.pixels.push(k);
                    }
                }
            }
            let mut keys: Vec<&InstanceId> = self.labels.keys().collect();
            keys.sort();
            let label = self.labels[keys[rng.random_range(0..keys.len())]]
                .label
                .clone();
            if let Some(bbox) = mask.bbox() {
                out.push(Detection {
                    bbox,
                    mask,
                    label,
                    score: rng.random_range(0.3f32..0.6),
                    gt_id: None,
                    relations: Vec::new(),
                });
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Intrinsics, Pose};

    /// Erosion and dilation by the 4-neighbourhood, straight from the definition.
    fn morph_reference(mask: &Mask, dilate: bool) -> Vec<u32> {
        let (w, h) = (mask.width as i64, mask.height as i64);
        let set = |x: i64, y: i64| {
            x >= 0 && y >= 0 && x < w && y < h && mask.contains((y * w + x) as u32)
        };
        let mut out = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let n = [(x - 1, y), (x + 1, y), (x, y - 1), (x, y + 1)];
                let keep = if dilate {
                    set(x, y) || n.iter().any(|&(a, b)| set(a, b))
                } else {
                    set(x, y) && n.iter().all(|&(a, b)| set(a, b))
                };
                if keep {
                    out.push((y * w + x) as u32);
                }
            }
        }
        out
    }

    #[test]
    fn morph_erodes_and_dilates_as_the_definition_says() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for case in 0..200 {
            let (w, h) = (rng.random_range(1..12u32), rng.random_range(1..12u32));
            let fill = rng.random_range(0.2..0.95);
            let bits: Vec<bool> = (0..w * h).map(|_| rng.random_bool(fill)).collect();
            let mask = Mask::from_bits(w, h, &bits);
            for dilate in [false, true] {
                let got = morph(&mask, dilate);
                if mask.pixels.is_empty() {
                    assert_eq!(got, mask);
                } else {
                    assert_eq!(
                        got.pixels,
                        morph_reference(&mask, dilate),
                        "case {case} {w}x{h}"
                    );
                }
            }
        }
    }

    fn frame(ids: Vec<u32>, w: u32, h: u32, index: u64) -> RgbdFrame {
        RgbdFrame {
            index,
            capture_time: 0.0,
            latency: 0.0,
            intrinsics: Intrinsics {
                width: w,
                height: h,
                fx: 10.0,
                fy: 10.0,
                cx: 5.0,
                cy: 5.0,
            },
            world_from_camera: Pose::IDENTITY,
            color: vec![0; (w * h * 3) as usize],
            depth: vec![1.0; (w * h) as usize],
            ids: Some(ids),
        }
    }

    fn labels() -> HashMap<InstanceId, InstanceLabel> {
        let mut m = HashMap::new();
        m.insert(
            InstanceId(2),
            InstanceLabel {
                label: "orange".into(),
                synonyms: vec!["fruit".into(), "citrus".into()],
            },
        );
        m.insert(
            InstanceId(3),
            InstanceLabel {
                label: "lemon".into(),
                synonyms: vec!["fruit".into(), "citrus".into()],
            },
        );
        m
    }

    #[test]
    fn without_noise_every_visible_instance_is_reported_exactly() {
        let mut ids = vec![0u32; 400];
        for v in 2..10 {
            for u in 2..10 {
                ids[v * 20 + u] = 2;
                ids[v * 20 + u + 10] = 3;
            }
        }
        let mut d = GroundTruthDetector::new(labels(), GtNoise::off(), 1);
        let dets = d.detect(&frame(ids, 20, 20, 0)).unwrap();
        assert_eq!(dets.len(), 2);
        assert_eq!(
            (dets[0].label.as_str(), dets[0].gt_id, dets[0].bbox),
            ("orange", Some(InstanceId(2)), [2, 2, 9, 9])
        );
        assert_eq!(dets[1].mask.area(), 64);
    }

    #[test]
    fn the_noise_model_is_seeded_and_misses_grow_with_occlusion() {
        // A 40×40 object seen whole once, then 80 % occluded for 300 frames.
        let full: Vec<u32> = (0..1600).map(|_| 2).collect();
        let part: Vec<u32> = (0..1600).map(|k| if k < 320 { 2 } else { 0 }).collect();
        let run = |seed| {
            let mut d = GroundTruthDetector::new(labels(), GtNoise::default(), seed);
            d.detect(&frame(full.clone(), 40, 40, 0)).unwrap();
            (1..=300)
                .map(|i| d.detect(&frame(part.clone(), 40, 40, i)).unwrap())
                .collect::<Vec<_>>()
        };
        assert_eq!(run(5), run(5));
        let seen = run(5)
            .iter()
            .filter(|f| f.iter().any(|d| d.gt_id == Some(InstanceId(2))))
            .count();
        // p_miss = 0.02 + 0.6·0.8² = 0.404 → about 179 of 300 seen.
        assert!((150..210).contains(&seen), "seen {seen}");
        // Confusions stay among similar classes; synonyms come from the list.
        for f in run(9) {
            for d in f.iter().filter(|d| d.gt_id == Some(InstanceId(2))) {
                assert!(
                    ["orange", "lemon", "fruit", "citrus"].contains(&d.label.as_str()),
                    "{}",
                    d.label
                );
            }
        }
    }

    #[test]
    fn a_frame_without_ids_is_an_error() {
        let mut f = frame(vec![0; 4], 2, 2, 7);
        f.ids = None;
        let mut d = GroundTruthDetector::new(labels(), GtNoise::off(), 1);
        assert_eq!(d.detect(&f), Err(DetectError::NoIds(7)));
    }
}
