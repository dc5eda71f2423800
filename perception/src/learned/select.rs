//! The default encoders: the learned MiniLM text encoder whenever its files are present under the
//! models folder, else the lexical one. Which one runs is logged here and written into every
//! result file by the callers (episode records, sweep summaries, saved graphs).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::cache::CachedText;
use super::clip::{ClipConfig, ClipImageEncoder, ClipTextEncoder};
use super::runtime::{OnnxError, models_dir};
use super::sentence::{MINILM_DIR, SentenceEncoder};
use crate::features::{ColourHistogram, LexicalEncoder, TextEncoder, VisualEncoder};

/// Which text encoder to use.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TextChoice {
    /// MiniLM when `<models>/all-MiniLM-L6-v2` has its files, else lexical.
    #[default]
    Auto,
    /// The lexical (hashed words and trigrams) encoder.
    Lexical,
    /// A sentence-transformers model folder (model.onnx + tokenizer.json); an error if it fails.
    Onnx(PathBuf),
}

impl std::str::FromStr for TextChoice {
    type Err = String;
    /// `auto`, `lexical`, `minilm` (the default folder) or a model folder.
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "auto" => Self::Auto,
            "lexical" => Self::Lexical,
            "minilm" => Self::Onnx(models_dir().join(MINILM_DIR)),
            "" => return Err("expected auto, lexical, minilm or a model folder".into()),
            dir => Self::Onnx(PathBuf::from(dir)),
        })
    }
}

/// The text encoder for `choice`, behind a cache and shareable across threads.
pub fn text_encoder(choice: &TextChoice) -> Result<Arc<dyn TextEncoder>, OnnxError> {
    text_encoder_in(choice, &models_dir())
}

/// [`text_encoder`] with `Auto` looking in the models folder `models`.
pub fn text_encoder_in(
    choice: &TextChoice,
    models: &Path,
) -> Result<Arc<dyn TextEncoder>, OnnxError> {
    let enc: Arc<dyn TextEncoder> = match choice {
        TextChoice::Lexical => Arc::new(LexicalEncoder::default()),
        TextChoice::Onnx(dir) => Arc::new(CachedText::new(SentenceEncoder::load(dir)?)),
        TextChoice::Auto => match SentenceEncoder::load(&models.join(MINILM_DIR)) {
            Ok(e) => Arc::new(CachedText::new(e)),
            Err(OnnxError::Missing { path, hint }) => {
                tracing::warn!(
                    "text encoder: lexical fallback ({} missing; {hint})",
                    path.display()
                );
                Arc::new(LexicalEncoder::default())
            }
            Err(e) => return Err(e),
        },
    };
    tracing::info!("text encoder: {}", enc.name());
    Ok(enc)
}

/// The encoders of a pipeline and its planners: f_img, f_txt, and the image model's text tower
/// (commands into f_img's space, for the subgraph's β term) when it has one. Cheap to clone;
/// one loaded model serves every episode of a sweep.
#[derive(Clone)]
pub struct Encoders {
    /// f_img.
    pub visual: Arc<dyn VisualEncoder>,
    /// f_txt, and every text comparison of the planners and metrics.
    pub text: Arc<dyn TextEncoder>,
    /// The text tower of a CLIP-like image encoder.
    pub image_text: Option<Arc<dyn TextEncoder>>,
}

impl std::fmt::Debug for Encoders {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Encoders")
            .field("visual", &self.visual.name())
            .field("text", &self.text.name())
            .field("image_text", &self.image_text.as_ref().map(|e| e.name()))
            .finish()
    }
}

impl Encoders {
    /// The hand-written encoders: colour histogram and lexical.
    pub fn lexical() -> Self {
        Self {
            visual: Arc::new(ColourHistogram::default()),
            text: Arc::new(LexicalEncoder::default()),
            image_text: None,
        }
    }

    /// The text encoder of `text`, and the CLIP-like model of the configuration file `clip`
    /// (else the colour histogram).
    pub fn load(text: &TextChoice, clip: Option<&Path>) -> Result<Self, OnnxError> {
        let text = text_encoder(text)?;
        let (visual, image_text): (Arc<dyn VisualEncoder>, Option<Arc<dyn TextEncoder>>) =
            match clip {
                None => (Arc::new(ColourHistogram::default()), None),
                Some(path) => {
                    let cfg = ClipConfig::from_file(path)?;
                    let visual = Arc::new(ClipImageEncoder::load(&cfg)?);
                    let tower = ClipTextEncoder::load(&cfg)?
                        .map(|t| Arc::new(CachedText::new(t)) as Arc<dyn TextEncoder>);
                    (visual, tower)
                }
            };
        tracing::info!("image encoder: {}", visual.name());
        if let Some(t) = &image_text {
            tracing::info!("image-space text encoder: {}", t.name());
        }
        Ok(Self {
            visual,
            text,
            image_text,
        })
    }
}
