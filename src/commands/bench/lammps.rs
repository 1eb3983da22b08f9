//! The LAMMPS twin of a fully periodic disc scene, for `scripts/bench-vs-lammps.sh`: the same
//! discs, positions and velocities as a `read_data` file for `atom_style sphere`, and the same
//! material, Δt and skin as LAMMPS `variable` commands.
//!
//! The mapping: polydem's viscous force −m_r ν v (ν in 1/s, m_r the pair's reduced mass) is
//! `pair_style gran/hooke/history`'s −m_eff γ v, so γ_n = ν_n and γ_t = ν_t; K_n = k_n and
//! K_t = k_t (both N/m, Hookean); the mass ρ t π a² is LAMMPS's `set density/disc` with the areal
//! density ρ t; the Verlet criterion (rebuild when some disc moved more than half the skin) is
//! LAMMPS's `neigh_modify delay 0 every 1 check yes` with the same skin.

use anyhow::Context;
use polydem_engine::shape::ShapeFamily;
use polydem_engine::World;
use std::fmt::Write as _;
use std::path::Path;

/// Write `scene.data` and `scene.vars` of the disc scene `w` (named `name`) into `dir`.
pub fn write(w: &World, name: &str, dir: &Path) -> anyhow::Result<()> {
    if w.family() != ShapeFamily::Disc {
        anyhow::bail!("{name}: only disc scenes have a LAMMPS twin here");
    }
    let (Some(lx), Some(ly)) = (w.periodic().lx, w.periodic().ly) else {
        anyhow::bail!("{name}: only fully periodic scenes have a LAMMPS twin here");
    };
    if !w.walls().is_empty() || !w.blocks().is_empty() || !w.loads().is_empty() {
        anyhow::bail!("{name}: walls, driven blocks and loads have no LAMMPS twin here");
    }
    let b = w.bodies();
    let n = b.len();
    // The areal density ρ t, the same for every disc: m / (π a²).
    let rho_area = b.mass(0) / (std::f64::consts::PI * b.radius(0).powi(2));
    let z = 0.5 * lx.min(ly);
    let mut data = String::new();
    writeln!(data, "polydem {name}: {n} discs, fully periodic\n")?;
    writeln!(data, "{n} atoms\n1 atom types\n")?;
    writeln!(data, "0 {lx:.17e} xlo xhi\n0 {ly:.17e} ylo yhi")?;
    writeln!(data, "{:.17e} {z:.17e} zlo zhi\n", -z)?;
    // atom_style sphere: id type diameter density x y z. The density is replaced by
    // `set density/disc`, which uses the disc area instead of the sphere volume.
    writeln!(data, "Atoms # sphere\n")?;
    for k in 0..n {
        let p = b.position(k);
        let (x, y) = (p.x.rem_euclid(lx), p.y.rem_euclid(ly));
        let d = 2.0 * b.radius(k);
        writeln!(
            data,
            "{} 1 {d:.17e} {rho_area:.17e} {x:.17e} {y:.17e} 0",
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
    let m = w.material();
    let mut vars = String::new();
    writeln!(
        vars,
        "# polydem {name}: material, Δt and skin for pair_style gran/hooke/history"
    )?;
    for (key, value) in [
        ("kn", m.kn),
        ("kt", m.kt),
        ("gamman", m.nu_n),
        ("gammat", m.nu_t),
        ("xmu", m.mu),
        ("dt", w.dt()),
        ("skin", w.neighbors().skin),
        ("rhoarea", rho_area),
        ("mass1", b.mass(0)),
    ] {
        writeln!(vars, "variable {key} equal {value:.17e}")?;
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for (file, text) in [("scene.data", data), ("scene.vars", vars)] {
        let path = dir.join(file);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
