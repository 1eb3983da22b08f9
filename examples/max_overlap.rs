//! The deepest overlap of each checkpoint given: the overlap area over the smaller particle's
//! area (the quantity the blow-up check compares with `numerics.max_overlap_fraction`) and the
//! pair, one line per file. Used to tell a slowly deepening contact of a loaded force chain from
//! a blow-up, over the kept states of a run:
//!
//! ```sh
//! cargo run --release --example max_overlap -- DB.runs/run-3/ckpt-*.bin
//! ```

fn main() -> anyhow::Result<()> {
    use anyhow::Context as _;
    for arg in std::env::args().skip(1) {
        let path = std::path::Path::new(&arg);
        let saved = polydem::checkpoint::read(path).with_context(|| format!("reading {arg}"))?;
        match polydem_engine::measure::health::max_overlap(&saved.world) {
            Some(o) => println!("{arg} {:.4} {:?}", o.fraction, o.contact),
            None => println!("{arg} none"),
        }
    }
    Ok(())
}
