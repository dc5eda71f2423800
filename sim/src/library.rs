//! The object library: open-vocabulary objects that scenes place on the table.
//!
//! A library is a TOML file of `[[object]]` tables:
//!
//! ```toml
//! [[object]]
//! name = "mug_red"                  # key that scenes refer to
//! label = "mug"                     # open-vocabulary label
//! synonyms = ["cup", "coffee mug"]  # other words for it
//! shape = { type = "cylinder", radius = 0.04, height = 0.095 }
//! mass = 0.30                       # kg
//! friction = 0.8                    # Coulomb coefficient
//! colour = [0.78, 0.12, 0.10]       # linear RGB in [0, 1]
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{SimError, SimResult};
use crate::shape::{Shape, ShapeSpec};

/// One library entry as written in TOML.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Unique key within the library.
    pub name: String,
    /// Open-vocabulary class label, e.g. "mug".
    pub label: String,
    /// Other words an operator may use for it.
    #[serde(default)]
    pub synonyms: Vec<String>,
    /// Geometry.
    pub shape: ShapeSpec,
    /// Mass in kg.
    pub mass: f32,
    /// Friction coefficient (default 0.7).
    #[serde(default = "default_friction")]
    pub friction: f32,
    /// Linear RGB colour, each channel in [0, 1].
    pub colour: [f32; 3],
}

fn default_friction() -> f32 {
    0.7
}

/// A validated library entry with its shape resolved.
#[derive(Clone, Debug)]
pub struct ObjectKind {
    /// Unique key within the library.
    pub name: String,
    /// Open-vocabulary class label.
    pub label: String,
    /// Synonyms of the label.
    pub synonyms: Vec<String>,
    /// Resolved geometry.
    pub shape: Shape,
    /// Mass (kg).
    pub mass: f32,
    /// Friction coefficient.
    pub friction: f32,
    /// Linear RGB colour.
    pub colour: [f32; 3],
    /// The open interior, for containers.
    pub interior: Option<crate::shape::Interior>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LibraryFile {
    #[serde(default)]
    object: Vec<ObjectSpec>,
}

/// A set of object kinds by name, possibly merged from several files.
#[derive(Clone, Debug, Default)]
pub struct ObjectLibrary {
    kinds: BTreeMap<String, ObjectKind>,
    sources: Vec<PathBuf>,
}

/// Reads a whole file, naming it on failure.
pub(crate) fn read_file(path: &Path) -> SimResult<String> {
    std::fs::read_to_string(path).map_err(|source| SimError::Io {
        file: path.to_path_buf(),
        source,
    })
}

/// Parses TOML into `T`, naming the file on failure (the message carries line, column and key).
pub(crate) fn parse_toml<T: serde::de::DeserializeOwned>(path: &Path, text: &str) -> SimResult<T> {
    toml::from_str(text).map_err(|e| SimError::Parse {
        file: path.to_path_buf(),
        message: e.to_string(),
    })
}

impl ObjectLibrary {
    /// An empty library.
    pub fn new() -> Self {
        Self::default()
    }

    /// Loads a library file and adds its objects; a name already present is an error.
    pub fn load(&mut self, path: &Path) -> SimResult<()> {
        let text = read_file(path)?;
        self.add_toml(path, &text)
    }

    /// Adds the objects of a library given as TOML text; `path` names it in errors and anchors mesh paths.
    pub fn add_toml(&mut self, path: &Path, text: &str) -> SimResult<()> {
        let file: LibraryFile = parse_toml(path, text)?;
        for (k, spec) in file.object.into_iter().enumerate() {
            let field = format!("object[{k}]");
            let kind = validate(path, &field, spec)?;
            if self.kinds.contains_key(&kind.name) {
                return Err(SimError::invalid(
                    path,
                    format!("{field}.name"),
                    format!("object `{}` is defined twice", kind.name),
                ));
            }
            self.kinds.insert(kind.name.clone(), kind);
        }
        self.sources.push(path.to_path_buf());
        Ok(())
    }

    /// The kind called `name`.
    pub fn get(&self, name: &str) -> Option<&ObjectKind> {
        self.kinds.get(name)
    }

    /// All kinds, by name.
    pub fn iter(&self) -> impl Iterator<Item = &ObjectKind> {
        self.kinds.values()
    }

    /// Number of kinds.
    pub fn len(&self) -> usize {
        self.kinds.len()
    }

    /// Whether the library is empty.
    pub fn is_empty(&self) -> bool {
        self.kinds.is_empty()
    }

    /// The files the library was loaded from.
    pub fn sources(&self) -> &[PathBuf] {
        &self.sources
    }
}

fn validate(path: &Path, field: &str, spec: ObjectSpec) -> SimResult<ObjectKind> {
    let bad = |f: &str, m: String| Err(SimError::invalid(path, format!("{field}.{f}"), m));
    if spec.name.trim().is_empty() {
        return bad("name", "must not be empty".into());
    }
    if spec.label.trim().is_empty() {
        return bad("label", "must not be empty".into());
    }
    if !(spec.mass.is_finite() && spec.mass > 0.0) {
        return bad("mass", format!("must be > 0 kg, got {}", spec.mass));
    }
    if !(spec.friction.is_finite() && spec.friction >= 0.0) {
        return bad("friction", format!("must be ≥ 0, got {}", spec.friction));
    }
    if let Some(c) = spec.colour.iter().find(|c| !(0.0..=1.0).contains(*c)) {
        return bad("colour", format!("channels must lie in [0, 1], got {c}"));
    }
    let shape = spec.shape.resolve(path, &format!("{field}.shape"))?;
    Ok(ObjectKind {
        name: spec.name,
        label: spec.label.trim().to_lowercase(),
        synonyms: spec
            .synonyms
            .iter()
            .map(|s| s.trim().to_lowercase())
            .collect(),
        shape,
        mass: spec.mass,
        friction: spec.friction,
        colour: spec.colour,
        interior: spec.shape.interior(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[[object]]
name = "mug_red"
label = "Mug"
synonyms = ["cup", "coffee mug"]
shape = { type = "cylinder", radius = 0.04, height = 0.095 }
mass = 0.3
colour = [0.8, 0.1, 0.1]
"#;

    #[test]
    fn loads_entries_with_defaults() {
        let mut lib = ObjectLibrary::new();
        lib.add_toml(Path::new("lib.toml"), GOOD).unwrap();
        let mug = lib.get("mug_red").unwrap();
        assert_eq!(mug.label, "mug");
        assert_eq!(mug.synonyms, ["cup", "coffee mug"]);
        assert_eq!(mug.friction, 0.7);
    }

    #[test]
    fn errors_name_the_file_and_field() {
        let cases = [
            (GOOD.replace("mass = 0.3", "mass = -1"), "object[0].mass"),
            (GOOD.replace("mass = 0.3\n", ""), "mass"),
            (GOOD.replace("0.8, 0.1", "1.8, 0.1"), "object[0].colour"),
            (GOOD.replace("cylinder", "cone"), "cone"),
            (
                GOOD.replace("radius = 0.04", "radius = -0.04"),
                "object[0].shape.radius",
            ),
            (GOOD.replace("name = ", "nmae = "), "nmae"),
            (format!("{GOOD}{GOOD}"), "object[1].name"),
        ];
        for (text, needle) in cases {
            let err = ObjectLibrary::new()
                .add_toml(Path::new("assets/objects/x.toml"), &text)
                .unwrap_err()
                .to_string();
            assert!(err.contains("assets/objects/x.toml"), "{err}");
            assert!(err.contains(needle), "expected `{needle}` in: {err}");
        }
    }
}
