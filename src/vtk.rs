//! ParaView files of a run (VTK XML PolyData, written by `vtkio`): per state, the particles as
//! polygon cells with their fields and the contacts as lines between centroids with their forces,
//! and a `.pvd` collection of each over time, the layout DEM users know from LIGGGHTS, YADE and
//! MercuryDPM.
//!
//! Particles are written at their positions wrapped into the periodic box (no images); a contact
//! is a line from i's wrapped centroid to j's through the minimum image, so a contact across a
//! seam sticks out of the box. Discs are written as regular polygons of [`DISC_SIDES`] sides.

use polydem_engine::math::{Real, Vec2};
use polydem_engine::measure::{contact_points, particle_orientation};
use polydem_engine::shape::ShapeFamily;
use polydem_engine::World;
use std::path::Path;
use vtkio::model::{
    Attribute, Attributes, ByteOrder, DataSet, PolyDataPiece, Version, VertexNumbers, Vtk,
};

/// Sides of the polygon a disc is written as.
pub const DISC_SIDES: usize = 32;

/// A VTK file that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {reason}")]
pub struct VtkError {
    /// The file.
    pub path: String,
    /// What went wrong.
    pub reason: String,
}

fn polydata(
    title: &str,
    points: Vec<f64>,
    polys: Option<VertexNumbers>,
    lines: Option<VertexNumbers>,
    cell: Vec<Attribute>,
) -> Vtk {
    Vtk {
        version: Version::new(),
        title: title.to_string(),
        byte_order: ByteOrder::LittleEndian,
        file_path: None,
        data: DataSet::inline(PolyDataPiece {
            points: points.into(),
            verts: None,
            lines,
            polys,
            strips: None,
            data: Attributes {
                point: Vec::new(),
                cell,
            },
        }),
    }
}

fn export(vtk: Vtk, path: &Path) -> Result<(), VtkError> {
    let err = |reason: String| VtkError {
        path: path.display().to_string(),
        reason,
    };
    let mut bytes = Vec::new();
    vtk.write_xml(&mut bytes)
        .map_err(|e| err(format!("{e:?}")))?;
    let mut text = String::from_utf8(bytes).map_err(|e| err(e.to_string()))?;
    // vtkio leaves out the counts of an empty piece, which VTK's reader requires.
    if text.contains("<Piece>") {
        text = text.replacen(
            "<Piece>",
            r#"<Piece NumberOfPoints="0" NumberOfVerts="0" NumberOfLines="0" NumberOfStrips="0" NumberOfPolys="0">"#,
            1,
        );
    }
    std::fs::write(path, text).map_err(|e| err(e.to_string()))
}

/// Write the particles of `w` to `path` (`.vtp`): one polygon cell per particle with the cell
/// fields `id`, `velocity` (m/s), `angular_velocity` (rad/s), `rotation` (rad, since
/// `reference` when given, else θ), `kinetic_energy` (J), `orientation` (°, θᵖ of Sec. 2.8) and
/// `driven` (1 for a wall-layer particle).
pub fn write_particles(w: &World, reference: Option<&World>, path: &Path) -> Result<(), VtkError> {
    let b = w.bodies();
    let per = w.periodic();
    let n = b.len();
    let mut points = Vec::new();
    let mut connectivity = Vec::new();
    let mut offsets = Vec::with_capacity(n);
    let push = |p: Vec2, points: &mut Vec<f64>| {
        points.extend_from_slice(&[p.x, p.y, 0.0]);
        (points.len() / 3 - 1) as u64
    };
    for k in 0..n {
        let shift = per.wrap(b.position(k)) - b.position(k);
        let outline: Vec<Vec2> = match w.family() {
            ShapeFamily::Polygon => w.world_vertices(k),
            ShapeFamily::Disc => (0..DISC_SIDES)
                .map(|s| {
                    let t = b.angle(k) + std::f64::consts::TAU * s as Real / DISC_SIDES as Real;
                    b.position(k) + Vec2::new(t.cos(), t.sin()) * b.radius(k)
                })
                .collect(),
        };
        for p in outline {
            connectivity.push(push(p + shift, &mut points));
        }
        offsets.push(connectivity.len() as u64);
    }
    let velocity: Vec<f64> = (0..n)
        .flat_map(|k| {
            let v = b.velocity(k);
            [v.x, v.y, 0.0]
        })
        .collect();
    let scalar = |name: &str, f: &dyn Fn(usize) -> f64| {
        Attribute::scalars(name, 1).with_data((0..n).map(f).collect::<Vec<f64>>())
    };
    let cell = vec![
        Attribute::scalars("id", 1).with_data((0..n as u64).collect::<Vec<u64>>()),
        Attribute::vectors("velocity").with_data(velocity),
        scalar("angular_velocity", &|k| b.angular_velocity(k)),
        scalar("rotation", &|k| {
            b.angle(k) - reference.map_or(0.0, |r| r.bodies().angle(k))
        }),
        scalar("kinetic_energy", &|k| {
            let (v, om) = (b.velocity(k), b.angular_velocity(k));
            0.5 * b.mass(k) * v.norm_squared() + 0.5 * b.inertia(k) * om * om
        }),
        scalar("orientation", &|k| particle_orientation(w, k)),
        scalar("driven", &|k| f64::from(u8::from(b.is_driven(k)))),
    ];
    let polys = VertexNumbers::XML {
        connectivity,
        offsets,
    };
    export(
        polydata(
            &format!("polydem particles, step {}", w.step_count()),
            points,
            Some(polys),
            None,
            cell,
        ),
        path,
    )
}

/// Write the contacts of `w` to `path` (`.vtp`): one line cell per touching pair, centroid to
/// centroid, with the cell fields `force` (N, on j: elastic plus viscous), `normal_force` and
/// `tangential_force` (N, components of the elastic force along n̂ and t̂), `sliding` (1 at the
/// Coulomb limit) and the pair `i`, `j`.
pub fn write_contacts(w: &World, path: &Path) -> Result<(), VtkError> {
    let b = w.bodies();
    let per = w.periodic();
    let contacts = contact_points(w);
    let mut points = Vec::with_capacity(6 * contacts.len());
    for c in &contacts {
        let from = per.wrap(b.position(c.i as usize));
        let to = from + c.branch;
        points.extend_from_slice(&[from.x, from.y, 0.0, to.x, to.y, 0.0]);
    }
    let m = contacts.len() as u64;
    let lines = VertexNumbers::XML {
        connectivity: (0..2 * m).collect(),
        offsets: (1..=m).map(|k| 2 * k).collect(),
    };
    let force: Vec<f64> = contacts
        .iter()
        .flat_map(|c| {
            let f = c.elastic + c.viscous;
            [f.x, f.y, 0.0]
        })
        .collect();
    let tangent = |c: &polydem_engine::measure::ContactPoint| Vec2::new(c.normal.y, -c.normal.x);
    let cell = vec![
        Attribute::vectors("force").with_data(force),
        Attribute::scalars("normal_force", 1).with_data(
            contacts
                .iter()
                .map(|c| c.elastic.dot(&c.normal))
                .collect::<Vec<f64>>(),
        ),
        Attribute::scalars("tangential_force", 1).with_data(
            contacts
                .iter()
                .map(|c| c.elastic.dot(&tangent(c)))
                .collect::<Vec<f64>>(),
        ),
        Attribute::scalars("sliding", 1).with_data(
            contacts
                .iter()
                .map(|c| u8::from(c.sliding))
                .collect::<Vec<u8>>(),
        ),
        Attribute::scalars("i", 1).with_data(contacts.iter().map(|c| c.i).collect::<Vec<u32>>()),
        Attribute::scalars("j", 1).with_data(contacts.iter().map(|c| c.j).collect::<Vec<u32>>()),
    ];
    export(
        polydata(
            &format!("polydem contacts, step {}", w.step_count()),
            points,
            None,
            Some(lines),
            cell,
        ),
        path,
    )
}

/// The `.pvd` collection listing `(time, file)` frames, files relative to the collection's
/// folder, so that ParaView opens the whole time series at once.
pub fn write_collection(path: &Path, frames: &[(f64, String)]) -> Result<(), VtkError> {
    use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
    let err = |e: &dyn std::fmt::Display| VtkError {
        path: path.display().to_string(),
        reason: e.to_string(),
    };
    let mut xml = quick_xml::Writer::new_with_indent(Vec::new(), b' ', 2);
    let mut put = |e: Event| xml.write_event(e).map_err(|e| err(&e));
    put(Event::Decl(BytesDecl::new("1.0", None, None)))?;
    put(Event::Start(BytesStart::new("VTKFile").with_attributes([
        ("type", "Collection"),
        ("version", "0.1"),
        ("byte_order", "LittleEndian"),
    ])))?;
    put(Event::Start(BytesStart::new("Collection")))?;
    for (time, file) in frames {
        let t = format!("{time:e}");
        put(Event::Empty(BytesStart::new("DataSet").with_attributes([
            ("timestep", t.as_str()),
            ("group", ""),
            ("part", "0"),
            ("file", file.as_str()),
        ])))?;
    }
    put(Event::End(BytesEnd::new("Collection")))?;
    put(Event::End(BytesEnd::new("VTKFile")))?;
    let bytes = xml.into_inner();
    std::fs::write(path, bytes).map_err(|e| err(&e))
}
