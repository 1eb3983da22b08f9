//! Pictures: `polydem render` on kept frames of a run, and the drawing itself on hand-built
//! scenes whose colours and force-line widths are known in advance.

use crate::common::{ok, output, polydem, query, Scratch};
use polydem::render::picture::Outline;
use polydem::render::svg::colour;
use polydem::render::{self, Field, Options, Picture};
use polydem_engine::boundary::Periodic;
use polydem_engine::contact::DampingSpec;
use polydem_engine::math::{Real, Vec2};
use polydem_engine::scene::{MaterialSpec, ParticleShape, ParticleSpec, SceneBuilder, TimeStep};
use polydem_engine::shape::Disc;
use polydem_engine::World;

const R: Real = 0.01;

/// A scene builder for frictionless, undamped discs (k_n = 1000 N/m, Δt = 10 µs).
fn frictionless_builder() -> SceneBuilder {
    let material = MaterialSpec {
        kn: 1000.0,
        kt_over_kn: 0.0,
        mu: 0.0,
        damping: DampingSpec::Viscosity {
            nu_n: 0.0,
            nu_t: 0.0,
        },
        nu_b: 0.0,
        density: 1000.0,
        thickness: 0.01,
    };
    SceneBuilder::new(material, TimeStep::Seconds(1e-5))
}

/// Three discs in a row along x, at rest, touching with overlaps 0.1 R and 0.3 R (so the
/// elastic forces are in the ratio 1 : 3), turned by +0.2, 0 and −0.2 rad.
fn row_of_discs() -> World {
    let mut b = frictionless_builder();
    for (x, angle) in [(0.0, 0.2), (1.9 * R, 0.0), (1.9 * R + 1.7 * R, -0.2)] {
        let mut p = ParticleSpec::new(
            ParticleShape::Disc(Disc::new(R).expect("disc")),
            Vec2::new(x, 0.0),
        );
        p.angle = angle;
        b.particles.push(p);
    }
    let mut w = b.build().expect("scene");
    w.refresh_neighbors();
    w
}

fn svg_of(w: &World, opt: &Options) -> String {
    render::to_svg(&Picture::new(w, None, opt).expect("picture"), opt.width)
}

fn attr(n: &roxmltree::Node, name: &str) -> String {
    n.attribute(name).unwrap_or_default().to_string()
}

#[test]
fn particle_colours_follow_the_field() {
    let w = row_of_discs();
    let opt = Options {
        field: Field::Rotation,
        ..Options::default()
    };
    let text = svg_of(&w, &opt);
    let doc = roxmltree::Document::parse(&text).expect("the SVG parses");
    let fills: Vec<String> = doc
        .descendants()
        .filter(|n| n.has_tag_name("circle"))
        .map(|n| attr(&n, "fill"))
        .collect();
    assert_eq!(fills.len(), 3, "one circle per disc: {fills:?}");
    let range = (-0.2f64.to_degrees(), 0.2f64.to_degrees());
    for (fill, deg) in fills.iter().zip([0.2f64, 0.0, -0.2].map(Real::to_degrees)) {
        assert_eq!(*fill, format!("#{:x}", colour(Field::Rotation, deg, range)));
    }
    let rgb = |s: &str| {
        let v = u32::from_str_radix(&s[1..], 16).expect("hex colour");
        ((v >> 16) & 255, (v >> 8) & 255, v & 255)
    };
    let (ccw, none, cw) = (rgb(&fills[0]), rgb(&fills[1]), rgb(&fills[2]));
    assert!(ccw.0 > ccw.2 + 60, "counter-clockwise is red: {ccw:?}");
    assert!(cw.2 > cw.0 + 60, "clockwise is blue: {cw:?}");
    assert!(
        none.0.min(none.1).min(none.2) > 200,
        "no rotation is near white: {none:?}"
    );
}

#[test]
fn columns_are_stripes_of_x_and_layers_of_y() {
    // The discs sit at x = 0, 1.9 R and 3.6 R: of 2 stripes of x the first is alone, all
    // three are in the one stripe of y.
    let w = row_of_discs();
    let values = |field| {
        let opt = Options {
            field,
            layers: 2,
            ..Options::default()
        };
        Picture::new(&w, None, &opt)
            .expect("picture")
            .particles
            .iter()
            .map(|p| p.value.expect("a value"))
            .collect::<Vec<Real>>()
    };
    assert_eq!(values(Field::Column), [0.0, 1.0, 1.0]);
    assert_eq!(values(Field::Layer), [0.0, 0.0, 0.0]);
    // Measured in the reference: moved, a disc keeps its stripe.
    let mut b = frictionless_builder();
    for x in [10.0 * R, 1.9 * R, 3.6 * R] {
        b.particles.push(ParticleSpec::new(
            ParticleShape::Disc(Disc::new(R).expect("disc")),
            Vec2::new(x, 0.0),
        ));
    }
    let moved = b.build().expect("scene");
    let opt = Options {
        field: Field::Column,
        layers: 2,
        ..Options::default()
    };
    let pic = Picture::new(&moved, Some(&w), &opt).expect("picture");
    assert_eq!(pic.particles[0].value, Some(0.0));
}

#[test]
fn force_line_widths_are_proportional_to_the_forces() {
    let w = row_of_discs();
    let opt = Options {
        field: Field::None,
        forces: true,
        ..Options::default()
    };
    let pic = Picture::new(&w, None, &opt).expect("picture");
    let f: Vec<Real> = pic.forces.iter().map(|l| l.magnitude).collect();
    assert_eq!(f.len(), 2);
    // k_n δ with δ = 0.1 R and 0.3 R.
    assert!((f[0] - 1000.0 * 0.1 * R).abs() < 1e-9 * f[0], "{f:?}");
    assert!((f[1] - 1000.0 * 0.3 * R).abs() < 1e-9 * f[1], "{f:?}");
    let text = render::to_svg(&pic, opt.width);
    let doc = roxmltree::Document::parse(&text).expect("the SVG parses");
    let widths: Vec<Real> = doc
        .descendants()
        .filter(|n| n.has_tag_name("line") && n.attribute("stroke") == Some("black"))
        .filter(|n| n.attribute("stroke-linecap") == Some("round"))
        .map(|n| attr(&n, "stroke-width").parse().expect("width"))
        .collect();
    assert_eq!(widths.len(), 2, "{widths:?}");
    assert!((widths[1] / widths[0] - 3.0).abs() < 1e-9, "{widths:?}");
    // The line joins the two centroids.
    let l = pic.forces[0];
    assert!((l.to - l.from - Vec2::new(1.9 * R, 0.0)).norm() < 1e-12);
}

#[test]
fn a_png_has_the_requested_size_and_shows_the_packing() {
    let w = row_of_discs();
    let opt = Options {
        field: Field::Rotation,
        forces: true,
        width: 640,
        ..Options::default()
    };
    let png = render::svg_to_png(&svg_of(&w, &opt)).expect("png");
    let decoder = png::Decoder::new(std::io::Cursor::new(png));
    let mut reader = decoder.read_info().expect("the PNG decodes");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("a frame");
    assert_eq!(info.width, 640);
    assert!(info.height > 100, "{}", info.height);
    let px = info.color_type.samples();
    let pixels: Vec<&[u8]> = buf[..info.buffer_size()].chunks(px).collect();
    let non_white = pixels
        .iter()
        .filter(|p| p[..3].iter().any(|&c| c < 230))
        .count();
    let frac = non_white as f64 / pixels.len() as f64;
    assert!(frac > 0.1, "only {frac} of the image is drawn");
    let reds = pixels.iter().filter(|p| p[0] > 150 && p[2] < 120).count();
    let blues = pixels.iter().filter(|p| p[2] > 150 && p[0] < 120).count();
    assert!(reds > 100 && blues > 100, "reds {reds}, blues {blues}");
}

#[test]
fn a_particle_across_the_periodic_seam_is_drawn_on_both_sides() {
    let mut b = frictionless_builder();
    let l = 10.0 * R;
    b.periodic = Periodic {
        lx: Some(l),
        ly: None,
    };
    // One disc across the seam (its unwrapped centre even beyond it), one well inside.
    for x in [l + 0.5 * R, 5.0 * R] {
        b.particles.push(ParticleSpec::new(
            ParticleShape::Disc(Disc::new(R).expect("disc")),
            Vec2::new(x, 0.0),
        ));
    }
    let w = b.build().expect("scene");
    let pic = Picture::new(&w, None, &Options::default()).expect("picture");
    let centres: Vec<(usize, Real)> = pic
        .particles
        .iter()
        .map(|p| match p.outline {
            Outline::Disc { centre, .. } => (p.body, centre.x),
            Outline::Polygon(_) => unreachable!("discs"),
        })
        .collect();
    assert_eq!(centres.len(), 3, "{centres:?}");
    let near = |a: Real, b: Real| (a - b).abs() < 1e-12;
    assert!(centres.iter().any(|&(k, x)| k == 0 && near(x, 0.5 * R)));
    assert!(centres.iter().any(|&(k, x)| k == 0 && near(x, l + 0.5 * R)));
    assert!(centres.iter().any(|&(k, x)| k == 1 && near(x, 5.0 * R)));
    assert_eq!((pic.view.min.x, pic.view.max.x), (0.0, l));
}

#[test]
fn render_draws_every_kept_frame_of_a_run() {
    let (s, db) = run_with_frames();
    // Frames at 0, 1000, 2000, 3000 are kept; of the other checkpoints only the newest few.
    assert_eq!(
        query(
            &db,
            "SELECT step FROM checkpoints WHERE kept = 1 ORDER BY step"
        ),
        "step\n0\n1000\n2000\n3000\n"
    );
    let frames = s.dir.path().join("frames");
    let mut c = polydem();
    c.args([
        "render", "1", "--all", "--color", "layer", "--width", "400", "--db",
    ])
    .arg(&db)
    .arg("--out")
    .arg(&frames);
    ok(c);
    let mut names: Vec<String> = std::fs::read_dir(&frames)
        .expect("frames folder")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let kept = query(&db, "SELECT count(*) AS n FROM checkpoints");
    let n: usize = kept.lines().nth(1).expect("count").parse().expect("n");
    assert_eq!(names.len(), n, "{names:?}");
    assert!(
        names.contains(&"frame-000000001000.png".to_string()),
        "{names:?}"
    );
    assert!(names
        .iter()
        .all(|f| std::fs::metadata(frames.join(f)).expect("file").len() > 1000));

    let one = s.dir.path().join("one.svg");
    let mut c = polydem();
    c.args(["render", "1", "--step", "2000", "--forces", "--db"])
        .arg(&db)
        .arg("--out")
        .arg(&one);
    ok(c);
    let svg = std::fs::read_to_string(&one).expect("svg");
    roxmltree::Document::parse(&svg).expect("the SVG parses");
    assert!(svg.contains("step 2000"));

    let mut c = polydem();
    c.args(["render", "1", "--step", "1234", "--db"]).arg(&db);
    let out = output(c);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no kept state at step 1234") && err.contains("0, 1000"),
        "{err}"
    );
}

#[test]
fn an_animation_has_every_kept_state_as_a_frame_of_one_size() {
    let (s, db) = run_with_frames();
    let kept = query(&db, "SELECT count(*) AS n FROM checkpoints");
    let n: u32 = kept.lines().nth(1).expect("count").parse().expect("n");
    let file = s.dir.path().join("run.apng");
    let mut c = polydem();
    c.args([
        "render",
        "1",
        "--color",
        "kinetic-energy",
        "--width",
        "320",
        "--fps",
        "8",
        "--db",
    ])
    .arg(&db)
    .arg("--animate")
    .arg(&file);
    ok(c);
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&file).expect("apng"),
    ));
    let mut reader = decoder.read_info().expect("the APNG decodes");
    let control = reader.info().animation_control().expect("an animation");
    assert_eq!(control.num_frames, n);
    assert_eq!(control.num_plays, 0, "loops forever");
    let (w, h) = (reader.info().width, reader.info().height);
    assert_eq!(w, 320);
    let mut frames = Vec::new();
    let mut buf = vec![0; reader.output_buffer_size()];
    for _ in 0..n {
        let info = reader.next_frame(&mut buf).expect("a frame");
        assert_eq!((info.width, info.height), (w, h));
        let fc = reader.info().frame_control().expect("frame control");
        assert_eq!(
            (fc.width, fc.height),
            (w, h),
            "every frame covers the image"
        );
        assert_eq!((fc.delay_num, fc.delay_den), (1, 8));
        frames.push(buf[..info.buffer_size()].to_vec());
    }
    for f in &frames {
        let colours: std::collections::BTreeSet<&[u8]> = f.chunks(4).collect();
        assert!(colours.len() > 20, "a frame shows a packing");
    }
    assert_ne!(frames.first(), frames.last(), "the packing moves");
}

#[test]
fn frames_of_an_animation_share_one_view_and_one_colour_scale() {
    let w = row_of_discs();
    let opt = Options {
        field: Field::KineticEnergy,
        ..Options::default()
    };
    let a = Picture::new(&w, None, &opt).expect("picture");
    let mut b = a.clone();
    b.view.min.x -= 0.5;
    b.view.max.y += 0.25;
    let mut c = a.clone();
    c.view.max.x += 0.125;
    c.range = Some((1e-9, 1.0));
    let (lo, hi) = a.range.expect("a range");
    let mut frames = [a.clone(), b, c];
    render::animation::share_frame(&mut frames);
    for f in &frames {
        assert_eq!(f.view.min.x, a.view.min.x - 0.5);
        assert_eq!(f.view.min.y, a.view.min.y);
        assert_eq!(f.view.max.x, a.view.max.x + 0.125);
        assert_eq!(f.view.max.y, a.view.max.y + 0.25);
        assert_eq!(f.range, Some((lo.min(1e-9), hi.max(1.0))));
    }
}

/// A one-run smoke job keeping frames every 1000 steps, run to 3000 steps.
fn run_with_frames() -> (Scratch, std::path::PathBuf) {
    let s = Scratch::new(3000);
    let job = s.job();
    let text = std::fs::read_to_string(&job)
        .expect("job")
        .replace(
            "checkpoint_every = 1000",
            "checkpoint_every = 500\nframes_every = 1000",
        )
        .replace("material.mu = [0.5, 5.0]", "material.mu = [0.5]");
    std::fs::write(&job, text).expect("job");
    let db = s.db("frames");
    ok(s.run(&db));
    (s, db)
}

#[test]
fn vtk_export_writes_every_kept_state_with_its_cells_and_a_time_series() {
    let (s, db) = run_with_frames();
    let out = s.dir.path().join("vtk");
    let mut c = polydem();
    c.args(["export", "vtk", "1", "--db"])
        .arg(&db)
        .arg("--out")
        .arg(&out);
    ok(c);
    let rows = query(&db, "SELECT step, path FROM checkpoints ORDER BY step");
    let rows: Vec<(u64, String)> = rows
        .lines()
        .skip(1)
        .map(|l| {
            let (step, path) = l.split_once(',').expect("step,path");
            (step.parse().expect("step"), path.to_string())
        })
        .collect();
    assert!(rows.len() >= 4, "{rows:?}");
    let run_dir = polydem::checkpoint::run_dir(&db, 1);
    for (step, path) in &rows {
        let w = polydem::checkpoint::read(&run_dir.join(path))
            .expect("checkpoint")
            .world;
        let vertices: usize = (0..w.bodies().len())
            .map(|k| w.bodies().vertices(k).len())
            .sum();
        let text = std::fs::read_to_string(out.join(format!("particles-{step:012}.vtp")))
            .expect("particles file");
        let doc = roxmltree::Document::parse(&text).expect("valid XML");
        let piece = doc
            .descendants()
            .find(|n| n.has_tag_name("Piece"))
            .expect("a piece");
        assert_eq!(attr(&piece, "NumberOfPolys"), w.bodies().len().to_string());
        assert_eq!(attr(&piece, "NumberOfPoints"), vertices.to_string());
        let names: Vec<String> = doc
            .descendants()
            .filter(|n| n.has_tag_name("DataArray"))
            .map(|n| attr(&n, "Name"))
            .collect();
        for field in ["velocity", "rotation", "kinetic_energy", "orientation"] {
            assert!(
                names.iter().any(|n| n == field),
                "{field} missing: {names:?}"
            );
        }
        let text = std::fs::read_to_string(out.join(format!("contacts-{step:012}.vtp")))
            .expect("contacts file");
        let doc = roxmltree::Document::parse(&text).expect("valid XML");
        let piece = doc
            .descendants()
            .find(|n| n.has_tag_name("Piece"))
            .expect("a piece");
        let contacts = polydem_engine::measure::contact_points(&w).len();
        assert_eq!(attr(&piece, "NumberOfLines"), contacts.to_string());
        assert_eq!(attr(&piece, "NumberOfPoints"), (2 * contacts).to_string());
    }
    for series in ["particles", "contacts"] {
        let text = std::fs::read_to_string(out.join(format!("{series}.pvd"))).expect("pvd");
        let doc = roxmltree::Document::parse(&text).expect("valid XML");
        let files: Vec<String> = doc
            .descendants()
            .filter(|n| n.has_tag_name("DataSet"))
            .map(|n| attr(&n, "file"))
            .collect();
        let expected: Vec<String> = rows
            .iter()
            .map(|(step, _)| format!("{series}-{step:012}.vtp"))
            .collect();
        assert_eq!(files, expected);
    }
}

#[test]
fn a_plot_of_a_sweep_has_one_series_per_run() {
    let s = Scratch::new(600);
    let db = s.db("plot");
    ok(s.run(&db));
    let out = s.dir.path().join("coordination.svg");
    let mut c = polydem();
    c.args([
        "plot",
        "series",
        "coordination",
        "--x",
        "step",
        "--job",
        "smoke",
        "--db",
    ])
    .arg(&db)
    .arg("--out")
    .arg(&out);
    ok(c);
    let text = std::fs::read_to_string(&out).expect("svg");
    let doc = roxmltree::Document::parse(&text).expect("the SVG parses");
    let lines = doc
        .descendants()
        .filter(|n| n.has_tag_name("polyline"))
        // Grid lines and legend swatches have two points; the data lines one per sample.
        .filter(|n| attr(n, "points").split_whitespace().count() > 2)
        .count();
    assert_eq!(lines, 2, "one line per run");
    let legend: Vec<String> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text().map(|t| t.trim().to_string()))
        .filter(|t| t.starts_with("run "))
        .collect();
    assert_eq!(legend.len(), 2, "{legend:?}");
    assert!(legend.iter().any(|t| t.contains("mu=0.5")), "{legend:?}");
    assert!(legend.iter().any(|t| t.contains("mu=5")), "{legend:?}");

    let png = s.dir.path().join("coordination.png");
    let mut c = polydem();
    c.args([
        "plot",
        "series",
        "coordination",
        "--runs",
        "1,2",
        "--size",
        "640x400",
        "--db",
    ])
    .arg(&db)
    .arg("--out")
    .arg(&png);
    ok(c);
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&png).expect("png"),
    ));
    let reader = decoder.read_info().expect("the PNG decodes");
    assert_eq!((reader.info().width, reader.info().height), (640, 400));

    let mut c = polydem();
    c.args(["plot", "series", "no_such_column", "--runs", "1", "--db"])
        .arg(&db)
        .arg("--out")
        .arg(&png);
    let out = output(c);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("not a sampled quantity") && err.contains("void_ratio"),
        "{err}"
    );
}
