//! The learned encoders on ONNX Runtime against their references: MiniLM against
//! sentence-transformers (tests/data/minilm-embeddings.json, a copy of
//! shared/reference/minilm-embeddings.json), and the CLIP-like encoder against numpy on the tiny
//! model that scripts/gen_tiny_clip.py writes. The models come from scripts/fetch_models.sh,
//! which the test command runs first.

use std::path::{Path, PathBuf};

use stovsg_perception::features::cosine;
use stovsg_perception::features::{TextEncoder, VisualEncoder};
use stovsg_perception::learned::clip::preprocess;
use stovsg_perception::learned::{
    ClipConfig, ClipImageEncoder, ClipTextEncoder, OnnxError, SentenceEncoder, TextChoice,
    models_dir, text_encoder_in,
};
use stovsg_perception::lifting::Mask;
use stovsg_perception::{Intrinsics, Pose, RgbdFrame};

/// A folder under the models folder; fails with the fix when the fetch script has not run.
fn model(dir: &str) -> PathBuf {
    let p = models_dir().join(dir);
    assert!(
        p.is_dir(),
        "{} is missing: run scripts/fetch_models.sh (the README's test command does)",
        p.display()
    );
    p
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn floats(v: &serde_json::Value) -> Vec<f32> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect()
}

#[test]
fn minilm_matches_sentence_transformers() {
    let enc = SentenceEncoder::load(&model("all-MiniLM-L6-v2")).unwrap();
    let reference = json(&stovsg_tests::repo_root().join("tests/data/minilm-embeddings.json"));
    let sentences = reference["sentences"].as_array().unwrap();
    assert_eq!(sentences.len(), 6);
    let mut worst = f64::INFINITY;
    for s in sentences {
        let text = s["text"].as_str().unwrap();
        let want = floats(&s["embedding"]);
        let got = enc.encode(text).unwrap();
        assert_eq!(got.len(), 384, "{text}");
        let c = cosine(&got, &want);
        assert!(c >= 0.999, "{text}: cosine {c}");
        worst = worst.min(c);
        // Unit length, as sentence-transformers' normalize_embeddings gives.
        let n: f32 = got.iter().map(|x| x * x).sum::<f32>().sqrt();
        assert!((n - 1.0).abs() < 1e-5, "{text}: norm {n}");
    }
    eprintln!("MiniLM vs sentence-transformers: lowest cosine {worst:.11} over 6 sentences");
    // Open-vocabulary: a coffee cup is nearer a mug than a bowl; citrus nearer an orange than a mug.
    let e = |t: &str| enc.encode(t).unwrap();
    assert!(cosine(&e("coffee cup"), &e("mug")) > cosine(&e("coffee cup"), &e("bowl")));
    assert!(cosine(&e("citrus"), &e("orange")) > cosine(&e("citrus"), &e("mug")));
}

#[test]
fn auto_picks_minilm_when_present_and_falls_back_to_lexical_when_not() {
    let models = model("all-MiniLM-L6-v2").parent().unwrap().to_path_buf();
    let auto = text_encoder_in(&TextChoice::Auto, &models).unwrap();
    assert_eq!(auto.name(), "all-MiniLM-L6-v2 (onnx)");
    let empty = tempfile::tempdir().unwrap();
    let fallback = text_encoder_in(&TextChoice::Auto, empty.path()).unwrap();
    assert_eq!(fallback.name(), "lexical-hash");
    // Asking for a model that is not there is an error naming the file, not a fallback.
    let missing = empty.path().join("nothing");
    match text_encoder_in(&TextChoice::Onnx(missing.clone()), &models) {
        Err(OnnxError::Missing { path, .. }) => assert_eq!(path, missing.join("model.onnx")),
        other => panic!(
            "expected a missing-file error, got {:?}",
            other.map(|e| e.name().to_string())
        ),
    }
}

fn tiny_clip() -> (ClipConfig, serde_json::Value) {
    let dir = model("tiny-clip");
    (
        ClipConfig::from_file(&dir.join("clip.toml")).unwrap(),
        json(&dir.join("reference.json")),
    )
}

fn reference_frame(r: &serde_json::Value) -> (RgbdFrame, Mask) {
    let (w, h) = (
        r["width"].as_u64().unwrap() as u32,
        r["height"].as_u64().unwrap() as u32,
    );
    let color: Vec<u8> = r["rgb"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap() as u8)
        .collect();
    let mut pixels: Vec<u32> = r["mask"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap() as u32)
        .collect();
    pixels.sort_unstable();
    let frame = RgbdFrame {
        index: 0,
        capture_time: 0.0,
        latency: 0.0,
        intrinsics: Intrinsics {
            width: w,
            height: h,
            fx: 30.0,
            fy: 30.0,
            cx: w as f32 / 2.0,
            cy: h as f32 / 2.0,
        },
        world_from_camera: Pose::IDENTITY,
        color,
        depth: vec![1.0; (w * h) as usize],
        ids: None,
    };
    let mask = Mask {
        width: w,
        height: h,
        pixels,
    };
    (frame, mask)
}

#[test]
fn clip_image_encoder_matches_numpy_on_the_tiny_model() {
    let (cfg, reference) = tiny_clip();
    let (frame, mask) = reference_frame(&reference["image"]);
    // The preprocessing (crop, background fill, bilinear resize, normalisation) ...
    let pixels = preprocess(&frame, &mask, &cfg).unwrap();
    let want = floats(&reference["image"]["pixels"]);
    assert_eq!(pixels.len(), want.len());
    let worst = pixels
        .iter()
        .zip(&want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(worst <= 1e-5, "preprocessing differs from numpy by {worst}");
    // ... and the embedding through ONNX Runtime.
    let enc = ClipImageEncoder::load(&cfg).unwrap();
    assert_eq!(enc.name(), "tiny-clip (onnx image)");
    let got = enc.encode(&frame, &mask).unwrap();
    let want = floats(&reference["image"]["embedding"]);
    assert_eq!(got.len(), 16);
    for (i, (a, b)) in got.iter().zip(&want).enumerate() {
        assert!((a - b).abs() <= 1e-5, "embedding[{i}]: {a} vs numpy {b}");
    }
    // An empty mask is an error, not a panic.
    assert!(
        enc.encode(
            &frame,
            &Mask::empty(frame.intrinsics.width, frame.intrinsics.height)
        )
        .is_err()
    );
}

#[test]
fn clip_text_tower_matches_numpy_on_the_tiny_model() {
    let (cfg, reference) = tiny_clip();
    let enc = ClipTextEncoder::load(&cfg)
        .unwrap()
        .expect("the config names a text tower");
    for t in reference["texts"].as_array().unwrap() {
        let text = t["text"].as_str().unwrap();
        let got = enc.encode(text).unwrap();
        let want = floats(&t["embedding"]);
        for (i, (a, b)) in got.iter().zip(&want).enumerate() {
            assert!((a - b).abs() <= 1e-5, "{text}[{i}]: {a} vs numpy {b}");
        }
    }
}

#[test]
fn clip_configuration_errors_name_the_file_and_field() {
    let (cfg, _) = tiny_clip();
    // A wrong input name lists the ones the model has.
    let wrong = ClipConfig {
        image_input: "pixel_values".into(),
        ..cfg.clone()
    };
    match ClipImageEncoder::load(&wrong) {
        Err(OnnxError::Io {
            name, available, ..
        }) => {
            assert_eq!(name, "pixel_values");
            assert_eq!(available, vec!["pixels".to_string()]);
        }
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("a wrong input name must be refused"),
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("clip.toml");
    std::fs::write(&file, "image_model = \"x.onnx\"\nsize = [0, 224]\n").unwrap();
    let e = ClipConfig::from_file(&file).unwrap_err().to_string();
    assert!(e.contains("clip.toml: size"), "{e}");
    std::fs::write(&file, "image_model = \"x.onnx\"\nmean = \"grey\"\n").unwrap();
    let e = ClipConfig::from_file(&file).unwrap_err().to_string();
    assert!(e.contains("clip.toml") && e.contains("mean"), "{e}");
    std::fs::write(&file, "image_model = \"x.onnx\"\n").unwrap();
    match ClipImageEncoder::load(&ClipConfig::from_file(&file).unwrap()) {
        Err(OnnxError::Missing { path, .. }) => assert_eq!(path, dir.path().join("x.onnx")),
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("a missing model must be refused"),
    }
}
