//! A sequence of pictures as one animated PNG (APNG): every browser plays it, an image viewer
//! without APNG support shows its first frame, and it needs no codec beyond the `png` crate.
//!
//! The frames of an animation must not jump: [`share_frame`] gives every picture the union of
//! their views (a biaxial sample shrinks inside the first frame's box, a shear cell's walls
//! move inside the outermost position) and one colour scale, so a colour means the same value
//! in every frame.

use super::{svg_to_rgba, Picture, RenderError};
use std::io::Write;

/// Why an animation could not be written.
#[derive(Debug, thiserror::Error)]
pub enum AnimationError {
    /// No frames.
    #[error("an animation needs at least one frame")]
    Empty,
    /// A frame could not be drawn.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// Frames of different pixel sizes (a bug: [`share_frame`] makes them equal).
    #[error("frame {frame} is {got:?} pixels, the animation {want:?}")]
    Size {
        /// Index of the frame.
        frame: usize,
        /// Its size.
        got: (u32, u32),
        /// The first frame's size.
        want: (u32, u32),
    },
    /// The PNG encoder failed (e.g. writing to the file).
    #[error("encoding the animated PNG: {0}")]
    Encode(#[from] png::EncodingError),
}

/// Give every picture the union of their views and of their colour ranges.
pub fn share_frame(pictures: &mut [Picture]) {
    let Some(first) = pictures.first() else {
        return;
    };
    let mut view = first.view;
    let mut range = first.range;
    for p in pictures.iter().skip(1) {
        view.min = view.min.inf(&p.view.min);
        view.max = view.max.sup(&p.view.max);
        range = match (range, p.range) {
            (Some(a), Some(b)) => Some((a.0.min(b.0), a.1.max(b.1))),
            (a, b) => a.or(b),
        };
    }
    for p in pictures.iter_mut() {
        p.view = view;
        if p.range.is_some() {
            p.range = range;
        }
    }
}

/// Write `frames`, in order, `width` pixels wide, to `out` as an APNG that loops forever at
/// `fps` frames per second. Each frame is drawn only when it is encoded; call [`share_frame`]
/// first so that they have one size.
pub fn write_apng<W: Write>(
    out: W,
    frames: &[Picture],
    width: u32,
    fps: u16,
) -> Result<(), AnimationError> {
    let draw = |p: &Picture| svg_to_rgba(&super::to_svg(p, width));
    let first = frames.first().ok_or(AnimationError::Empty)?;
    let (width, height, pixels) = draw(first)?;
    let mut encoder = png::Encoder::new(out, width, height);
    encoder.set_color(png::ColorType::Rgba);
    encoder.set_depth(png::BitDepth::Eight);
    let count = u32::try_from(frames.len()).unwrap_or(u32::MAX);
    encoder.set_animated(count, 0)?;
    encoder.set_frame_delay(1, fps.max(1))?;
    let mut writer = encoder.write_header()?;
    writer.write_image_data(&pixels)?;
    for (k, picture) in frames.iter().enumerate().skip(1) {
        let (w, h, pixels) = draw(picture)?;
        if (w, h) != (width, height) {
            return Err(AnimationError::Size {
                frame: k,
                got: (w, h),
                want: (width, height),
            });
        }
        writer.write_image_data(&pixels)?;
    }
    writer.finish()?;
    Ok(())
}
