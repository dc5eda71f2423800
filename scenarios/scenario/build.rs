//! Rebuilds the crate when a built-in asset changes: `include_dir!` (see `src/assets.rs`) embeds
//! folders of `assets/`, but on stable Rust Cargo does not learn which files it read, so every
//! file and folder under `assets/` is declared here.

use std::path::Path;

fn track(p: &Path) {
    println!("cargo:rerun-if-changed={}", p.display());
    if let Ok(entries) = std::fs::read_dir(p) {
        for e in entries.flatten() {
            track(&e.path());
        }
    }
}

fn main() {
    track(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets"));
    println!("cargo:rerun-if-changed=build.rs");
}
