//! Numerical health of a state: the four signs that a run has blown up, each reported with the
//! step, the particles involved, the quantity and its value, and what to change.
//!
//! - A non-finite number anywhere in the state the next step reads (body derivatives, walls,
//!   driven blocks, tangential springs).
//! - A particle that left the box: beyond a wall, or past the driven blocks (see [`escaped`]).
//! - An overlap too deep for the contact model: the overlap area A of a polygon pair over the
//!   smaller particle's area (the model of Sec. 2.2 assumes A small against both, Eq. 2.3); for
//!   discs the lens area over the smaller disc's area, for walls the particle's area beyond the
//!   wall over its own area, so that one threshold means the same for every contact.
//! - Energy growth without driving: when nothing does work on the particles (see [`driver`]),
//!   the energy E_k + stored elastic energy can only fall (damping, sliding) or, undamped, stay;
//!   a run whose energy grows beyond a tolerance has a time step too large for its stiffness
//!   (Sec. 6.1: Δt against t_c, Eq. 2.15).
//! - A kinetic energy that depends on Δt, driven or not: every [`Limits::step_check_every`]
//!   steps, copies of the state stepped at Δt and at Δt/2 over a short window must agree
//!   ([`super::step_check`]). This sees a Δt whose energy is wrong but bounded, which the growth
//!   check cannot see in a driven scene.
//!
//! The stored energy of a polygon contact is the measure of Sec. 2.8, ½ k_n δ² with δ = A/l_c,
//! which is not exactly the work done by the force of Eq. 2.3 (a face contact of length L
//! stores L/l_c times that work): the energy tolerance must therefore be coarse, and the default
//! lets the energy double. A real blow-up grows by orders of magnitude and usually trips the
//! overlap limit first. Under [`crate::contact::NormalModel::Potential`] the force derives from
//! exactly this energy, and the measure is exact.
//!
//! Everything here reads the state and costs one contact-geometry pass; a runner calls
//! [`Monitor::check`] before it keeps a state (each sample and checkpoint), not every step.

use crate::boundary::{BlockVertical, WallControl};
use crate::geometry::clip::ClipBuffer;
use crate::math::{Real, Vec2};
use crate::measure::step_check::{step_error, StepError};
use crate::scene::timestep_info;
use crate::shape::ShapeFamily;
use crate::world::{transform_vertices, World};
use std::fmt;

/// Steps between the overlap passes of a run whose checks skip it in between
/// ([`Monitor::check_without_overlap`], [`Monitor::overlap_due`]).
pub const OVERLAP_EVERY: u64 = 1000;

/// Thresholds of the health check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Largest allowed overlap fraction (overlap area over the smaller particle's area), in
    /// (0, 1].
    pub max_overlap_fraction: Real,
    /// Largest allowed relative growth of the total energy of an undriven scene over its value
    /// when the monitor started watching: E ≤ (1 + g) E_ref. Positive.
    pub max_energy_growth: Real,
    /// Steps between two Δt checks ([`super::step_check`]), at every positive multiple of it;
    /// 0 turns the check off.
    pub step_check_every: u64,
    /// Steps of Δt a Δt check's window spans. Positive.
    pub step_check_window: u64,
    /// Largest allowed departure of the Δt check's kinetic-energy ratio from 1:
    /// 1/(1 + m) ≤ E_k(Δt)/E_k(Δt/2) ≤ 1 + m. Positive.
    pub max_step_error: Real,
}

impl Limits {
    /// Default largest overlap fraction: 0.25. The thesis's compressed packings stay near 10⁻³
    /// (δ/ℓ at p₀ = 320 kN/m, k_n = 1.6·10⁸ N/m), but a soft constant-volume gouge sheared fast
    /// (k_n = 400 N/m, the smoke job at γ ≈ 0.2) reaches 0.1 without blowing up.
    pub const DEFAULT_MAX_OVERLAP_FRACTION: Real = 0.25;
    /// Default energy growth tolerance: 1, the energy may double (see the module docs on why it
    /// is coarse).
    pub const DEFAULT_MAX_ENERGY_GROWTH: Real = 1.0;
    /// Default steps between Δt checks: 100 000, so that the check's 3 × 200 steps cost 0.6 %
    /// of a run, and a day-long run is checked a few hundred times.
    pub const DEFAULT_STEP_CHECK_EVERY: u64 = 100_000;
    /// Default window of a Δt check: 200 steps, 16 t_c at Gear's limit on the Chapter 5 cell,
    /// enough for the half-step copy to shed most of the spurious energy of a Δt too large.
    pub const DEFAULT_STEP_CHECK_WINDOW: u64 = 200;
    /// Default tolerance of the Δt check: 0.1. Where Δt has converged the ratio is within
    /// 10⁻³ of 1 (Gear up to 0.08 t_c on the Chapter 5 cell at λ = 1 and 0.06 t_c at λ = 4, up
    /// to 0.03 t_c on a λ = 4 preparation; velocity Verlet up to 0.2 and 0.12 t_c); one step
    /// up, where E_k is 3–70 times the converged value, it reaches 1.14–6.9, and 21 on the
    /// preparation (measured with `polydem accuracy --step-check`, docs/accuracy.md).
    pub const DEFAULT_MAX_STEP_ERROR: Real = 0.1;
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_overlap_fraction: Self::DEFAULT_MAX_OVERLAP_FRACTION,
            max_energy_growth: Self::DEFAULT_MAX_ENERGY_GROWTH,
            step_check_every: Self::DEFAULT_STEP_CHECK_EVERY,
            step_check_window: Self::DEFAULT_STEP_CHECK_WINDOW,
            max_step_error: Self::DEFAULT_MAX_STEP_ERROR,
        }
    }
}

/// Kinetic energies below this fraction of the state's total energy are rounding, not motion:
/// the Δt check does not compare two copies that are both at rest to this level.
const STEP_CHECK_FLOOR: Real = 1e-12;

/// One contact: a pair of particles, or a particle against a wall.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Contact {
    /// Particles i < j.
    Pair {
        /// Lower particle index.
        i: usize,
        /// Higher particle index.
        j: usize,
    },
    /// A particle and a wall.
    Wall {
        /// Particle index.
        body: usize,
        /// Wall index in scene order.
        wall: usize,
    },
}

impl fmt::Display for Contact {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Contact::Pair { i, j } => write!(f, "particles {i} and {j}"),
            Contact::Wall { body, wall } => write!(f, "particle {body} and wall {wall}"),
        }
    }
}

/// The deepest overlap of a state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Overlap {
    /// Where.
    pub contact: Contact,
    /// Overlap area over the smaller particle's area (a particle's area beyond a wall over its
    /// own area).
    pub fraction: Real,
}

/// What does work on the particles of a scene, the first one found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Driver {
    /// An external load on this particle.
    Load(usize),
    /// A wall that moves at a prescribed velocity, or is pushed by a pressure.
    Wall(usize),
    /// A driven block that moves horizontally, or carries a vertical load.
    Block(usize),
}

impl fmt::Display for Driver {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Driver::Load(k) => write!(f, "the external load on particle {k}"),
            Driver::Wall(w) => write!(f, "wall {w}"),
            Driver::Block(b) => write!(f, "driven block {b}"),
        }
    }
}

/// What drives the scene, if anything: an external load (a constant force, a central or
/// harmonic attraction), a strain-controlled wall with a non-zero velocity, a stress-controlled
/// wall with a non-zero pressure, or a driven block with a non-zero velocity or vertical load.
/// Background damping and fixed or free walls and blocks do no positive work, so a scene with
/// only those is undriven and its energy may not grow.
pub fn driver(w: &World) -> Option<Driver> {
    if let Some(l) = w.loads.first() {
        return Some(Driver::Load(l.body as usize));
    }
    let wall = w.walls.iter().position(|wall| match wall.control {
        WallControl::Velocity(v) => v != 0.0,
        WallControl::Stress { pressure, .. } => pressure != 0.0,
    });
    if let Some(k) = wall {
        return Some(Driver::Wall(k));
    }
    w.blocks
        .iter()
        .position(|b| {
            b.vx != 0.0
                || matches!(b.vertical, BlockVertical::Load { force_y, .. } if force_y != 0.0)
        })
        .map(Driver::Block)
}

/// A place in the state that holds a number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateItem {
    /// Derivative `order` (0 position and angle, 1 velocity, …) of a particle.
    Body {
        /// Particle index.
        body: usize,
        /// Derivative order.
        order: usize,
    },
    /// A wall's offset or one of its derivatives.
    Wall(usize),
    /// A driven block's state.
    Block(usize),
    /// The tangential spring ξ of a pair.
    Spring(Contact),
}

impl fmt::Display for StateItem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StateItem::Body { body, order: 0 } => write!(f, "the position of particle {body}"),
            StateItem::Body { body, order: 1 } => write!(f, "the velocity of particle {body}"),
            StateItem::Body { body, order } => {
                write!(f, "derivative {order} of the position of particle {body}")
            }
            StateItem::Wall(k) => write!(f, "the state of wall {k}"),
            StateItem::Block(k) => write!(f, "the state of driven block {k}"),
            StateItem::Spring(c) => write!(f, "the tangential spring of {c}"),
        }
    }
}

/// The first non-finite number of the state, if any, and its value.
pub fn non_finite(w: &World) -> Option<(StateItem, Real)> {
    for body in 0..w.bodies.len() {
        for (order, v) in w.bodies.derivatives(body).iter().enumerate() {
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Some((StateItem::Body { body, order }, *x));
            }
        }
    }
    for (k, wall) in w.walls.iter().enumerate() {
        if let Some(x) = wall.state.iter().find(|x| !x.is_finite()) {
            return Some((StateItem::Wall(k), *x));
        }
    }
    for (k, b) in w.blocks.iter().enumerate() {
        if let Some(x) = b.state.iter().find(|x| !x.is_finite()) {
            return Some((StateItem::Block(k), *x));
        }
    }
    w.neighbors
        .pairs
        .iter()
        .find(|p| !p.hist.xi.is_finite())
        .map(|p| {
            let c = Contact::Pair {
                i: p.i as usize,
                j: p.j as usize,
            };
            (StateItem::Spring(c), p.hist.xi)
        })
}

/// What holds a particle in: the boundary it left through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Boundary {
    /// A wall, by index in scene order.
    Wall(usize),
    /// The driven blocks, which bound a non-periodic y between their lowest and highest members.
    Blocks,
}

impl fmt::Display for Boundary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Boundary::Wall(k) => write!(f, "wall {k}"),
            Boundary::Blocks => write!(f, "the driven blocks"),
        }
    }
}

impl Boundary {
    /// The other way out besides a step too long: a gap between a block's members, which no
    /// Δt closes.
    fn other_cause(&self) -> &'static str {
        match self {
            Boundary::Wall(_) => "",
            Boundary::Blocks => {
                " (or through a gap between the members of a driven layer, which a smaller Δt does not close and a thicker layer does)"
            }
        }
    }
}

/// A free particle outside the region its boundaries enclose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Escape {
    /// The particle.
    pub body: usize,
    /// Its centre (m).
    pub position: Vec2,
    /// The boundary it is beyond.
    pub boundary: Boundary,
    /// How far beyond, centre to boundary (m).
    pub distance: Real,
}

/// The first free particle that has left the box: its centre on the far side of a wall, or,
/// in a scene with driven blocks and a non-periodic y, more than the largest block member's
/// bounding radius below the lowest block member or above the highest. A contact force never
/// pushes a particle through a closed boundary; it got there in one step too long for its
/// stiffness, through a neighbour it overlapped deeply, or, past driven blocks, through a gap
/// between their members. Periodic axes and open sides bound nothing.
pub fn escaped(w: &World) -> Option<Escape> {
    let b = &w.bodies;
    let mut member = vec![false; b.len()];
    for k in w.blocks.iter().flat_map(|bl| bl.members.iter()) {
        member[*k as usize] = true;
    }
    let free = || (0..b.len()).filter(|&k| !member[k]);
    for k in free() {
        let r = b.position(k);
        for (i, wall) in w.walls.iter().enumerate() {
            let beyond = wall.state[0] - wall.normal.dot(&r);
            if beyond > 0.0 {
                return Some(Escape {
                    body: k,
                    position: r,
                    boundary: Boundary::Wall(i),
                    distance: beyond,
                });
            }
        }
    }
    if w.blocks.is_empty() || w.periodic.ly.is_some() {
        return None;
    }
    let (mut lo, mut hi, mut reach) = (Real::INFINITY, Real::NEG_INFINITY, 0.0 as Real);
    for k in (0..b.len()).filter(|&k| member[k]) {
        let y = b.position(k).y;
        lo = lo.min(y);
        hi = hi.max(y);
        reach = reach.max(b.radius[k]);
    }
    free().find_map(|k| {
        let r = b.position(k);
        let distance = (lo - reach - r.y).max(r.y - hi - reach);
        (distance > 0.0).then_some(Escape {
            body: k,
            position: r,
            boundary: Boundary::Blocks,
            distance,
        })
    })
}

/// Area of a disc of radius `a` beyond a line at distance a − δ from its centre (a circular
/// segment of depth δ).
fn segment_area(a: Real, delta: Real) -> Real {
    let delta = delta.clamp(0.0, 2.0 * a);
    let h = a - delta;
    a * a * (h / a).clamp(-1.0, 1.0).acos() - h * (2.0 * a * delta - delta * delta).max(0.0).sqrt()
}

/// Area of the lens where discs of radii `a` and `b` at distance `d` overlap.
fn lens_area(a: Real, b: Real, d: Real) -> Real {
    if d >= a + b {
        return 0.0;
    }
    if d <= (a - b).abs() {
        let r = a.min(b);
        return std::f64::consts::PI * r * r;
    }
    let ca = ((d * d + a * a - b * b) / (2.0 * d * a)).clamp(-1.0, 1.0);
    let cb = ((d * d + b * b - a * a) / (2.0 * d * b)).clamp(-1.0, 1.0);
    let k = ((-d + a + b) * (d + a - b) * (d - a + b) * (d + a + b))
        .max(0.0)
        .sqrt();
    a * a * ca.acos() + b * b * cb.acos() - 0.5 * k
}

/// Area of the part of the convex polygon `verts` (counter-clockwise) on the far side of the
/// wall {x : n̂·x ≥ s}, i.e. where n̂·x < s.
fn area_beyond(verts: &[Vec2], n: Vec2, s: Real) -> Real {
    let m = verts.len();
    let mut twice = 0.0;
    let mut prev: Option<Vec2> = None;
    let mut first: Option<Vec2> = None;
    let mut push = |p: Vec2| {
        if let Some(q) = prev {
            twice += crate::math::cross(q, p);
        } else {
            first = Some(p);
        }
        prev = Some(p);
    };
    for k in 0..m {
        let (a, b) = (verts[k], verts[(k + 1) % m]);
        let (da, db) = (s - n.dot(&a), s - n.dot(&b));
        if da > 0.0 {
            push(a);
        }
        if (da > 0.0) != (db > 0.0) {
            let t = da / (da - db);
            push(a + (b - a) * t);
        }
    }
    if let (Some(q), Some(p)) = (prev, first) {
        twice += crate::math::cross(q, p);
    }
    0.5 * twice.abs()
}

/// The deepest overlap of the state, pairs and walls, as a fraction of the smaller particle's
/// area; `None` when nothing overlaps.
pub fn max_overlap(w: &World) -> Option<Overlap> {
    let b = &w.bodies;
    let mut verts = Vec::new();
    if w.family == ShapeFamily::Polygon {
        transform_vertices(b, &mut verts);
    }
    let mut buf = ClipBuffer::default();
    let mut best: Option<Overlap> = None;
    let mut consider = |contact: Contact, fraction: Real| {
        if best.is_none_or(|o| fraction > o.fraction) {
            best = Some(Overlap { contact, fraction });
        }
    };
    for p in &w.neighbors.pairs {
        let Some((g, _)) = w.pair_geometry(p, &verts, &mut buf) else {
            continue;
        };
        let (i, j) = (p.i as usize, p.j as usize);
        let smaller = b.area[i].min(b.area[j]);
        let area = match w.family {
            ShapeFamily::Polygon => g.overlap,
            ShapeFamily::Disc => lens_area(
                b.radius[i],
                b.radius[j],
                b.radius[i] + b.radius[j] - g.overlap,
            ),
        };
        consider(Contact::Pair { i, j }, area / smaller);
    }
    for (wall, wl) in w.walls.iter().enumerate() {
        let (n, s) = (wl.normal, wl.state[0]);
        for k in 0..b.len() {
            let depth = s - n.dot(&b.position(k)) + b.radius[k];
            if depth <= 0.0 {
                continue;
            }
            let area = match w.family {
                ShapeFamily::Polygon => area_beyond(
                    &verts[b.vertex_start[k] as usize..b.vertex_start[k + 1] as usize],
                    n,
                    s,
                ),
                ShapeFamily::Disc => segment_area(b.radius[k], depth),
            };
            if area > 0.0 {
                consider(Contact::Wall { body: k, wall }, area / b.area[k]);
            }
        }
    }
    best
}

/// The total energy of a state and its largest single share.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnergyBalance {
    /// Kinetic energy of the particles and of the walls that have a mass (J).
    pub kinetic: Real,
    /// Elastic energy stored in the pair contacts, Σ ½ (k_n δ² + k_t ξ²) (J, Sec. 2.8).
    pub stored_pairs: Real,
    /// Elastic energy stored in the wall contacts, Σ ½ k_n δ² over penetrating vertices (J).
    pub stored_walls: Real,
    /// The particle or contact holding the most energy, and how much (J).
    pub largest: Option<(Share, Real)>,
}

impl EnergyBalance {
    /// Kinetic plus stored energy (J).
    pub fn total(&self) -> Real {
        self.kinetic + self.stored_pairs + self.stored_walls
    }
}

/// Who holds a share of the energy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Share {
    /// A particle's kinetic energy.
    Particle(usize),
    /// A contact's stored energy.
    Contact(Contact),
}

impl fmt::Display for Share {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Share::Particle(k) => write!(f, "the kinetic energy of particle {k}"),
            Share::Contact(c) => write!(f, "the stored energy of {c}"),
        }
    }
}

/// E_k (translational and rotational, Eq. 6.1) of every particle and massive wall plus the
/// elastic energy stored in pair and wall contacts.
pub fn energy_balance(w: &World) -> EnergyBalance {
    let b = &w.bodies;
    let mat = &w.material;
    let mut e = EnergyBalance {
        kinetic: 0.0,
        stored_pairs: 0.0,
        stored_walls: 0.0,
        largest: None,
    };
    let note = |largest: &mut Option<(Share, Real)>, who: Share, x: Real| {
        if largest.is_none_or(|(_, y)| x > y) {
            *largest = Some((who, x));
        }
    };
    for k in 0..b.len() {
        let d = b.kin[k][1];
        let ek = 0.5 * b.mass[k] * (d.x * d.x + d.y * d.y) + 0.5 * b.inertia[k] * d.z * d.z;
        e.kinetic += ek;
        note(&mut e.largest, Share::Particle(k), ek);
    }
    for wl in &w.walls {
        if let WallControl::Stress { mass, .. } = wl.control {
            e.kinetic += 0.5 * mass * wl.state[1] * wl.state[1];
        }
    }
    let mut verts = Vec::new();
    if w.family == ShapeFamily::Polygon {
        transform_vertices(b, &mut verts);
    }
    let mut buf = ClipBuffer::default();
    for p in &w.neighbors.pairs {
        let Some((g, delta)) = w.pair_geometry(p, &verts, &mut buf) else {
            continue;
        };
        let delta = w.energy_measure(p, &g, delta);
        let s = 0.5 * (mat.kn * delta * delta + mat.kt * p.hist.xi * p.hist.xi);
        e.stored_pairs += s;
        let c = Contact::Pair {
            i: p.i as usize,
            j: p.j as usize,
        };
        note(&mut e.largest, Share::Contact(c), s);
    }
    for (wall, wl) in w.walls.iter().enumerate() {
        let (n, s) = (wl.normal, wl.state[0]);
        for k in 0..b.len() {
            let r = b.position(k);
            if n.dot(&r) - s >= b.radius[k] {
                continue;
            }
            let mut stored = 0.0;
            match w.family {
                ShapeFamily::Polygon => {
                    let v = &verts[b.vertex_start[k] as usize..b.vertex_start[k + 1] as usize];
                    crate::geometry::contact_polygon_wall::for_each_penetrating_vertex(
                        v,
                        n,
                        s,
                        |_, d| stored += 0.5 * mat.kn * d * d,
                    );
                }
                ShapeFamily::Disc => {
                    if let Some(d) =
                        crate::geometry::contact_disc_wall::disc_wall(r, b.radius[k], n, s)
                    {
                        stored += 0.5 * mat.kn * d * d;
                    }
                }
            }
            e.stored_walls += stored;
            note(
                &mut e.largest,
                Share::Contact(Contact::Wall { body: k, wall }),
                stored,
            );
        }
    }
    e
}

/// What to change when a run fails its health check: Δt against the contact time t_c of two
/// mean particles (Eq. 2.15, as [`timestep_info`] reports it) and a smaller fraction to try.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeStepAdvice {
    /// Δt / t_c of the run.
    pub dt_over_tc: Real,
    /// t_c (s).
    pub contact_time: Real,
    /// The fraction of t_c to try: a quarter of the present one, at most t_c/20, rounded down
    /// to one significant digit.
    pub suggested: Real,
}

impl TimeStepAdvice {
    /// The advice for world `w`.
    pub fn of(w: &World) -> Self {
        let info = timestep_info(w);
        let f = info.dt / info.contact_time;
        let target = (0.25 * f).min(0.05);
        let suggested = if target > 0.0 && target.is_finite() {
            let e = (10.0 as Real).powf(target.log10().floor());
            (target / e).floor().max(1.0) * e
        } else {
            target
        };
        Self {
            dt_over_tc: f,
            contact_time: info.contact_time,
            suggested,
        }
    }
}

impl fmt::Display for TimeStepAdvice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let digits = if self.suggested > 0.0 && self.suggested.is_finite() {
            (-self.suggested.log10().floor()).max(0.0) as usize
        } else {
            2
        };
        write!(
            f,
            "Δt = {:.3} t_c (t_c = {:.4e} s for two mean particles): try Δt ≤ {:.*} t_c",
            self.dt_over_tc, self.contact_time, digits, self.suggested
        )
    }
}

/// A state that failed its health check.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HealthError {
    /// A number in the state is NaN or infinite.
    #[error("step {step}: {item} is {value} (not finite); {advice}")]
    NonFinite {
        /// Step of the state.
        step: u64,
        /// Where.
        item: StateItem,
        /// The value found.
        value: Real,
        /// What to change.
        advice: TimeStepAdvice,
    },
    /// A particle left the box.
    #[error(
        "step {step}: particle {} left the box: its centre ({:.4e}, {:.4e}) m is {:.4e} m beyond {}{}; {advice}",
        escape.body,
        escape.position.x,
        escape.position.y,
        escape.distance,
        escape.boundary,
        escape.boundary.other_cause()
    )]
    Escaped {
        /// Step of the state.
        step: u64,
        /// Which particle, where.
        escape: Escape,
        /// What to change.
        advice: TimeStepAdvice,
    },
    /// An overlap deeper than the limit.
    #[error(
        "step {step}: the overlap of {} is {:.4} of the smaller particle's area, above the limit max_overlap_fraction = {limit}; {advice}",
        overlap.contact,
        overlap.fraction
    )]
    Overlap {
        /// Step of the state.
        step: u64,
        /// Where and how deep.
        overlap: Overlap,
        /// The limit.
        limit: Real,
        /// What to change.
        advice: TimeStepAdvice,
    },
    /// The energy of an undriven scene grew beyond the tolerance.
    #[error(
        "step {step}: the total energy E_k + stored = {energy:.4e} J of an undriven scene is {:.3} times the {reference:.4e} J of step {reference_step}, above the limit 1 + max_energy_growth = {}{}; {advice}",
        energy / reference,
        1.0 + limit,
        largest.map(|(s, x)| format!(" (largest share: {s}, {x:.4e} J)")).unwrap_or_default()
    )]
    EnergyGrowth {
        /// Step of the state.
        step: u64,
        /// Its total energy (J).
        energy: Real,
        /// The reference energy (J).
        reference: Real,
        /// The step the reference was taken at.
        reference_step: u64,
        /// The tolerance.
        limit: Real,
        /// The particle or contact holding the most energy.
        largest: Option<(Share, Real)>,
        /// What to change.
        advice: TimeStepAdvice,
    },
    /// Halving Δt changes the kinetic energy beyond the tolerance: the result depends on Δt.
    #[error(
        "step {step}: the mean kinetic energy over the next {} steps is {:.4e} J at this Δt and {:.4e} J at Δt/2 (ratio {:.3}, outside 1/(1 + max_step_error) … 1 + max_step_error = {}): the results depend on Δt; {advice}",
        error.steps,
        error.kinetic,
        error.kinetic_half,
        error.ratio(),
        1.0 + limit
    )]
    StepDependent {
        /// Step of the state.
        step: u64,
        /// What the two copies measured.
        error: StepError,
        /// The tolerance.
        limit: Real,
        /// What to change.
        advice: TimeStepAdvice,
    },
}

impl HealthError {
    /// The step of the state that failed.
    pub fn step(&self) -> u64 {
        match self {
            HealthError::NonFinite { step, .. }
            | HealthError::Escaped { step, .. }
            | HealthError::Overlap { step, .. }
            | HealthError::EnergyGrowth { step, .. }
            | HealthError::StepDependent { step, .. } => *step,
        }
    }
}

/// The health check of a run, holding the energy reference of the undriven stretch it watches.
///
/// The reference is the energy at the first check of a stretch without a [`driver`]; it is
/// dropped while the scene is driven and taken anew when driving stops. It is not part of the
/// world: a runner that resumes from a checkpoint restores it with [`Monitor::resume`].
#[derive(Debug, Clone, PartialEq)]
pub struct Monitor {
    limits: Limits,
    reference: Option<(u64, Real)>,
}

impl Monitor {
    /// A monitor with these thresholds and no energy reference yet.
    pub fn new(limits: Limits) -> Self {
        Self {
            limits,
            reference: None,
        }
    }

    /// A monitor continuing where one that reported [`Monitor::reference`] left off: a run
    /// resumed from a checkpoint keeps the energy reference of the uninterrupted run, so that
    /// it is judged at the same step against the same value.
    pub fn resume(limits: Limits, reference: Option<(u64, Real)>) -> Self {
        Self { limits, reference }
    }

    /// The thresholds.
    pub fn limits(&self) -> Limits {
        self.limits
    }

    /// The energy reference (step, J), while the scene is undriven.
    pub fn reference(&self) -> Option<(u64, Real)> {
        self.reference
    }

    /// Whether [`Monitor::check`] runs the Δt check at `step`: a caller that checks less often
    /// checks at these steps too, so that the outcome does not depend on its other cadences.
    pub fn step_check_due(&self, step: u64) -> bool {
        let every = self.limits.step_check_every;
        every > 0 && step > 0 && step % every == 0
    }

    /// Check `w`: finite, every free particle inside the box, overlaps below the limit,
    /// (undriven) energy within the tolerance of the reference, and, at the steps
    /// [`Monitor::step_check_due`] names, a kinetic energy that does not depend on Δt. The first
    /// failure found is returned, in that order.
    pub fn check(&mut self, w: &World) -> Result<(), HealthError> {
        self.check_parts(w, true)
    }

    /// [`Monitor::check`] without the overlap pass, which clips every listed pair and costs
    /// about a step: for the checks between two full ones, e.g. at the samples of a run that
    /// samples every few dozen steps, where the pass alone would take several per cent of the
    /// run. A state that overlaps too far is still caught at the next full check, and a caller
    /// that stores results makes a full check first.
    pub fn check_without_overlap(&mut self, w: &World) -> Result<(), HealthError> {
        self.check_parts(w, false)
    }

    /// Whether a caller that checks at `step`, and checks every `every` steps, makes the full
    /// check there: at the first of its checks in each window of [`OVERLAP_EVERY`] steps, so
    /// that a run samples overlaps at least that often and at the same steps when resumed.
    pub fn overlap_due(step: u64, every: u64) -> bool {
        step % OVERLAP_EVERY < every.max(1)
    }

    fn check_parts(&mut self, w: &World, overlap: bool) -> Result<(), HealthError> {
        let step = w.step_count();
        if let Some((item, value)) = non_finite(w) {
            return Err(HealthError::NonFinite {
                step,
                item,
                value,
                advice: TimeStepAdvice::of(w),
            });
        }
        if let Some(escape) = escaped(w) {
            return Err(HealthError::Escaped {
                step,
                escape,
                advice: TimeStepAdvice::of(w),
            });
        }
        if let Some(o) = overlap.then(|| max_overlap(w)).flatten() {
            if o.fraction.is_nan() || o.fraction > self.limits.max_overlap_fraction {
                return Err(HealthError::Overlap {
                    step,
                    overlap: o,
                    limit: self.limits.max_overlap_fraction,
                    advice: TimeStepAdvice::of(w),
                });
            }
        }
        if driver(w).is_some() {
            self.reference = None;
        } else {
            self.check_growth(w)?;
        }
        if self.step_check_due(step) {
            let floor = STEP_CHECK_FLOOR * energy_balance(w).total();
            let error = step_error(w, self.limits.step_check_window.max(1));
            let m = self.limits.max_step_error;
            let (k, kh) = (error.kinetic, error.kinetic_half);
            let departs = if k.max(kh) <= floor {
                false
            } else {
                let r = k.max(floor) / kh.max(floor);
                !(r <= 1.0 + m && r * (1.0 + m) >= 1.0)
            };
            if departs {
                return Err(HealthError::StepDependent {
                    step,
                    error,
                    limit: m,
                    advice: TimeStepAdvice::of(w),
                });
            }
        }
        Ok(())
    }

    /// The growth check of an undriven state: the reference taken at the first check, the
    /// energy of later ones within (1 + g) of it.
    fn check_growth(&mut self, w: &World) -> Result<(), HealthError> {
        let step = w.step_count();
        let e = energy_balance(w);
        let energy = e.total();
        match self.reference {
            None => self.reference = Some((step, energy)),
            Some((reference_step, reference)) => {
                if energy > (1.0 + self.limits.max_energy_growth) * reference {
                    return Err(HealthError::EnergyGrowth {
                        step,
                        energy,
                        reference,
                        reference_step,
                        limit: self.limits.max_energy_growth,
                        largest: e.largest,
                        advice: TimeStepAdvice::of(w),
                    });
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boundary::{BodyLoad, LoadKind, Wall};
    use crate::contact::DampingSpec;
    use crate::math::Vec3;
    use crate::scene::{MaterialSpec, ParticleShape, ParticleSpec, SceneBuilder, TimeStep};
    use crate::shape::{ConvexPolygon, Disc};

    fn material() -> MaterialSpec {
        MaterialSpec {
            kn: 1.0e6,
            kt_over_kn: 1.0 / 3.0,
            mu: 0.5,
            damping: DampingSpec::Viscosity {
                nu_n: 0.0,
                nu_t: 0.0,
            },
            nu_b: 0.0,
            density: 1000.0,
            thickness: 0.01,
        }
    }

    fn square(c: Vec2, side: Real) -> ParticleSpec {
        let h = side / 2.0;
        let v = [
            c + Vec2::new(-h, -h),
            c + Vec2::new(h, -h),
            c + Vec2::new(h, h),
            c + Vec2::new(-h, h),
        ];
        let (poly, centre) = ConvexPolygon::from_world(&v).expect("square");
        ParticleSpec::new(ParticleShape::Polygon(poly), centre)
    }

    fn disc(c: Vec2, r: Real) -> ParticleSpec {
        ParticleSpec::new(ParticleShape::Disc(Disc::new(r).expect("disc")), c)
    }

    fn world(particles: Vec<ParticleSpec>, walls: Vec<Wall>) -> World {
        let mut sb = SceneBuilder::new(material(), TimeStep::FractionOfContactTime(0.02));
        sb.particles = particles;
        sb.walls = walls;
        let mut w = sb.build().expect("scene");
        w.refresh_neighbors();
        w
    }

    #[test]
    fn overlap_fraction_of_polygons_is_the_area_over_the_smaller_particle() {
        // A unit-cm square overlapping a 2 cm square by a 0.3 cm strip: A = 0.3·1 cm².
        let w = world(
            vec![
                square(Vec2::new(0.0, 0.0), 0.02),
                square(Vec2::new(0.012, 0.0), 0.01),
            ],
            vec![],
        );
        let o = max_overlap(&w).expect("overlap");
        assert_eq!(o.contact, Contact::Pair { i: 0, j: 1 });
        assert!((o.fraction - 0.3).abs() < 1e-9, "{}", o.fraction);
        let err = Monitor::new(Limits::default())
            .check(&w)
            .expect_err("0.3 > 0.25");
        let text = err.to_string();
        assert!(matches!(err, HealthError::Overlap { step: 0, .. }));
        assert!(
            text.contains("particles 0 and 1") && text.contains("0.3000") && text.contains("t_c"),
            "{text}"
        );
        let mut lax = Monitor::new(Limits {
            max_overlap_fraction: 0.35,
            ..Limits::default()
        });
        assert!(lax.check(&w).is_ok());
    }

    #[test]
    fn overlap_fraction_of_discs_is_the_lens_area_over_the_smaller_disc() {
        let (a, b, d) = (0.01, 0.005, 0.012);
        let w = world(
            vec![disc(Vec2::zeros(), a), disc(Vec2::new(d, 0.0), b)],
            vec![],
        );
        let o = max_overlap(&w).expect("overlap");
        let exact = lens_area(a, b, d) / (std::f64::consts::PI * b * b);
        assert!((o.fraction - exact).abs() < 1e-12);
        // The lens of two equal discs at distance r: 2π/3 − √3/2 in units of r².
        let lens = lens_area(1.0, 1.0, 1.0);
        assert!((lens - (2.0 * std::f64::consts::PI / 3.0 - 0.75f64.sqrt())).abs() < 1e-12);
        assert_eq!(lens_area(1.0, 0.5, 0.2), std::f64::consts::PI * 0.25);
        assert_eq!(lens_area(1.0, 0.5, 1.6), 0.0);
    }

    #[test]
    fn overlap_fraction_with_a_wall_is_the_area_beyond_it() {
        let floor = Wall::new(
            Vec2::zeros(),
            Vec2::new(0.0, 1.0),
            WallControl::Velocity(0.0),
        );
        // A 1 cm square sunk 0.3 cm into the floor, a disc of radius 0.5 cm sunk by its radius.
        let w = world(
            vec![square(Vec2::new(0.0, 0.002), 0.01)],
            vec![floor.clone()],
        );
        let o = max_overlap(&w).expect("overlap");
        assert_eq!(o.contact, Contact::Wall { body: 0, wall: 0 });
        assert!((o.fraction - 0.3).abs() < 1e-9, "{}", o.fraction);
        let w = world(vec![disc(Vec2::new(0.0, 0.0), 0.005)], vec![floor]);
        let o = max_overlap(&w).expect("overlap");
        assert!((o.fraction - 0.5).abs() < 1e-12, "{}", o.fraction);
        assert!((segment_area(1.0, 2.0) - std::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn a_non_finite_number_is_named_with_its_particle() {
        let mut w = world(
            vec![
                square(Vec2::new(0.0, 0.0), 0.01),
                square(Vec2::new(0.05, 0.0), 0.01),
            ],
            vec![],
        );
        assert_eq!(non_finite(&w), None);
        w.set_derivative(1, 2, Vec3::new(0.0, Real::NAN, 0.0));
        let (item, value) = non_finite(&w).expect("NaN");
        assert_eq!(item, StateItem::Body { body: 1, order: 2 });
        assert!(value.is_nan());
        let err = Monitor::new(Limits::default()).check(&w).expect_err("NaN");
        let text = err.to_string();
        assert!(
            text.contains("particle 1") && text.contains("NaN"),
            "{text}"
        );
        w.set_velocity(0, Vec3::new(Real::INFINITY, 0.0, 0.0));
        assert_eq!(
            non_finite(&w).map(|(i, _)| i),
            Some(StateItem::Body { body: 0, order: 1 })
        );
    }

    #[test]
    fn energy_may_not_grow_in_an_undriven_scene() {
        let mut w = world(
            vec![
                disc(Vec2::zeros(), 0.005),
                disc(Vec2::new(0.0099, 0.0), 0.005),
            ],
            vec![],
        );
        assert_eq!(driver(&w), None);
        let e0 = energy_balance(&w);
        assert!((e0.stored_pairs - 0.5 * 1.0e6 * 1e-8).abs() < 1e-12);
        assert_eq!(
            e0.largest.map(|s| s.0),
            Some(Share::Contact(Contact::Pair { i: 0, j: 1 }))
        );
        let mut m = Monitor::new(Limits::default());
        m.check(&w).expect("reference");
        assert_eq!(m.reference(), Some((0, e0.total())));
        // A kinetic energy of 1.5 times the stored one: E = 2.5 E_0 > 2 E_0.
        let v = (1.5 * e0.total() / (0.5 * w.bodies().mass(1))).sqrt();
        w.set_velocity(1, Vec3::new(0.0, v, 0.0));
        let err = m.check(&w).expect_err("growth");
        let text = err.to_string();
        assert!(matches!(err, HealthError::EnergyGrowth { .. }), "{text}");
        assert!(
            text.contains("2.500 times") && text.contains("particle 1"),
            "{text}"
        );
        w.set_velocity(1, Vec3::new(0.0, 0.5 * v, 0.0));
        assert!(m.check(&w).is_ok());
    }

    /// Energy growing by 30 % of the start's per check: the uninterrupted monitor stops at
    /// 2.2 E_0; one resumed from the reference it reported at 1.6 E_0 stops at the same state,
    /// where a fresh reference taken at the resume would let it pass.
    #[test]
    fn a_resumed_monitor_judges_as_the_uninterrupted_one() {
        let mut w = world(
            vec![
                disc(Vec2::zeros(), 0.005),
                disc(Vec2::new(0.0099, 0.0), 0.005),
            ],
            vec![],
        );
        let e0 = energy_balance(&w).total();
        let mass = w.bodies().mass(1);
        let at = |w: &mut World, factor: Real| {
            let v = ((factor - 1.0) * e0 / (0.5 * mass)).sqrt();
            w.set_velocity(1, Vec3::new(0.0, v, 0.0));
        };
        let factors = [1.0, 1.3, 1.6, 1.9, 2.2];
        let judge = |m: &mut Monitor, w: &mut World, f: &[Real]| -> Option<Real> {
            f.iter().copied().find(|&x| {
                at(w, x);
                m.check(w).is_err()
            })
        };
        let mut whole = Monitor::new(Limits::default());
        assert_eq!(judge(&mut whole, &mut w, &factors), Some(2.2));
        let mut before = Monitor::new(Limits::default());
        assert_eq!(judge(&mut before, &mut w, &factors[..3]), None);
        let mut resumed = Monitor::resume(Limits::default(), before.reference());
        assert_eq!(resumed, before);
        assert_eq!(judge(&mut resumed, &mut w, &factors[3..]), Some(2.2));
        let mut fresh = Monitor::new(Limits::default());
        assert_eq!(judge(&mut fresh, &mut w, &factors[2..]), None);
    }

    #[test]
    fn a_driven_scene_has_no_energy_reference() {
        let mut w = world(
            vec![
                disc(Vec2::zeros(), 0.005),
                disc(Vec2::new(0.02, 0.0), 0.005),
            ],
            vec![Wall::new(
                Vec2::new(0.0, -0.01),
                Vec2::new(0.0, 1.0),
                WallControl::Velocity(0.0),
            )],
        );
        assert_eq!(driver(&w), None);
        w.set_loads(vec![BodyLoad {
            body: 1,
            kind: LoadKind::Force(Vec2::new(1.0, 0.0)),
        }]);
        assert_eq!(driver(&w), Some(Driver::Load(1)));
        let mut m = Monitor::new(Limits::default());
        m.check(&w).expect("healthy");
        assert_eq!(m.reference(), None);
        w.set_loads(vec![]);
        w.set_wall_control(0, WallControl::Velocity(1e-3));
        assert_eq!(driver(&w), Some(Driver::Wall(0)));
        w.set_wall_control(
            0,
            WallControl::Stress {
                pressure: 0.0,
                mass: 1.0,
                length: crate::boundary::WallLength::Fixed(1.0),
            },
        );
        assert_eq!(driver(&w), None);
    }

    #[test]
    fn a_particle_beyond_a_wall_has_left_the_box() {
        let wall = || {
            Wall::new(
                Vec2::new(0.0, -0.01),
                Vec2::new(0.0, 1.0),
                WallControl::Velocity(0.0),
            )
        };
        let inside = world(vec![disc(Vec2::zeros(), 0.005)], vec![wall()]);
        assert_eq!(escaped(&inside), None);
        let mut w = world(
            vec![
                disc(Vec2::zeros(), 0.005),
                disc(Vec2::new(0.03, -0.025), 0.005),
            ],
            vec![wall()],
        );
        let e = escaped(&w).expect("escaped");
        assert_eq!((e.body, e.boundary), (1, Boundary::Wall(0)));
        assert!((e.distance - 0.015).abs() < 1e-12, "{e:?}");
        let err = Monitor::new(Limits::default())
            .check(&w)
            .expect_err("flagged");
        assert!(matches!(err, HealthError::Escaped { .. }));
        let text = err.to_string();
        assert!(
            text.contains("particle 1 left the box") && text.contains("beyond wall 0"),
            "{text}"
        );
        w.bodies.kin[1][0].y = 0.0;
        assert_eq!(escaped(&w), None);
    }

    #[test]
    fn a_particle_past_the_driven_blocks_has_left_the_box() {
        let mut w = crate::scene::slow_shear(&crate::scene::SlowShearConfig {
            nx: 6,
            ny: 4,
            ..Default::default()
        })
        .expect("cell");
        assert_eq!(escaped(&w), None);
        let members: Vec<usize> = w
            .blocks
            .iter()
            .flat_map(|b| b.members.iter().map(|&k| k as usize))
            .collect();
        let free = (0..w.bodies.len())
            .find(|k| !members.contains(k))
            .expect("a gouge particle");
        let top = members
            .iter()
            .map(|&k| w.bodies.position(k).y + w.bodies.radius[k])
            .fold(Real::NEG_INFINITY, Real::max);
        w.bodies.kin[free][0].y = top - 1e-4;
        assert_eq!(escaped(&w), None, "inside the reach of the top row");
        w.bodies.kin[free][0].y = top + 0.02;
        let e = escaped(&w).expect("escaped");
        assert_eq!((e.body, e.boundary), (free, Boundary::Blocks));
        let text = Monitor::new(Limits::default())
            .check(&w)
            .expect_err("flagged")
            .to_string();
        assert!(
            text.contains("beyond the driven blocks (or through a gap") && text.contains("try Δt"),
            "{text}"
        );
        // A member of a block is the boundary, never an escapee.
        let mut moved = w.clone();
        moved.bodies.kin[free][0].y = 0.0;
        moved.bodies.kin[members[0]][0].y += 0.05;
        assert_eq!(escaped(&moved), None);
    }

    #[test]
    fn the_advice_is_a_smaller_fraction_of_the_contact_time() {
        let mut w = world(vec![disc(Vec2::zeros(), 0.005)], vec![]);
        let tc = timestep_info(&w).contact_time;
        w.set_dt(0.3 * tc);
        let a = TimeStepAdvice::of(&w);
        assert!((a.dt_over_tc - 0.3).abs() < 1e-12);
        assert_eq!(a.to_string().split(": ").last(), Some("try Δt ≤ 0.05 t_c"));
        w.set_dt(0.01 * tc);
        let a = TimeStepAdvice::of(&w);
        assert_eq!(a.to_string().split(": ").last(), Some("try Δt ≤ 0.002 t_c"));
    }
}
