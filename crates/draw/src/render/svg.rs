//! Drawing a [`Picture`] as an SVG document: the packing clipped to its view, then force lines,
//! strain dots and principal axes over it, a title, a colour bar and a scale bar.

use super::picture::{Outline, Picture};
use super::{Axes, Field};
use polydem_engine::math::{Real, Vec2};
use svg::node::element::{
    ClipPath, Definitions, Group, Line, Polygon, Rectangle, Text as TextElement,
};
use svg::node::Text;
use svg::Document;

const TITLE: f64 = 34.0;
const FOOTER: f64 = 44.0;
const LEGEND: f64 = 150.0;
const PAD: f64 = 10.0;
const FONT: &str = "DejaVu Sans, Verdana, sans-serif";

/// World → pixel mapping of the drawing area.
#[derive(Debug, Clone, Copy)]
struct Frame {
    scale: f64,
    x0: f64,
    y1: f64,
    left: f64,
    top: f64,
}

impl Frame {
    fn px(&self, p: Vec2) -> (f64, f64) {
        (
            self.left + (p.x - self.x0) * self.scale,
            self.top + (self.y1 - p.y) * self.scale,
        )
    }
}

/// The colour of a field value, given the picture's range.
pub fn colour(field: Field, value: Real, (lo, hi): (Real, Real)) -> colorous::Color {
    let t = |v: Real, a: Real, b: Real| {
        if b > a {
            ((v - a) / (b - a)).clamp(0.0, 1.0)
        } else {
            0.5
        }
    };
    match field {
        Field::None => colorous::Color {
            r: 200,
            g: 200,
            b: 200,
        },
        Field::Rotation => {
            let m = lo.abs().max(hi.abs());
            colorous::RED_BLUE.eval_continuous(1.0 - t(value, -m, m))
        }
        Field::KineticEnergy => {
            let floor = (hi * 1e-6).max(lo).max(Real::MIN_POSITIVE);
            colorous::INFERNO.eval_continuous(
                0.1 + 0.9 * t(value.max(floor).ln(), floor.ln(), hi.max(floor).ln()),
            )
        }
        Field::Orientation => colorous::SINEBOW.eval_continuous((value / 180.0).rem_euclid(1.0)),
        Field::Layer | Field::Column => {
            let k = value as usize;
            colorous::TABLEAU10[k % colorous::TABLEAU10.len()]
        }
    }
}

fn hex(c: colorous::Color) -> String {
    format!("#{:x}", c)
}

/// The field's name and unit as a legend title.
fn field_label(field: Field) -> &'static str {
    match field {
        Field::None => "",
        Field::Rotation => "rotation (°)",
        Field::KineticEnergy => "E_k (J)",
        Field::Orientation => "θᵖ (°)",
        Field::Layer => "initial layer",
        Field::Column => "initial column",
    }
}

/// A round scale-bar length: 1, 2 or 5 × 10ᵏ, at most `max`.
pub fn nice_length(max: Real) -> Real {
    let p = 10f64.powf(max.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * p)
        .find(|&l| l <= max)
        .unwrap_or(p)
}

fn label(x: f64, y: f64, size: f64, anchor: &str, text: impl Into<String>) -> TextElement {
    TextElement::new("")
        .set("x", x)
        .set("y", y)
        .set("font-family", FONT)
        .set("font-size", size)
        .set("text-anchor", anchor)
        .add(Text::new(text.into()))
}

fn short(v: Real) -> String {
    if v == 0.0 {
        "0".into()
    } else if (1e-2..1e4).contains(&v.abs()) {
        format!("{v:.3}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .into()
    } else {
        format!("{v:.2e}")
    }
}

/// The SVG document of `pic`, `width` pixels wide (the height follows from the view).
pub fn document(pic: &Picture, width: u32) -> Document {
    let legend = if pic.range.is_some() || !pic.axes.is_empty() {
        LEGEND
    } else {
        0.0
    };
    let draw_w = (width as f64 - legend - 2.0 * PAD).max(50.0);
    let scale = draw_w / pic.view.width();
    let draw_h = pic.view.height() * scale;
    // The axes legend sits below the colour bar; the image grows to hold it.
    let axes_top = TITLE + draw_h.min(320.0) + 30.0;
    let height = (TITLE + draw_h + FOOTER)
        .max(axes_top + 20.0 * pic.axes.len() as f64 + 10.0)
        .ceil();
    let f = Frame {
        scale,
        x0: pic.view.min.x,
        y1: pic.view.max.y,
        left: PAD,
        top: TITLE,
    };
    let mut doc = Document::new()
        .set("width", width)
        .set("height", height)
        .set("viewBox", (0, 0, width, height as u32))
        .add(
            Rectangle::new()
                .set("width", "100%")
                .set("height", "100%")
                .set("fill", "white"),
        )
        .add(
            Definitions::new().add(
                ClipPath::new().set("id", "view").add(
                    Rectangle::new()
                        .set("x", f.left)
                        .set("y", f.top)
                        .set("width", draw_w)
                        .set("height", draw_h),
                ),
            ),
        );

    let scene = Group::new().set("clip-path", "url(#view)");
    let fmax = pic.forces.iter().map(|l| l.magnitude).fold(0.0, Real::max);
    let smax = pic.dots.iter().map(|d| d.strain).fold(0.0, Real::max);
    let scene = outlines(scene, pic, &f);
    let scene = force_lines(scene, pic, &f, fmax);
    let scene = strain_dots(scene, pic, &f, smax);
    let scene = principal_axes(seams(scene, pic, &f), pic, &f);
    doc = doc.add(scene).add(
        Rectangle::new()
            .set("x", f.left)
            .set("y", f.top)
            .set("width", draw_w)
            .set("height", draw_h)
            .set("fill", "none")
            .set("stroke", "#606060")
            .set("stroke-width", 1),
    );

    doc = doc.add(label(
        PAD,
        22.0,
        15.0,
        "start",
        format!("step {}   t = {} s", pic.step, short(pic.time)),
    ));

    doc = scale_bar(
        doc,
        pic,
        (width as f64 - legend, draw_h, scale),
        (fmax, smax),
    );
    legends(doc, pic, width as f64 - legend, (draw_h, axes_top))
}

/// The walls' excluded sides and the particles' outlines, filled by their field value (faded
/// under force lines or strain dots).
fn outlines(mut scene: Group, pic: &Picture, f: &Frame) -> Group {
    for wall in &pic.walls {
        scene = scene.add(
            Polygon::new()
                .set("points", points(f, wall))
                .set("fill", "#b8b8b8")
                .set("stroke", "#404040")
                .set("stroke-width", 1.5),
        );
    }
    let faded = !pic.forces.is_empty() || !pic.dots.is_empty();
    for p in &pic.particles {
        let fill = match (p.value, pic.range) {
            (Some(v), Some(r)) => hex(colour(pic.field, v, r)),
            (None, _) if pic.range.is_some() || pic.field == Field::None => "#9a9a9a".into(),
            _ => "#d8d8d8".into(),
        };
        let opacity = if faded { 0.45 } else { 1.0 };
        match &p.outline {
            Outline::Polygon(v) => {
                scene = scene.add(
                    Polygon::new()
                        .set("points", points(f, v))
                        .set("fill", fill)
                        .set("fill-opacity", opacity)
                        .set("stroke", "#303030")
                        .set("stroke-width", 0.5),
                );
            }
            Outline::Disc {
                centre,
                radius,
                angle,
            } => {
                let (cx, cy) = f.px(*centre);
                let edge = centre + Vec2::new(angle.cos(), angle.sin()) * *radius;
                let (ex, ey) = f.px(edge);
                scene = scene
                    .add(
                        svg::node::element::Circle::new()
                            .set("cx", cx)
                            .set("cy", cy)
                            .set("r", radius * f.scale)
                            .set("fill", fill)
                            .set("fill-opacity", opacity)
                            .set("stroke", "#303030")
                            .set("stroke-width", 0.5),
                    )
                    .add(
                        line()
                            .set("x1", cx)
                            .set("y1", cy)
                            .set("x2", ex)
                            .set("y2", ey)
                            .set("stroke", "#303030")
                            .set("stroke-width", 0.5),
                    );
            }
        }
    }
    scene
}

/// The contact force lines, width ∝ |f| (`fmax` the largest).
fn force_lines(mut scene: Group, pic: &Picture, f: &Frame, fmax: Real) -> Group {
    if fmax > 0.0 {
        let wmax = 0.35 * mean_radius(pic) * f.scale;
        for l in &pic.forces {
            let (x1, y1) = f.px(l.from);
            let (x2, y2) = f.px(l.to);
            scene = scene.add(
                line()
                    .set("x1", x1)
                    .set("y1", y1)
                    .set("x2", x2)
                    .set("y2", y2)
                    .set("stroke", "black")
                    .set("stroke-linecap", "round")
                    .set("stroke-width", force_width(l.magnitude, fmax, wmax)),
            );
        }
    }
    scene
}

/// The contact strain dots, diameter ∝ |f_el|/k_n (`smax` the largest).
fn strain_dots(mut scene: Group, pic: &Picture, f: &Frame, smax: Real) -> Group {
    if smax > 0.0 {
        let dmax = 0.6 * mean_radius(pic) * f.scale;
        for d in &pic.dots {
            let (x, y) = f.px(d.at);
            scene = scene.add(
                svg::node::element::Circle::new()
                    .set("cx", x)
                    .set("cy", y)
                    .set("r", 0.5 * dmax * d.strain / smax)
                    .set("fill", "#c00000"),
            );
        }
    }
    scene
}

/// The periodic seams.
fn seams(mut scene: Group, pic: &Picture, f: &Frame) -> Group {
    if let Some(l) = pic.periodic.0 {
        for x in [0.0, l] {
            scene = scene.add(seam(
                f,
                Vec2::new(x, pic.view.min.y),
                Vec2::new(x, pic.view.max.y),
            ));
        }
    }
    if let Some(l) = pic.periodic.1 {
        for y in [0.0, l] {
            scene = scene.add(seam(
                f,
                Vec2::new(pic.view.min.x, y),
                Vec2::new(pic.view.max.x, y),
            ));
        }
    }
    scene
}

/// The principal axes of the fabric, inertia and stress tensors, crossed at the view's centre.
fn principal_axes(mut scene: Group, pic: &Picture, f: &Frame) -> Group {
    let centre = Vec2::new(
        0.5 * (pic.view.min.x + pic.view.max.x),
        0.5 * (pic.view.min.y + pic.view.max.y),
    );
    let arm = 0.35 * pic.view.width().min(pic.view.height());
    for a in &pic.axes {
        let (major, minor) = a.values;
        let m = major.abs().max(minor.abs());
        if m <= 0.0 {
            continue;
        }
        let th = a.major_angle.to_radians();
        let u = Vec2::new(th.cos(), th.sin());
        let v = Vec2::new(-u.y, u.x);
        for (dir, len) in [(u, major.abs() / m), (v, minor.abs() / m)] {
            let (x1, y1) = f.px(centre - dir * (arm * len));
            let (x2, y2) = f.px(centre + dir * (arm * len));
            scene = scene.add(
                line()
                    .set("x1", x1)
                    .set("y1", y1)
                    .set("x2", x2)
                    .set("y2", y2)
                    .set("stroke", axes_colour(a.kind))
                    .set("stroke-width", 3.0),
            );
        }
    }
    scene
}

/// The scale bar below the view and, at its right, the scale of the force lines or strain dots;
/// `right` is where the legend column begins.
fn scale_bar(
    mut doc: Document,
    pic: &Picture,
    (right, draw_h, scale): (Real, Real, Real),
    (fmax, smax): (Real, Real),
) -> Document {
    // Scale bar: a round length of at most a quarter of the view.
    let bar = nice_length(0.25 * pic.view.width());
    let (y, x0) = (TITLE + draw_h + 22.0, PAD);
    doc = doc
        .add(
            line()
                .set("x1", x0)
                .set("y1", y)
                .set("x2", x0 + bar * scale)
                .set("y2", y)
                .set("stroke", "black")
                .set("stroke-width", 3),
        )
        .add(label(
            x0 + bar * scale + 8.0,
            y + 5.0,
            13.0,
            "start",
            format!("{} m", short(bar)),
        ));
    if fmax > 0.0 {
        doc = doc.add(label(
            right - PAD,
            y + 5.0,
            13.0,
            "end",
            format!("line width ∝ |f|, max {} N", short(fmax)),
        ));
    } else if smax > 0.0 {
        doc = doc.add(label(
            right - PAD,
            y + 5.0,
            13.0,
            "end",
            format!("dot ∝ |f_el|/k_n, max {} m", short(smax)),
        ));
    }

    doc
}

/// The legend column: the colour bar of the field and the key of the principal axes.
fn legends(
    mut doc: Document,
    pic: &Picture,
    right: Real,
    (draw_h, axes_top): (Real, Real),
) -> Document {
    if let Some(range) = pic.range {
        doc = doc.add(colour_bar(pic.field, range, right + 20.0, TITLE, draw_h));
    }
    let mut y = axes_top + 10.0;
    for a in &pic.axes {
        doc = doc
            .add(
                line()
                    .set("x1", right + 20.0)
                    .set("y1", y - 5.0)
                    .set("x2", right + 44.0)
                    .set("y2", y - 5.0)
                    .set("stroke", axes_colour(a.kind))
                    .set("stroke-width", 3),
            )
            .add(label(
                right + 50.0,
                y,
                13.0,
                "start",
                match a.kind {
                    Axes::Fabric => "fabric F",
                    Axes::Inertia => "inertia I",
                    Axes::Stress => "stress σ",
                },
            ));
        y += 20.0;
    }
    doc
}

/// Stroke width (px) of a force line: ∝ |f|, `wmax` for the largest force.
pub fn force_width(magnitude: Real, fmax: Real, wmax: Real) -> Real {
    wmax * magnitude / fmax
}

fn axes_colour(kind: Axes) -> &'static str {
    match kind {
        Axes::Fabric => "#1f4e9e",
        Axes::Inertia => "#2e8b2e",
        Axes::Stress => "#d2691e",
    }
}

/// A line element; lines are never filled (resvg would warn about filling a straight path).
fn line() -> Line {
    Line::new().set("fill", "none")
}

fn seam(f: &Frame, a: Vec2, b: Vec2) -> Line {
    let (x1, y1) = f.px(a);
    let (x2, y2) = f.px(b);
    line()
        .set("x1", x1)
        .set("y1", y1)
        .set("x2", x2)
        .set("y2", y2)
        .set("stroke", "#606060")
        .set("stroke-dasharray", "6 4")
        .set("stroke-width", 1)
}

fn colour_bar(field: Field, (lo, hi): (Real, Real), x: f64, top: f64, height: f64) -> Group {
    let h = height.min(320.0);
    let segments = 64;
    let mut g = Group::new().add(label(x, top + 12.0, 13.0, "start", field_label(field)));
    let (y0, bar_h) = (top + 22.0, h - 22.0);
    let value_at = |s: f64| -> Real {
        if field == Field::KineticEnergy && lo > 0.0 {
            (lo.ln() + s * (hi.ln() - lo.ln())).exp()
        } else if field == Field::Rotation {
            let m = lo.abs().max(hi.abs());
            -m + s * 2.0 * m
        } else {
            lo + s * (hi - lo)
        }
    };
    let categorical = matches!(field, Field::Layer | Field::Column);
    let steps = if categorical {
        (hi - lo) as usize + 1
    } else {
        segments
    };
    for k in 0..steps {
        let s = (k as f64 + 0.5) / steps as f64;
        let v = if categorical {
            lo + k as Real
        } else {
            value_at(s)
        };
        let y = y0 + bar_h * (1.0 - (k + 1) as f64 / steps as f64);
        g = g.add(
            Rectangle::new()
                .set("x", x)
                .set("y", y)
                .set("width", 22)
                .set("height", bar_h / steps as f64 + 0.5)
                .set("fill", hex(colour(field, v, (lo, hi)))),
        );
    }
    let (bottom, top_v) = if categorical {
        (lo, hi)
    } else {
        (value_at(0.0), value_at(1.0))
    };
    g.add(label(x + 28.0, y0 + 10.0, 12.0, "start", short(top_v)))
        .add(label(x + 28.0, y0 + bar_h, 12.0, "start", short(bottom)))
}

fn mean_radius(pic: &Picture) -> Real {
    let (sum, n) = pic
        .particles
        .iter()
        .fold((0.0, 0usize), |(s, n), p| match &p.outline {
            Outline::Disc { radius, .. } => (s + radius, n + 1),
            Outline::Polygon(v) => {
                let c = v.iter().fold(Vec2::zeros(), |a, p| a + p) / v.len() as Real;
                let r = v.iter().map(|p| (p - c).norm()).sum::<Real>() / v.len() as Real;
                (s + r, n + 1)
            }
        });
    if n == 0 {
        0.0
    } else {
        sum / n as Real
    }
}

fn points(f: &Frame, v: &[Vec2]) -> String {
    let mut s = String::with_capacity(v.len() * 16);
    for p in v {
        let (x, y) = f.px(*p);
        s.push_str(&format!("{x:.2},{y:.2} "));
    }
    s
}
