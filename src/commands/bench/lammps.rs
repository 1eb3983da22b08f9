//! The LAMMPS twin of a disc scene, for `scripts/bench-vs-lammps.sh`: the same discs, positions
//! and velocities as a `read_data` file for `atom_style sphere`, and the same material, Δt and
//! skin as LAMMPS `variable` commands. Two kinds of scene have one: fully periodic ones (all
//! discs of type 1), and the sheared cell periodic in x between two driven layers (type 1 the
//! free discs, types 2 and 3 the bottom and top layer, with their velocities `vbottom` and `vtop`
//! and the nominal shear rate `shearrate` for the Lees–Edwards twin).
//!
//! The mapping: polydem's viscous force −m_r ν v (ν in 1/s, m_r the pair's reduced mass) is
//! `pair_style gran/hooke/history`'s −m_eff γ v, so γ_n = ν_n and γ_t = ν_t; K_n = k_n and
//! K_t = k_t (both N/m, Hookean); the mass ρ t π a² is LAMMPS's `set density/disc` with the areal
//! density ρ t; the Verlet criterion (rebuild when some disc moved more than half the skin) is
//! LAMMPS's `neigh_modify delay 0 every 1 check yes` with the same skin.

use anyhow::Context;
use polydem_engine::boundary::{BlockVertical, DrivenBlock};
use polydem_engine::shape::ShapeFamily;
use polydem_engine::World;
use std::fmt::Write as _;
use std::path::Path;

/// Write `scene.data` and `scene.vars` of the disc scene `w` (named `name`) into `dir`.
pub fn write(w: &World, name: &str, dir: &Path) -> anyhow::Result<()> {
    if w.family() != ShapeFamily::Disc {
        anyhow::bail!("{name}: only disc scenes have a LAMMPS twin here");
    }
    if !w.walls().is_empty() || !w.loads().is_empty() {
        anyhow::bail!("{name}: walls and loads have no LAMMPS twin here");
    }
    let b = w.bodies();
    let n = b.len();
    let (lx, (ylo, yhi), layers) = twin_box(w, name)?;
    let ly = yhi - ylo;
    let mut kind = vec![1u8; n];
    if let Some((bottom, top)) = layers {
        for (t, block) in [(2, bottom), (3, top)] {
            for &m in block.members() {
                kind[m as usize] = t;
            }
        }
    }
    // The areal density ρ t, the same for every disc: m / (π a²).
    let rho_area = b.mass(0) / (std::f64::consts::PI * b.radius(0).powi(2));
    let z = 0.5 * lx.min(ly);
    let types = if layers.is_some() { 3 } else { 1 };
    let boundary = if layers.is_some() {
        "periodic in x between driven layers (types 2, 3)"
    } else {
        "fully periodic"
    };
    let mut data = String::new();
    writeln!(data, "polydem {name}: {n} discs, {boundary}\n")?;
    writeln!(data, "{n} atoms\n{types} atom types\n")?;
    writeln!(data, "0 {lx:.17e} xlo xhi\n{ylo:.17e} {yhi:.17e} ylo yhi")?;
    writeln!(data, "{:.17e} {z:.17e} zlo zhi\n", -z)?;
    // atom_style sphere: id type diameter density x y z. The density is replaced by
    // `set density/disc`, which uses the disc area instead of the sphere volume.
    writeln!(data, "Atoms # sphere\n")?;
    for (k, t) in kind.iter().enumerate() {
        let p = b.position(k);
        let x = p.x.rem_euclid(lx);
        let y = if layers.is_some() {
            p.y
        } else {
            p.y.rem_euclid(ly)
        };
        let d = 2.0 * b.radius(k);
        writeln!(
            data,
            "{} {t} {d:.17e} {rho_area:.17e} {x:.17e} {y:.17e} 0",
            k + 1
        )?;
    }
    // Velocities: id vx vy vz ωx ωy ωz.
    writeln!(data, "\nVelocities\n")?;
    for k in 0..n {
        let v = b.velocity(k);
        let om = b.angular_velocity(k);
        writeln!(data, "{} {:.17e} {:.17e} 0 0 0 {om:.17e}", k + 1, v.x, v.y)?;
    }
    let vars = vars_file(w, name, rho_area, layers)?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for (file, text) in [("scene.data", data), ("scene.vars", vars)] {
        let path = dir.join(file);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// Two driven layers of a cell: bottom and top.
type Layers<'a> = Option<(&'a DrivenBlock, &'a DrivenBlock)>;

/// The LAMMPS box of the scene: x length, y range and the driven layers. Fully periodic, or
/// periodic in x between two driven layers of fixed height: the box in y is then the discs'
/// extent with a margin (LAMMPS loses atoms that leave a fixed boundary).
fn twin_box<'a>(w: &'a World, name: &str) -> anyhow::Result<(f64, (f64, f64), Layers<'a>)> {
    let b = w.bodies();
    let n = b.len();
    let rmax = (0..n).map(|k| b.radius(k)).fold(0.0, f64::max);
    Ok(match (w.periodic().lx, w.periodic().ly, w.blocks()) {
        (Some(lx), Some(ly), []) => (lx, (0.0, ly), None),
        (Some(lx), None, [bottom, top])
            if bottom.vertical() == BlockVertical::Fixed
                && top.vertical() == BlockVertical::Fixed =>
        {
            let ys = (0..n).map(|k| b.position(k).y);
            let lo = ys.clone().fold(f64::INFINITY, f64::min) - 2.0 * rmax;
            let hi = ys.fold(f64::NEG_INFINITY, f64::max) + 2.0 * rmax;
            (lx, (lo, hi), Some((bottom, top)))
        }
        _ => anyhow::bail!(
            "{name}: only fully periodic scenes and x-periodic cells between two fixed-height \
             driven layers have a LAMMPS twin here"
        ),
    })
}

/// `scene.vars`: the material, Δt, skin and (for a cell) the layers' velocities as LAMMPS
/// variables for pair_style gran/hooke/history.
fn vars_file(w: &World, name: &str, rho_area: f64, layers: Layers) -> anyhow::Result<String> {
    let b = w.bodies();
    let m = w.material();
    let mut vars = String::new();
    writeln!(
        vars,
        "# polydem {name}: material, Δt and skin for pair_style gran/hooke/history"
    )?;
    let mut values = vec![
        ("kn", m.kn),
        ("kt", m.kt),
        ("gamman", m.nu_n),
        ("gammat", m.nu_t),
        ("xmu", m.mu),
        ("dt", w.dt()),
        ("skin", w.neighbors().skin),
        ("rhoarea", rho_area),
        ("mass1", b.mass(0)),
    ];
    if let Some((bottom, top)) = layers {
        values.extend([
            ("vbottom", bottom.velocity_x()),
            ("vtop", top.velocity_x()),
            ("shearrate", super::DISC_SHEAR_RATE),
        ]);
    }
    for (key, value) in values {
        writeln!(vars, "variable {key} equal {value:.17e}")?;
    }
    Ok(vars)
}
