//! Where the built-in assets (suites, scenarios, scenes, the object library, the URDF, meshes,
//! schemas) are found, so a `stovsg` binary works from any directory and after `cargo install`.
//!
//! In order:
//! 1. the folder given with `--assets DIR` ([`set_override`]);
//! 2. the folder in `STOVSG_ASSETS`;
//! 3. `assets/` next to the executable, or `../share/stovsg/assets` from it (an unpacked
//!    release);
//! 4. the copy embedded in the binary at build time (`include_dir`), written once to a cache
//!    folder (`$XDG_CACHE_HOME/stovsg` or `~/.cache/stovsg`, else the temporary directory) named
//!    by the version and a hash of the contents, so files that refer to each other by relative
//!    path (a scenario to its scene, a scene to its library and URDF) keep working.
//!
//! The build directory is never looked up: a binary moved elsewhere behaves the same.
//! `include_dir` was chosen over hand-written `include_str!` tables because it embeds whole
//! folders with their layout and is the maintained crate for it.

use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use include_dir::{Dir, include_dir};

use crate::ScenarioError;

/// The embedded folders, each under its own name in the assets root (the documentation images in
/// `assets/docs` are left out).
static EMBEDDED: [(&str, Dir<'static>); 6] = [
    (
        "meshes",
        include_dir!("$CARGO_MANIFEST_DIR/../../assets/meshes"),
    ),
    (
        "objects",
        include_dir!("$CARGO_MANIFEST_DIR/../../assets/objects"),
    ),
    (
        "robots",
        include_dir!("$CARGO_MANIFEST_DIR/../../assets/robots"),
    ),
    (
        "scenarios",
        include_dir!("$CARGO_MANIFEST_DIR/../../assets/scenarios"),
    ),
    (
        "scenes",
        include_dir!("$CARGO_MANIFEST_DIR/../../assets/scenes"),
    ),
    (
        "schemas",
        include_dir!("$CARGO_MANIFEST_DIR/../../assets/schemas"),
    ),
];

static OVERRIDE: OnceLock<PathBuf> = OnceLock::new();
static ROOT: OnceLock<Result<PathBuf, ScenarioError>> = OnceLock::new();

/// Uses `dir` as the assets root (the CLI's `--assets`); call before the first [`root`].
pub fn set_override(dir: PathBuf) {
    let _ = OVERRIDE.set(dir);
}

/// The assets root (see the module documentation for the order).
pub fn root() -> Result<PathBuf, ScenarioError> {
    if let Some(d) = OVERRIDE.get() {
        return existing(d.clone(), "--assets");
    }
    if let Some(d) = std::env::var_os("STOVSG_ASSETS") {
        return existing(PathBuf::from(d), "STOVSG_ASSETS");
    }
    if let Some(d) = beside_executable() {
        return Ok(d);
    }
    ROOT.get_or_init(|| {
        unpack().map_err(|UnpackFailure(message)| ScenarioError::AssetsUnpack {
            path: cache_base(),
            message,
        })
    })
    .clone()
}

/// A file or folder under the assets root, e.g. `path("scenes/tabletop.toml")`.
pub fn path(relative: &str) -> Result<PathBuf, ScenarioError> {
    Ok(root()?.join(relative))
}

fn existing(d: PathBuf, source_name: &'static str) -> Result<PathBuf, ScenarioError> {
    if d.is_dir() {
        Ok(d)
    } else {
        Err(ScenarioError::AssetsMissing {
            source_name,
            path: d,
        })
    }
}

/// `assets/` beside the executable or `../share/stovsg/assets` from it, if it holds scenes.
fn beside_executable() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let dir = exe.parent()?;
    [dir.join("assets"), dir.join("../share/stovsg/assets")]
        .into_iter()
        .find(|d| d.join("scenes").is_dir() && d.join("scenarios").is_dir())
}

fn cache_base() -> PathBuf {
    std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir)
        .join("stovsg")
}

/// Every embedded file as (path under the root, contents).
fn embedded_files() -> Vec<(PathBuf, &'static [u8])> {
    fn walk(dir: &'static Dir<'static>, prefix: &Path, out: &mut Vec<(PathBuf, &'static [u8])>) {
        for f in dir.files() {
            out.push((prefix.join(f.path()), f.contents()));
        }
        for d in dir.dirs() {
            walk(d, prefix, out);
        }
    }
    let mut out = Vec::new();
    for (name, dir) in &EMBEDDED {
        walk(dir, Path::new(name), &mut out);
    }
    out.sort();
    out
}

/// Why the embedded copy could not be written: the path and the I/O error.
#[derive(Debug)]
struct UnpackFailure(String);

/// Writes the embedded assets to `<cache>/assets-<version>-<hash>` (once: a complete copy is
/// reused; a new one is written beside it and renamed into place, so concurrent runs are safe).
fn unpack() -> Result<PathBuf, UnpackFailure> {
    let files = embedded_files();
    // std's SipHash with its fixed default keys: the same name for the same contents.
    let mut h = std::collections::hash_map::DefaultHasher::new();
    files.hash(&mut h);
    let base = cache_base();
    let dir = base.join(format!(
        "assets-{}-{:016x}",
        env!("CARGO_PKG_VERSION"),
        h.finish()
    ));
    if dir.join(".complete").is_file() {
        return Ok(dir);
    }
    let tmp = base.join(format!(".assets-{}-{}", std::process::id(), h.finish()));
    let write = || -> std::io::Result<()> {
        for (p, bytes) in &files {
            let f = tmp.join(p);
            if let Some(parent) = f.parent() {
                std::fs::create_dir_all(parent)?;
            }
            std::fs::write(f, bytes)?;
        }
        std::fs::write(tmp.join(".complete"), b"")
    };
    write().map_err(|e| UnpackFailure(format!("{}: {e}", tmp.display())))?;
    match std::fs::rename(&tmp, &dir) {
        Ok(()) => Ok(dir),
        // Another run got there first: use its copy.
        Err(_) if dir.join(".complete").is_file() => {
            let _ = std::fs::remove_dir_all(&tmp);
            Ok(dir)
        }
        Err(e) => Err(UnpackFailure(format!(
            "{} -> {}: {e}",
            tmp.display(),
            dir.display()
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_copy_has_every_built_in_file_and_unpacks_to_a_working_tree() {
        let files = embedded_files();
        for want in [
            "scenarios/ci.toml",
            "scenarios/smoke.toml",
            "scenes/workcell.toml",
            "scenes/tabletop.toml",
            "objects/everyday.toml",
            "robots/xarm6/xarm6.urdf",
            "schemas/plan.schema.json",
        ] {
            assert!(
                files.iter().any(|(p, _)| p == Path::new(want)),
                "{want} is not embedded"
            );
        }
        let dir = unpack().unwrap();
        // The same bytes as the repository's files.
        let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets");
        for (p, bytes) in &files {
            assert_eq!(
                std::fs::read(dir.join(p)).unwrap(),
                *bytes,
                "{}",
                p.display()
            );
            assert_eq!(
                std::fs::read(repo.join(p)).unwrap(),
                *bytes,
                "{}",
                p.display()
            );
        }
        // A second call reuses the complete copy.
        assert_eq!(unpack().unwrap(), dir);
    }
}
