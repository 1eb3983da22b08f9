//! ParaView files of a run (VTK XML PolyData, little-endian, arrays base64-encoded after a 64-bit byte count as VTK's
//! `format="binary"` reads them): per state, the particles as
//! polygon cells with their fields and the contacts as lines between centroids with their forces,
//! and a `.pvd` collection of each over time, the layout DEM users know from LIGGGHTS, YADE and
//! MercuryDPM.
//!
//! Particles are written at their positions wrapped into the periodic box (no images); a contact
//! is a line from i's wrapped centroid to j's through the minimum image, so a contact across a
//! seam sticks out of the box. Discs are written as regular polygons of [`DISC_SIDES`] sides.

use base64::Engine as _;
use polydem_engine::math::{Real, Vec2};
use polydem_engine::measure::{contact_points, particle_orientation};
use polydem_engine::shape::ShapeFamily;
use polydem_engine::World;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, BytesText, Event};
use std::path::Path;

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

/// The values of one `DataArray`, in the VTK type they are written as.
enum Values {
    F64(Vec<f64>),
    U64(Vec<u64>),
    U32(Vec<u32>),
    U8(Vec<u8>),
}

impl Values {
    fn vtk_type(&self) -> &'static str {
        match self {
            Values::F64(_) => "Float64",
            Values::U64(_) => "UInt64",
            Values::U32(_) => "UInt32",
            Values::U8(_) => "UInt8",
        }
    }

    /// The byte count as a little-endian `UInt64` and then the values, base64-encoded.
    fn encoded(&self) -> String {
        let mut raw = Vec::new();
        match self {
            Values::F64(v) => v.iter().for_each(|x| raw.extend(x.to_le_bytes())),
            Values::U64(v) => v.iter().for_each(|x| raw.extend(x.to_le_bytes())),
            Values::U32(v) => v.iter().for_each(|x| raw.extend(x.to_le_bytes())),
            Values::U8(v) => raw.extend_from_slice(v),
        }
        let mut bytes = (raw.len() as u64).to_le_bytes().to_vec();
        bytes.extend(raw);
        base64::engine::general_purpose::STANDARD.encode(bytes)
    }
}

/// A named array of cell data with `components` values per cell.
struct Array {
    name: &'static str,
    components: usize,
    values: Values,
}

fn scalars(name: &'static str, values: Values) -> Array {
    Array {
        name,
        components: 1,
        values,
    }
}

fn vectors(name: &'static str, values: Vec<f64>) -> Array {
    Array {
        name,
        components: 3,
        values: Values::F64(values),
    }
}

/// The cells of a piece: `kind` is `Polys` or `Lines`, `offsets[c]` the end of cell c in
/// `connectivity`.
struct Cells {
    kind: &'static str,
    connectivity: Vec<u64>,
    offsets: Vec<u64>,
}

/// Write one PolyData piece: `points` as x, y, z triples, its cells and their data, the first
/// scalar and vector arrays marked as the active ones.
fn export(path: &Path, points: Vec<f64>, cells: Cells, data: Vec<Array>) -> Result<(), VtkError> {
    let err = |e: &dyn std::fmt::Display| VtkError {
        path: path.display().to_string(),
        reason: e.to_string(),
    };
    let mut xml = quick_xml::Writer::new_with_indent(Vec::new(), b' ', 2);
    let mut put = |e: Event| xml.write_event(e).map_err(|e| err(&e));
    let array = |put: &mut dyn FnMut(Event) -> Result<(), VtkError>,
                 name: &str,
                 components: usize,
                 values: &Values| {
        let components = components.to_string();
        let mut start = BytesStart::new("DataArray").with_attributes([
            ("type", values.vtk_type()),
            ("Name", name),
            ("format", "binary"),
        ]);
        if components != "1" {
            start.push_attribute(("NumberOfComponents", components.as_str()));
        }
        put(Event::Start(start))?;
        put(Event::Text(BytesText::new(&values.encoded())))?;
        put(Event::End(BytesEnd::new("DataArray")))
    };
    put(Event::Decl(BytesDecl::new("1.0", None, None)))?;
    put(Event::Start(BytesStart::new("VTKFile").with_attributes([
        ("type", "PolyData"),
        ("version", "1.0"),
        ("byte_order", "LittleEndian"),
        ("header_type", "UInt64"),
    ])))?;
    put(Event::Start(BytesStart::new("PolyData")))?;
    let (n_points, n_cells) = (
        (points.len() / 3).to_string(),
        cells.offsets.len().to_string(),
    );
    let count = format!("NumberOf{}", cells.kind);
    let mut piece = BytesStart::new("Piece");
    piece.push_attribute(("NumberOfPoints", n_points.as_str()));
    for kind in ["Verts", "Lines", "Strips", "Polys"] {
        let name = format!("NumberOf{kind}");
        let value = if name == count { n_cells.as_str() } else { "0" };
        piece.push_attribute((name.as_str(), value));
    }
    put(Event::Start(piece))?;
    let active = |components: usize| {
        data.iter()
            .find(|a| a.components == components)
            .map_or("", |a| a.name)
    };
    put(Event::Start(BytesStart::new("CellData").with_attributes([
        ("Scalars", active(1)),
        ("Vectors", active(3)),
    ])))?;
    for a in &data {
        array(&mut put, a.name, a.components, &a.values)?;
    }
    put(Event::End(BytesEnd::new("CellData")))?;
    put(Event::Start(BytesStart::new("Points")))?;
    array(&mut put, "Points", 3, &Values::F64(points))?;
    put(Event::End(BytesEnd::new("Points")))?;
    put(Event::Start(BytesStart::new(cells.kind)))?;
    array(
        &mut put,
        "connectivity",
        1,
        &Values::U64(cells.connectivity),
    )?;
    array(&mut put, "offsets", 1, &Values::U64(cells.offsets))?;
    put(Event::End(BytesEnd::new(cells.kind)))?;
    for tag in ["Piece", "PolyData", "VTKFile"] {
        put(Event::End(BytesEnd::new(tag)))?;
    }
    std::fs::write(path, xml.into_inner()).map_err(|e| err(&e))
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
    let scalar = |name: &'static str, f: &dyn Fn(usize) -> f64| {
        scalars(name, Values::F64((0..n).map(f).collect()))
    };
    let data = vec![
        scalars("id", Values::U64((0..n as u64).collect())),
        vectors("velocity", velocity),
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
    let cells = Cells {
        kind: "Polys",
        connectivity,
        offsets,
    };
    export(path, points, cells, data)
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
    let cells = Cells {
        kind: "Lines",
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
    let along = |direction: &dyn Fn(&polydem_engine::measure::ContactPoint) -> Vec2| {
        Values::F64(
            contacts
                .iter()
                .map(|c| c.elastic.dot(&direction(c)))
                .collect(),
        )
    };
    let data = vec![
        vectors("force", force),
        scalars("normal_force", along(&|c| c.normal)),
        scalars("tangential_force", along(&tangent)),
        scalars(
            "sliding",
            Values::U8(contacts.iter().map(|c| u8::from(c.sliding)).collect()),
        ),
        scalars("i", Values::U32(contacts.iter().map(|c| c.i).collect())),
        scalars("j", Values::U32(contacts.iter().map(|c| c.j).collect())),
    ];
    export(path, points, cells, data)
}

/// The `.pvd` collection listing `(time, file)` frames, files relative to the collection's
/// folder, so that ParaView opens the whole time series at once.
pub fn write_collection(path: &Path, frames: &[(f64, String)]) -> Result<(), VtkError> {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn decoded(text: &str) -> Vec<u8> {
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(text)
            .expect("base64");
        let (count, data) = bytes.split_at(8);
        let count = u64::from_le_bytes(count.try_into().expect("8 bytes"));
        assert_eq!(
            count as usize,
            data.len(),
            "the header counts the data bytes"
        );
        data.to_vec()
    }

    #[test]
    fn arrays_decode_to_their_values_in_little_endian() {
        let x = [1.5, -0.25, f64::MIN_POSITIVE, 1e300];
        let data = decoded(&Values::F64(x.to_vec()).encoded());
        let back: Vec<f64> = data
            .chunks(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect();
        assert_eq!(back, x);
        let ids = decoded(&Values::U32(vec![7, u32::MAX]).encoded());
        assert_eq!(ids, [7, 0, 0, 0, 255, 255, 255, 255]);
        assert_eq!(decoded(&Values::U8(vec![0, 1, 1]).encoded()), [0, 1, 1]);
        assert!(decoded(&Values::U64(Vec::new()).encoded()).is_empty());
    }
}
