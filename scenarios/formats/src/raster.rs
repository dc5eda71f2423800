//! SVG to PNG for the sweep's plots, with [`resvg`](https://docs.rs/resvg) (linebender's SVG
//! renderer: pure Rust, no system graphics stack); the labels use the system's sans-serif fonts
//! (DejaVu Sans, which `scripts/setup.sh` installs, or whichever face the machine has).

use std::sync::Arc;

use resvg::{tiny_skia, usvg};

use crate::FormatsError;

/// Fonts loaded once, for any number of plots.
pub struct Rasteriser {
    options: usvg::Options<'static>,
}

impl Default for Rasteriser {
    fn default() -> Self {
        Self::new()
    }
}

impl Rasteriser {
    /// Loads the system fonts and picks the sans-serif family.
    pub fn new() -> Self {
        let mut db = usvg::fontdb::Database::new();
        db.load_system_fonts();
        let families: Vec<String> = db
            .faces()
            .filter_map(|f| f.families.first().map(|(n, _)| n.clone()))
            .collect();
        let pick = ["DejaVu Sans", "Liberation Sans", "Arial", "Noto Sans"]
            .into_iter()
            .find(|want| families.iter().any(|f| f == want))
            .map(str::to_string)
            .or_else(|| families.first().cloned());
        match &pick {
            Some(f) => db.set_sans_serif_family(f.clone()),
            None => tracing::warn!("no system fonts: PNG plots will have no labels"),
        }
        let options = usvg::Options {
            fontdb: Arc::new(db),
            ..Default::default()
        };
        Self { options }
    }

    /// The SVG document `svg` as a PNG at `scale` times its size.
    pub fn png(&self, svg: &str, scale: f32) -> Result<Vec<u8>, FormatsError> {
        let svg_error = |m: String| FormatsError::Svg(m);
        let tree =
            usvg::Tree::from_str(svg, &self.options).map_err(|e| svg_error(e.to_string()))?;
        let size = tree
            .size()
            .to_int_size()
            .scale_by(scale)
            .ok_or_else(|| svg_error("empty SVG".into()))?;
        let mut pixmap = tiny_skia::Pixmap::new(size.width(), size.height())
            .ok_or_else(|| svg_error("image too large".into()))?;
        resvg::render(
            &tree,
            tiny_skia::Transform::from_scale(scale, scale),
            &mut pixmap.as_mut(),
        );
        pixmap.encode_png().map_err(|e| svg_error(e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plot_rasterises_with_its_shapes_in_place() {
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" width="40" height="20">
            <rect width="100%" height="100%" fill="white"/>
            <rect x="20" y="0" width="20" height="20" fill="#ff0000"/></svg>"##;
        let png = Rasteriser::new().png(svg, 2.0).unwrap();
        let dec = png::Decoder::new(std::io::Cursor::new(png));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size().unwrap()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (80, 40));
        let px = |x: usize, y: usize| &buf[(y * 80 + x) * 4..(y * 80 + x) * 4 + 3];
        assert_eq!(px(10, 20), &[255, 255, 255]);
        assert_eq!(px(70, 20), &[255, 0, 0]);
        assert!(Rasteriser::new().png("<svg", 1.0).is_err());
    }
}
