//! Pictures of packings: a state drawn as SVG, and as PNG by rasterising that SVG (resvg), so
//! both formats show exactly the same drawing.
//!
//! [`picture`] turns a world into what is to be drawn (outlines with a colour value, walls,
//! periodic images, force lines as in the thesis's Figs. 3.16 and 4.19, contact strain dots as
//! in Fig. 5.6d, principal axes of the mean fabric, inertia and stress tensors); [`svg`] draws
//! it with a colour bar and a scale bar. Rendering stays out of the engine crate: it only reads
//! the engine's state and measurements.

pub mod animation;
pub mod picture;
pub mod svg;

pub use picture::{Picture, PictureError};

use std::sync::OnceLock;

/// What colours the particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Field {
    /// Nothing: every particle grey.
    None,
    /// Rotation accumulated since the reference state (degrees), as in Fig. 5.6c: a diverging
    /// map, red counter-clockwise (positive), blue clockwise.
    Rotation,
    /// Kinetic energy ½ m v² + ½ I ω² of each particle (J), on a logarithmic map spanning six
    /// decades below the largest.
    KineticEnergy,
    /// Orientation θᵖ of the long axis (degrees in [0, 180), Sec. 2.8), on a cyclic map.
    Orientation,
    /// Horizontal stripe of the particle in the reference state: compaction, dilation and
    /// mixing across the height show as the stripes' widths and their mingling.
    Layer,
    /// Vertical stripe of the particle in the reference state: under shear along x the
    /// stripes tilt with the displacement profile and kink where a shear band runs.
    Column,
}

/// Which mean tensor's principal axes are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Axes {
    /// Fabric tensor ⟨F⟩ (Eq. 2.17).
    Fabric,
    /// Inertia tensor ⟨I⟩ (Eq. 2.19).
    Inertia,
    /// Stress σ over the drawn area (Eq. 2.21).
    Stress,
}

/// What a picture shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Colouring field.
    pub field: Field,
    /// Number of stripes of [`Field::Layer`] and [`Field::Column`].
    pub layers: usize,
    /// Draw the force network: centroid to centroid, width ∝ |f|.
    pub forces: bool,
    /// Draw a dot at every contact, its diameter ∝ the elastic deformation.
    pub strain_dots: bool,
    /// Principal axes to draw.
    pub axes: Vec<Axes>,
    /// Width of the image (px).
    pub width: u32,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            field: Field::Rotation,
            layers: 8,
            forces: false,
            strain_dots: false,
            axes: Vec::new(),
            width: 1000,
        }
    }
}

/// A drawing that could not be turned into an image.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The state cannot be drawn.
    #[error(transparent)]
    Picture(#[from] PictureError),
    /// The SVG did not rasterise (a bug: the SVG is ours).
    #[error("rasterising the SVG: {0}")]
    Raster(String),
}

/// The SVG text of a picture.
pub fn to_svg(pic: &Picture, width: u32) -> String {
    svg::document(pic, width).to_string()
}

/// Rasterise SVG text to PNG bytes at its own pixel size. Text uses the system's fonts (e.g.
/// DejaVu Sans, loaded once per process); without any, the labels are left out and the drawing
/// is otherwise the same.
pub fn svg_to_png(svg_text: &str) -> Result<Vec<u8>, RenderError> {
    rasterise(svg_text)?
        .encode_png()
        .map_err(|e| RenderError::Raster(e.to_string()))
}

/// Rasterise SVG text to straight (not premultiplied) RGBA rows at its own pixel size:
/// (width, height, pixels).
pub fn svg_to_rgba(svg_text: &str) -> Result<(u32, u32, Vec<u8>), RenderError> {
    let pixmap = rasterise(svg_text)?;
    let rgba = pixmap
        .pixels()
        .iter()
        .flat_map(|p| {
            let c = p.demultiply();
            [c.red(), c.green(), c.blue(), c.alpha()]
        })
        .collect();
    Ok((pixmap.width(), pixmap.height(), rgba))
}

fn rasterise(svg_text: &str) -> Result<resvg::tiny_skia::Pixmap, RenderError> {
    static OPTIONS: OnceLock<resvg::usvg::Options<'static>> = OnceLock::new();
    let opt = OPTIONS.get_or_init(|| {
        let mut o = resvg::usvg::Options::default();
        let db = o.fontdb_mut();
        db.load_system_fonts();
        // The generic family (which plotters writes) maps to DejaVu Sans where installed,
        // else to whatever face the system has.
        let family = db
            .faces()
            .flat_map(|f| f.families.iter().map(|(name, _)| name.clone()))
            .min_by_key(|name| (name != "DejaVu Sans", name.clone()));
        if let Some(family) = family {
            db.set_sans_serif_family(family);
        }
        o
    });
    let tree = resvg::usvg::Tree::from_str(svg_text, opt)
        .map_err(|e| RenderError::Raster(e.to_string()))?;
    let size = tree.size().to_int_size();
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| RenderError::Raster(format!("empty image {size:?}")))?;
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::default(),
        &mut pixmap.as_mut(),
    );
    Ok(pixmap)
}
