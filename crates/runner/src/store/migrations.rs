//! The schema's migrations, embedded in the binary in the order they apply. Each entry is the
//! file of `migrations/` whose SQL it carries; sqlx derives the version and description from the
//! file name and the checksum from the text exactly as `sqlx migrate` would, so databases made by
//! earlier builds see the same migration history.

use sqlx::migrate::{Migration, MigrationType, Migrator};
use std::borrow::Cow;

macro_rules! embedded {
    ($($file:literal),* $(,)?) => {
        &[$(($file, include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../migrations/", $file)))),*]
    };
}

/// The files of `migrations/` with their text, oldest first. A new table's migration is one
/// more line here (the test `every_migration_file_is_embedded` fails until it is added).
pub const FILES: &[(&str, &str)] = embedded![
    "0001_initial.sql",
    "0002_samples_by_name.sql",
    "0003_run_timing.sql",
    "0004_cancel.sql",
    "0005_run_identity.sql",
    "0006_avalanches.sql",
    "0007_fits.sql",
    "0008_microstructure.sql",
    "0009_packing_view.sql",
    "0010_relaxation.sql",
    "0011_accuracy.sql",
    "0012_frames.sql",
    "0013_launcher_job.sql",
    "0014_overlap_records.sql",
    "0015_provenance.sql",
    "0016_time_use.sql",
    "0017_packing_view_grains.sql",
    "0018_contact_vector_fabric.sql",
    "0019_packing_view_control.sql",
];

/// The version of the newest embedded migration: the schema this build reads and writes.
pub fn newest_version() -> i64 {
    FILES
        .last()
        .map_or(0, |(file, _)| version_and_description(file).0)
}

/// The version and description of a migration file named `VERSION_words_of_description.sql`.
fn version_and_description(file: &str) -> (i64, String) {
    let stem = file.trim_end_matches(".sql");
    let (version, words) = stem.split_once('_').unwrap_or((stem, ""));
    let version = version
        .parse()
        .unwrap_or_else(|_| panic!("migration file {file} does not start with its version"));
    (version, words.replace('_', " "))
}

/// The migrator of the embedded files, with sqlx's defaults (locking, one transaction each).
pub fn migrator() -> Migrator {
    let migrations = FILES
        .iter()
        .map(|(file, sql)| {
            let (version, description) = version_and_description(file);
            Migration::new(
                version,
                Cow::Owned(description),
                MigrationType::Simple,
                Cow::Borrowed(*sql),
                sql.starts_with("-- no-transaction"),
            )
        })
        .collect::<Vec<_>>();
    Migrator {
        migrations: Cow::Owned(migrations),
        ..Migrator::DEFAULT
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_migration_file_is_embedded_in_order() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../migrations");
        let mut on_disk: Vec<String> = std::fs::read_dir(dir)
            .expect("migrations folder")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .filter(|name| name.ends_with(".sql"))
            .collect();
        on_disk.sort();
        let embedded: Vec<&str> = FILES.iter().map(|(file, _)| *file).collect();
        assert_eq!(
            embedded, on_disk,
            "add the new file to FILES in store/migrations.rs"
        );
        let versions: Vec<i64> = migrator().iter().map(|m| m.version).collect();
        assert!(versions.windows(2).all(|w| w[0] < w[1]), "{versions:?}");
    }

    #[tokio::test]
    async fn the_embedded_migrations_equal_what_sqlx_reads_from_the_folder() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../migrations");
        let read = Migrator::new(dir).await.expect("sqlx reads the folder");
        let ours = migrator();
        assert_eq!(read.iter().count(), ours.iter().count());
        for (a, b) in read.iter().zip(ours.iter()) {
            assert_eq!(
                (a.version, &a.description, &a.checksum, a.no_tx),
                (b.version, &b.description, &b.checksum, b.no_tx)
            );
            assert_eq!(a.migration_type, b.migration_type);
        }
    }
}
