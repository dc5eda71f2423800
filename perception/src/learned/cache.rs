//! A memo in front of a text encoder: a frame's labels and a plan's phrases repeat, and a learned
//! encoder costs milliseconds per phrase. Results are the encoder's own, so caching changes no
//! number.

use std::collections::HashMap;
use std::sync::Mutex;

use crate::features::{EncodeError, TextEncoder};

/// A text encoder whose results are remembered per phrase.
pub struct CachedText<E> {
    inner: E,
    memo: Mutex<HashMap<String, Vec<f32>>>,
}

impl<E: TextEncoder> CachedText<E> {
    /// Wraps `inner`.
    pub fn new(inner: E) -> Self {
        Self {
            inner,
            memo: Mutex::new(HashMap::new()),
        }
    }

    /// Phrases remembered so far.
    pub fn len(&self) -> usize {
        self.memo.lock().map(|m| m.len()).unwrap_or(0)
    }

    /// Whether nothing is remembered yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The wrapped encoder.
    pub fn inner(&self) -> &E {
        &self.inner
    }
}

impl<E: TextEncoder> TextEncoder for CachedText<E> {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn encode(&self, text: &str) -> Result<Vec<f32>, EncodeError> {
        if let Some(v) = self.memo.lock().ok().and_then(|m| m.get(text).cloned()) {
            return Ok(v);
        }
        let v = self.inner.encode(text)?;
        if let Ok(mut m) = self.memo.lock() {
            m.insert(text.to_string(), v.clone());
        }
        Ok(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::LexicalEncoder;

    #[test]
    fn cached_results_equal_the_encoders() {
        let c = CachedText::new(LexicalEncoder::default());
        assert!(c.is_empty());
        let a = c.encode("red mug").unwrap();
        let b = c.encode("red mug").unwrap();
        assert_eq!(a, b);
        assert_eq!(a, LexicalEncoder::default().encode("red mug").unwrap());
        assert_eq!(c.len(), 1);
        assert_eq!(c.name(), "lexical-hash");
    }
}
