//! What a picture of a packing shows, in world coordinates: particle outlines with a value each,
//! walls, force lines, contact strain dots and principal axes. Built from the engine's state and
//! measurements only; drawing it is [`super::svg`]'s job.

use super::{Axes, Field, Options};
use polydem_engine::math::{Real, Vec2};
use polydem_engine::measure::{
    contact_points, fabric, mean_inertia, particle_orientation, stress_parts, ContactPoint, Tensor2,
};
use polydem_engine::shape::ShapeFamily;
use polydem_engine::World;

/// An axis-aligned rectangle of the world (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Lower-left corner.
    pub min: Vec2,
    /// Upper-right corner.
    pub max: Vec2,
}

impl Rect {
    /// Width (m).
    pub fn width(&self) -> Real {
        self.max.x - self.min.x
    }

    /// Height (m).
    pub fn height(&self) -> Real {
        self.max.y - self.min.y
    }

    fn corners(&self) -> [Vec2; 4] {
        [
            self.min,
            Vec2::new(self.max.x, self.min.y),
            self.max,
            Vec2::new(self.min.x, self.max.y),
        ]
    }
}

/// A particle's outline in the world frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Outline {
    /// Polygon vertices, counter-clockwise.
    Polygon(Vec<Vec2>),
    /// A disc, with its angle so that a radius line shows its rotation.
    Disc {
        /// Centre.
        centre: Vec2,
        /// Radius.
        radius: Real,
        /// Angle θ (rad).
        angle: Real,
    },
}

/// One drawn copy of a particle (a particle across a periodic seam is drawn twice).
#[derive(Debug, Clone, PartialEq)]
pub struct Particle {
    /// Body index in the world.
    pub body: usize,
    /// Outline, at the drawn image.
    pub outline: Outline,
    /// The field's value, `None` for a driven (wall-layer) particle or the field `none`.
    pub value: Option<Real>,
}

/// A line between two centroids carrying a contact force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceLine {
    /// Centroid of i (drawn image).
    pub from: Vec2,
    /// Centroid of j, through the minimum image.
    pub to: Vec2,
    /// |f| (N), elastic plus viscous.
    pub magnitude: Real,
}

/// A dot at a contact point, its diameter ∝ the contact's elastic deformation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrainDot {
    /// Contact point.
    pub at: Vec2,
    /// Elastic deformation |f_el| / k_n (m): the overlap δ (A/l_c for polygons) and the
    /// tangential spring k_t ξ / k_n combined.
    pub strain: Real,
}

/// The principal axes of one mean tensor, drawn as a cross.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrincipalAxes {
    /// Which tensor.
    pub kind: Axes,
    /// (major, minor) principal values.
    pub values: (Real, Real),
    /// Direction of the major axis (degrees from +x).
    pub major_angle: Real,
}

/// Everything a rendered frame shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Picture {
    /// The world rectangle drawn.
    pub view: Rect,
    /// Particles in body order, images after their body.
    pub particles: Vec<Particle>,
    /// Each wall's excluded side, clipped to the view (polygons in the world frame).
    pub walls: Vec<Vec<Vec2>>,
    /// Periodic lengths (L_x, L_y), for the seam marks.
    pub periodic: (Option<Real>, Option<Real>),
    /// Force lines, when asked for.
    pub forces: Vec<ForceLine>,
    /// Contact strain dots, when asked for.
    pub dots: Vec<StrainDot>,
    /// Principal axes of the asked-for tensors.
    pub axes: Vec<PrincipalAxes>,
    /// The field and the range of its values (min, max); `None` when nothing is coloured.
    pub range: Option<(Real, Real)>,
    /// Coloured field.
    pub field: Field,
    /// Step of the state.
    pub step: u64,
    /// Time of the state (s).
    pub time: Real,
}

/// Why a picture cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum PictureError {
    /// The world has no particles.
    #[error("the state has no particles to draw")]
    Empty,
    /// A coordinate is not finite (a blown-up run).
    #[error("body {0} has a non-finite position: the state blew up and cannot be drawn")]
    NonFinite(usize),
    /// The reference state does not belong to the same packing.
    #[error("the reference state has {reference} particles, the state {state}")]
    Reference {
        /// Bodies in the reference.
        reference: usize,
        /// Bodies in the state.
        state: usize,
    },
}

impl Picture {
    /// The picture of `w` as `opt` asks. `reference` is the run's earliest kept state, which the
    /// fields `rotation` (accumulated since then) and `layer` (stripes of the initial height,
    /// as the thesis draws shear bands) are measured from; without it the state is its own
    /// reference, i.e. rotation is the angle θ itself and layers are today's heights.
    pub fn new(w: &World, reference: Option<&World>, opt: &Options) -> Result<Self, PictureError> {
        check_drawable(w, reference)?;
        let per = w.periodic();
        let values = field_values(w, reference, opt);

        let (particles, lo, hi) = particles(w, &values);
        let margin = 0.01 * (hi - lo).max();
        let mut view = Rect {
            min: lo - Vec2::new(margin, margin),
            max: hi + Vec2::new(margin, margin),
        };
        if let Some(l) = per.lx {
            view.min.x = 0.0;
            view.max.x = l;
        }
        if let Some(l) = per.ly {
            view.min.y = 0.0;
            view.max.y = l;
        }
        let walls = w
            .walls()
            .iter()
            .filter_map(|wall| {
                let poly = outside(&view.corners(), wall.normal(), wall.offset());
                (poly.len() >= 3).then_some(poly)
            })
            .collect();

        let contacts = if opt.forces || opt.strain_dots || opt.axes.contains(&Axes::Fabric) {
            contact_points(w)
        } else {
            Vec::new()
        };
        let (forces, dots) = forces_and_dots(w, &contacts, opt);
        let axes = opt
            .axes
            .iter()
            .map(|&kind| {
                let t = tensor(w, &contacts, kind, view);
                PrincipalAxes {
                    kind,
                    values: t.principal(),
                    major_angle: t.major_angle(),
                }
            })
            .collect();
        let range = range(&particles);
        Ok(Self {
            view,
            particles,
            walls,
            periodic: (per.lx, per.ly),
            forces,
            dots,
            axes,
            range: range.filter(|_| opt.field != Field::None),
            field: opt.field,
            step: w.step_count(),
            time: w.time(),
        })
    }
}

/// A state can be drawn: it has bodies, all at finite places, and as many as its reference.
fn check_drawable(w: &World, reference: Option<&World>) -> Result<(), PictureError> {
    let b = w.bodies();
    let n = b.len();
    if n == 0 {
        return Err(PictureError::Empty);
    }
    if let Some(r) = reference {
        if r.bodies().len() != n {
            return Err(PictureError::Reference {
                reference: r.bodies().len(),
                state: n,
            });
        }
    }
    if let Some(k) = (0..n).find(|&k| {
        let p = b.position(k);
        !(p.x.is_finite() && p.y.is_finite() && b.angle(k).is_finite())
    }) {
        return Err(PictureError::NonFinite(k));
    }
    Ok(())
}

/// Each body's outline at its wrapped position and at each periodic image it reaches into the
/// box, with its field value (none for a driven wall-layer particle), and the extent of the
/// wrapped outlines.
fn particles(w: &World, values: &[Option<Real>]) -> (Vec<Particle>, Vec2, Vec2) {
    let b = w.bodies();
    let per = w.periodic();
    let mut particles = Vec::with_capacity(b.len());
    let mut lo = Vec2::new(Real::INFINITY, Real::INFINITY);
    let mut hi = -lo;
    for (k, &value) in values.iter().enumerate() {
        let outline = outline(w, k);
        let (olo, ohi) = extent(&outline);
        let wrapped = per.wrap(b.position(k)) - b.position(k);
        let outline = translated(&outline, wrapped);
        let (olo, ohi) = (olo + wrapped, ohi + wrapped);
        lo = lo.inf(&olo);
        hi = hi.sup(&ohi);
        let value = if b.is_driven(k) { None } else { value };
        for shift in images(per.lx, per.ly, olo, ohi) {
            particles.push(Particle {
                body: k,
                outline: translated(&outline, shift),
                value,
            });
        }
    }
    (particles, lo, hi)
}

/// The force lines (centroid to centroid, with the force's magnitude) and the contact strain
/// dots `opt` asks for, each at every periodic image that reaches into the box.
fn forces_and_dots(
    w: &World,
    contacts: &[ContactPoint],
    opt: &Options,
) -> (Vec<ForceLine>, Vec<StrainDot>) {
    let b = w.bodies();
    let per = w.periodic();
    let mut forces = Vec::new();
    let mut dots = Vec::new();
    for c in contacts {
        let from = per.wrap(b.position(c.i as usize));
        let shift = from - b.position(c.i as usize);
        if opt.forces {
            let to = from + c.branch;
            let magnitude = (c.elastic + c.viscous).norm();
            for s in images(per.lx, per.ly, from.inf(&to), from.sup(&to)) {
                forces.push(ForceLine {
                    from: from + s,
                    to: to + s,
                    magnitude,
                });
            }
        }
        if opt.strain_dots {
            let at = c.point + shift;
            for s in images(per.lx, per.ly, at, at) {
                dots.push(StrainDot {
                    at: at + s,
                    strain: c.elastic.norm() / w.material().kn,
                });
            }
        }
    }
    (forces, dots)
}

fn tensor(w: &World, contacts: &[ContactPoint], kind: Axes, view: Rect) -> Tensor2 {
    match kind {
        Axes::Fabric => fabric(w, contacts),
        Axes::Inertia => mean_inertia(w),
        Axes::Stress => stress_parts(&contact_points(w), view.width() * view.height()).total(),
    }
}

/// The value of the chosen field for every body.
fn field_values(w: &World, reference: Option<&World>, opt: &Options) -> Vec<Option<Real>> {
    let b = w.bodies();
    let n = b.len();
    match opt.field {
        Field::None => vec![None; n],
        Field::Rotation => (0..n)
            .map(|k| {
                let start = reference.map_or(0.0, |r| r.bodies().angle(k));
                Some((b.angle(k) - start).to_degrees())
            })
            .collect(),
        Field::KineticEnergy => (0..n)
            .map(|k| {
                let v = b.velocity(k);
                let om = b.angular_velocity(k);
                Some(0.5 * b.mass(k) * v.norm_squared() + 0.5 * b.inertia(k) * om * om)
            })
            .collect(),
        Field::Orientation => (0..n).map(|k| Some(particle_orientation(w, k))).collect(),
        Field::Layer => stripes(reference.unwrap_or(w), opt.layers, |p| p.y),
        Field::Column => stripes(reference.unwrap_or(w), opt.layers, |p| p.x),
    }
}

/// The stripe, of `count` equal stripes across the free particles' span of `coordinate` in
/// `reference`, that each particle's centroid lies in there.
fn stripes(
    reference: &World,
    count: usize,
    coordinate: impl Fn(Vec2) -> Real,
) -> Vec<Option<Real>> {
    let rb = reference.bodies();
    let n = rb.len();
    let (lo, hi) =
        (0..n)
            .filter(|&k| !rb.is_driven(k))
            .fold((Real::INFINITY, Real::NEG_INFINITY), |a, k| {
                let c = coordinate(rb.position(k));
                (a.0.min(c), a.1.max(c))
            });
    let count = count.max(1) as Real;
    (0..n)
        .map(|k| {
            let t = if hi > lo {
                (coordinate(rb.position(k)) - lo) / (hi - lo)
            } else {
                0.0
            };
            Some((t * count).floor().clamp(0.0, count - 1.0))
        })
        .collect()
}

fn range(particles: &[Particle]) -> Option<(Real, Real)> {
    let mut it = particles.iter().filter_map(|p| p.value);
    let first = it.next()?;
    Some(it.fold((first, first), |(a, b), v| (a.min(v), b.max(v))))
}

fn outline(w: &World, k: usize) -> Outline {
    let b = w.bodies();
    match w.family() {
        ShapeFamily::Polygon => Outline::Polygon(w.world_vertices(k)),
        ShapeFamily::Disc => Outline::Disc {
            centre: b.position(k),
            radius: b.radius(k),
            angle: b.angle(k),
        },
    }
}

fn extent(o: &Outline) -> (Vec2, Vec2) {
    match o {
        Outline::Polygon(v) => v.iter().fold(
            (
                Vec2::repeat(Real::INFINITY),
                Vec2::repeat(Real::NEG_INFINITY),
            ),
            |(lo, hi), p| (lo.inf(p), hi.sup(p)),
        ),
        Outline::Disc { centre, radius, .. } => (
            centre - Vec2::new(*radius, *radius),
            centre + Vec2::new(*radius, *radius),
        ),
    }
}

fn translated(o: &Outline, s: Vec2) -> Outline {
    match o {
        Outline::Polygon(v) => Outline::Polygon(v.iter().map(|p| p + s).collect()),
        Outline::Disc {
            centre,
            radius,
            angle,
        } => Outline::Disc {
            centre: centre + s,
            radius: *radius,
            angle: *angle,
        },
    }
}

/// The shifts at which something spanning [lo, hi] (inside or just across the periodic box) is
/// drawn: itself, and its image on the other side of every seam it crosses.
fn images(lx: Option<Real>, ly: Option<Real>, lo: Vec2, hi: Vec2) -> Vec<Vec2> {
    let axis = |l: Option<Real>, lo: Real, hi: Real| -> Vec<Real> {
        match l {
            Some(l) if lo < 0.0 => vec![0.0, l],
            Some(l) if hi > l => vec![0.0, -l],
            _ => vec![0.0],
        }
    };
    let mut out = Vec::new();
    for sx in axis(lx, lo.x, hi.x) {
        for sy in axis(ly, lo.y, hi.y) {
            out.push(Vec2::new(sx, sy));
        }
    }
    out
}

/// The part of the convex polygon `poly` on the wall's excluded side {x : n̂·x < s}.
fn outside(poly: &[Vec2], normal: Vec2, offset: Real) -> Vec<Vec2> {
    let d: Vec<Real> = poly.iter().map(|p| offset - normal.dot(p)).collect();
    let mut out = Vec::new();
    for k in 0..poly.len() {
        let k1 = (k + 1) % poly.len();
        if d[k] >= 0.0 {
            out.push(poly[k]);
        }
        if (d[k] >= 0.0) != (d[k1] >= 0.0) {
            let t = d[k] / (d[k] - d[k1]);
            out.push(poly[k] + (poly[k1] - poly[k]) * t);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wall_excludes_the_side_its_normal_points_away_from() {
        let square = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
        ];
        // Floor at y = 0.25 with the domain above it.
        let out = outside(&square, Vec2::new(0.0, 1.0), 0.25);
        let area: Real = (0..out.len())
            .map(|k| {
                let (p, q) = (out[k], out[(k + 1) % out.len()]);
                0.5 * (p.x * q.y - q.x * p.y)
            })
            .sum();
        assert!((area - 0.25).abs() < 1e-12, "{area}");
    }

    #[test]
    fn a_particle_across_the_seam_is_drawn_on_both_sides() {
        let l = Some(1.0);
        assert_eq!(
            images(l, None, Vec2::new(0.2, 0.0), Vec2::new(0.4, 1.0)).len(),
            1
        );
        let both = images(l, None, Vec2::new(0.9, 0.0), Vec2::new(1.1, 1.0));
        assert_eq!(both, vec![Vec2::zeros(), Vec2::new(-1.0, 0.0)]);
        assert_eq!(
            images(l, l, Vec2::new(-0.1, -0.1), Vec2::new(0.1, 0.1)).len(),
            4
        );
    }
}
