//! The generated `p_<key>` columns of `runs` for the swept keys.
//!
//! SQLite cannot bind parameters into DDL, so the column name and the JSON path are spliced into
//! the `ALTER TABLE` text; both are validated against a strict alphabet first, which is what makes
//! that safe. The table `swept_columns` records which path each column extracts, so a key cannot
//! silently be redefined to another path.

use super::{StoreError, SweptKey};
use sqlx::{Row, SqliteConnection};
use std::collections::BTreeMap;
use std::path::Path;

/// Longest accepted column name (without the `p_` prefix).
const MAX_COLUMN_LEN: usize = 60;
/// Longest accepted JSON path.
const MAX_PATH_LEN: usize = 200;

/// Check a swept key: `column` is `[a-z][a-z0-9_]*` and `json_path` is `$.` followed by
/// non-empty dot-separated segments of `[A-Za-z0-9_]`.
pub(crate) fn validate(key: &SweptKey) -> Result<(), StoreError> {
    let c = &key.column;
    let mut chars = c.chars();
    let ok_column = matches!(chars.next(), Some('a'..='z'))
        && chars.all(|ch| matches!(ch, 'a'..='z' | '0'..='9' | '_'))
        && c.len() <= MAX_COLUMN_LEN;
    if !ok_column {
        return Err(StoreError::Invalid {
            what: format!("swept-key column name {c:?}"),
            reason: format!(
                "it must match [a-z][a-z0-9_]* (at most {MAX_COLUMN_LEN} characters), e.g. \
                 lambda or seed"
            ),
        });
    }
    let p = &key.json_path;
    let ok_path = p.len() <= MAX_PATH_LEN
        && p.strip_prefix("$.").is_some_and(|rest| {
            rest.split('.').all(|seg| {
                !seg.is_empty()
                    && seg
                        .chars()
                        .all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
            })
        });
    if !ok_path {
        return Err(StoreError::Invalid {
            what: format!("JSON path {p:?} of swept key {c:?}"),
            reason: format!(
                "it must be $. followed by dot-separated keys of [A-Za-z0-9_] (at most \
                 {MAX_PATH_LEN} characters), e.g. $.lambda or $.sample.lambda"
            ),
        });
    }
    Ok(())
}

/// The distinct swept keys of a batch, by generated column name; the same column with two
/// different paths is an error. Keys are validated.
pub(crate) fn collect<'a>(
    keys: impl IntoIterator<Item = &'a SweptKey>,
) -> Result<BTreeMap<String, String>, StoreError> {
    let mut out = BTreeMap::new();
    for key in keys {
        validate(key)?;
        let name = format!("p_{}", key.column);
        match out.get(&name) {
            None => {
                out.insert(name, key.json_path.clone());
            }
            Some(path) if *path == key.json_path => {}
            Some(path) => {
                return Err(StoreError::Invalid {
                    what: format!("swept key {:?}", key.column),
                    reason: format!(
                        "it is given both as {path} and as {}; one column holds one path",
                        key.json_path
                    ),
                })
            }
        }
    }
    Ok(out)
}

/// Add (once) the generated column and its index for every key, inside the caller's transaction.
/// `columns` maps validated column names (`p_…`) to validated JSON paths (see [`collect`]).
pub(crate) async fn ensure_columns(
    conn: &mut SqliteConnection,
    db: &Path,
    columns: &BTreeMap<String, String>,
) -> Result<(), StoreError> {
    if columns.is_empty() {
        return Ok(());
    }
    let sql_err = |action: String| {
        let path = db.to_path_buf();
        move |cause| StoreError::Sql {
            path,
            action,
            cause,
        }
    };
    // table_xinfo, unlike table_info, lists generated columns too.
    let existing: Vec<String> = sqlx::query("SELECT name FROM pragma_table_xinfo('runs')")
        .fetch_all(&mut *conn)
        .await
        .map_err(sql_err("reading the columns of runs".into()))?
        .iter()
        .map(|row| row.try_get::<String, _>(0))
        .collect::<Result<_, _>>()
        .map_err(sql_err("reading the columns of runs".into()))?;
    let recorded: BTreeMap<String, String> =
        sqlx::query("SELECT name, json_path FROM swept_columns")
            .fetch_all(&mut *conn)
            .await
            .map_err(sql_err("reading swept_columns".into()))?
            .iter()
            .map(|row| Ok((row.try_get(0)?, row.try_get(1)?)))
            .collect::<Result<_, sqlx::Error>>()
            .map_err(sql_err("reading swept_columns".into()))?;

    for (name, json_path) in columns {
        if let Some(old) = recorded.get(name) {
            if old != json_path {
                return Err(StoreError::Invalid {
                    what: format!("swept key {:?}", &name[2..]),
                    reason: format!(
                        "column {name} of runs already extracts {old}, not {json_path}; rename \
                         the key"
                    ),
                });
            }
        }
        if !existing.iter().any(|c| c == name) {
            tracing::debug!(column = %name, %json_path, "adding generated column to runs");
            // Safe to splice: `name` and `json_path` passed `validate`.
            let ddl = format!(
                "ALTER TABLE runs ADD COLUMN \"{name}\" \
                 GENERATED ALWAYS AS (json_extract(params, '{json_path}')) VIRTUAL"
            );
            sqlx::query(&ddl)
                .execute(&mut *conn)
                .await
                .map_err(sql_err(format!("adding column {name} to runs")))?;
        }
        let index = format!("CREATE INDEX IF NOT EXISTS \"runs_{name}\" ON runs (\"{name}\")");
        sqlx::query(&index)
            .execute(&mut *conn)
            .await
            .map_err(sql_err(format!("indexing column {name} of runs")))?;
        if !recorded.contains_key(name) {
            sqlx::query("INSERT INTO swept_columns (name, json_path) VALUES (?, ?)")
                .bind(name)
                .bind(json_path)
                .execute(&mut *conn)
                .await
                .map_err(sql_err(format!("recording column {name} in swept_columns")))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(column: &str, json_path: &str) -> SweptKey {
        SweptKey {
            column: column.into(),
            json_path: json_path.into(),
        }
    }

    #[test]
    fn accepts_plain_names_and_paths() {
        assert!(validate(&key("lambda", "$.lambda")).is_ok());
        assert!(validate(&key("seed_2", "$.sample.Seed_2")).is_ok());
    }

    #[test]
    fn rejects_anything_that_could_break_out_of_the_ddl() {
        for (c, p) in [
            ("Lambda", "$.lambda"),
            ("1x", "$.x"),
            ("", "$.x"),
            ("a\"b", "$.x"),
            ("a-b", "$.x"),
            ("x", "lambda"),
            ("x", "$."),
            ("x", "$.a..b"),
            ("x", "$.a."),
            ("x", "$.a'); DROP TABLE runs; --"),
            ("x", "$.a[0]"),
            ("x", "$.ä"),
        ] {
            assert!(validate(&key(c, p)).is_err(), "{c:?} {p:?} accepted");
        }
    }

    #[test]
    fn one_column_one_path() {
        let a = key("lambda", "$.lambda");
        let b = key("lambda", "$.sample.lambda");
        assert_eq!(collect([&a, &a]).map(|m| m.len()).ok(), Some(1));
        assert!(collect([&a, &b]).is_err());
    }
}
