//! Arbitrary read-only SQL for `polydem query`, so nobody needs the sqlite3 program.

use super::error::{is_busy, is_readonly_refusal};
use super::{Store, StoreError};
use futures_core::Stream;
use serde_json::Value;
use sqlx::sqlite::SqliteRow;
use sqlx::{Column, Executor, Row, Statement, TypeInfo, ValueRef};

/// Receives a query's result as it is read: the column names once, then each row.
pub trait QuerySink {
    /// The column names; `false` stops the query.
    fn columns(&mut self, columns: &[String]) -> bool;
    /// One row, a value per column; `false` stops the query.
    fn row(&mut self, row: Vec<Value>) -> bool;
}

/// Collects the whole result.
#[derive(Debug, Default)]
struct Collect {
    columns: Vec<String>,
    rows: Vec<Vec<Value>>,
}

impl QuerySink for Collect {
    fn columns(&mut self, columns: &[String]) -> bool {
        self.columns = columns.to_vec();
        true
    }
    fn row(&mut self, row: Vec<Value>) -> bool {
        self.rows.push(row);
        true
    }
}

impl Store {
    /// Run arbitrary SQL on a read-only connection (SQLite's read-only open flag plus
    /// `query_only = ON`, even when this store is writable): the column names go to `sink`
    /// once, then each row as it is read, as JSON values: INTEGER →
    /// number, REAL → number (non-finite → null), TEXT → string, BLOB → lowercase hex string,
    /// NULL → null. A result of any size streams through in constant memory; a callback returns
    /// `false` to stop early (e.g. the reader of the output went away).
    ///
    /// A statement that would write is [`StoreError::WriteRefused`]; any other SQL error is
    /// [`StoreError::Sql`] carrying SQLite's message. Several statements separated by `;` run in
    /// order; their rows must share the first statement's columns.
    pub async fn query_each(&self, sql: &str, sink: &mut dyn QuerySink) -> Result<(), StoreError> {
        self.query_each_within(sql, sink, None).await
    }

    /// [`Store::query_each`] stopped by SQLite once it has run for `limit`
    /// ([`StoreError::TimedOut`]): a query from a web page must not hold a connection for ever.
    #[tracing::instrument(level = "debug", skip_all, fields(db = %self.path().display()))]
    pub async fn query_each_within<S: QuerySink + ?Sized>(
        &self,
        sql: &str,
        sink: &mut S,
        limit: Option<std::time::Duration>,
    ) -> Result<(), StoreError> {
        // `VACUUM INTO 'file'` is refused by the read-only connection only after SQLite has
        // created the (empty) target file; refuse it before it gets that far.
        if has_keyword(sql, "vacuum") {
            return Err(StoreError::WriteRefused {
                path: self.inner.path.clone(),
                message: "VACUUM writes a database file".into(),
            });
        }
        let mut conn = self
            .inner
            .read_pool
            .acquire()
            .await
            .map_err(|e| self.sql_error("opening a read-only connection", e))?;
        // The SQL may change connection state (`PRAGMA query_only = OFF` followed by a temporary
        // table that would shadow a real one in later queries); such a connection is not
        // returned to the pool. The file itself is safe either way: the open flag is read-only.
        conn.close_on_drop();
        if let Some(limit) = limit {
            let deadline = std::time::Instant::now() + limit;
            conn.lock_handle()
                .await
                .map_err(|e| self.sql_error("opening a read-only connection", e))?
                .set_progress_handler(PROGRESS_OPS, move || std::time::Instant::now() < deadline);
        }
        let timed_out = |e: &sqlx::Error| {
            limit
                .filter(|_| is_interrupted(e))
                .map(|l| StoreError::TimedOut {
                    seconds: l.as_secs_f64(),
                })
        };
        let statement = (&mut *conn)
            .prepare(sql)
            .await
            .map_err(|e| timed_out(&e).unwrap_or_else(|| self.query_error(e, sql)))?;
        let columns: Vec<String> = statement
            .columns()
            .iter()
            .map(|c| c.name().to_string())
            .collect();
        if !sink.columns(&columns) {
            return Ok(());
        }
        let mut rows = std::pin::pin!(statement.query().fetch(&mut *conn));
        while let Some(row) = std::future::poll_fn(|cx| rows.as_mut().poll_next(cx)).await {
            let row = row.map_err(|e| timed_out(&e).unwrap_or_else(|| self.query_error(e, sql)))?;
            if row.len() != columns.len() {
                return Err(StoreError::Invalid {
                    what: "query".into(),
                    reason: format!(
                        "its statements return different columns ({} and {}); run them one \
                         at a time",
                        columns.len(),
                        row.len()
                    ),
                });
            }
            let values = (0..row.len())
                .map(|i| json_value(&row, i).map_err(|e| self.query_error(e, sql)))
                .collect::<Result<Vec<Value>, StoreError>>()?;
            if !sink.row(values) {
                break;
            }
        }
        Ok(())
    }

    /// [`Store::query_each`] collected: the column names and every row.
    pub async fn query(&self, sql: &str) -> Result<(Vec<String>, Vec<Vec<Value>>), StoreError> {
        self.query_within(sql, None).await
    }

    /// [`Store::query`] with [`Store::query_each_within`]'s time limit.
    pub async fn query_within(
        &self,
        sql: &str,
        limit: Option<std::time::Duration>,
    ) -> Result<(Vec<String>, Vec<Vec<Value>>), StoreError> {
        let mut all = Collect::default();
        self.query_each_within(sql, &mut all, limit).await?;
        Ok((all.columns, all.rows))
    }

    /// A write refusal becomes [`StoreError::WriteRefused`]; anything else an SQL error. A
    /// PRAGMA that changes the file (`journal_mode = DELETE`) fails on a read-only connection
    /// with SQLITE_BUSY at once, not after a wait: that too is a refusal, not a lock.
    fn query_error(&self, e: sqlx::Error, sql: &str) -> StoreError {
        if has_keyword(sql, "pragma") && is_busy(&e) {
            return StoreError::WriteRefused {
                path: self.inner.path.clone(),
                message: "this PRAGMA changes the database file".into(),
            };
        }
        if is_readonly_refusal(&e) {
            let message = match &e {
                sqlx::Error::Database(db) => db.message().to_string(),
                other => other.to_string(),
            };
            StoreError::WriteRefused {
                path: self.inner.path.clone(),
                message,
            }
        } else {
            self.sql_error("running the query", e)
        }
    }
}

/// SQLite virtual-machine instructions between two looks at a query's clock (a few
/// microseconds of work).
const PROGRESS_OPS: i32 = 1000;

/// Whether SQLite stopped the statement because the progress handler said so
/// (`SQLITE_INTERRUPT`).
fn is_interrupted(e: &sqlx::Error) -> bool {
    matches!(e, sqlx::Error::Database(db) if db.code().as_deref() == Some("9"))
}

/// The value of column `i` by its storage class (SQLite is dynamically typed: the declared
/// column type says nothing certain about a value).
fn json_value(row: &SqliteRow, i: usize) -> Result<Value, sqlx::Error> {
    let raw = row.try_get_raw(i)?;
    if raw.is_null() {
        return Ok(Value::Null);
    }
    let class = raw.type_info().name().to_string();
    Ok(match class.as_str() {
        "INTEGER" => Value::from(row.try_get_unchecked::<i64, _>(i)?),
        "REAL" => real(row.try_get_unchecked::<f64, _>(i)?),
        "BLOB" => Value::String(hex(&row.try_get_unchecked::<Vec<u8>, _>(i)?)),
        "TEXT" => Value::String(row.try_get_unchecked::<String, _>(i)?),
        // Not produced for values (only for declared types), but be lenient: try the
        // storage classes in turn.
        _ => match row.try_get_unchecked::<i64, _>(i) {
            Ok(v) => Value::from(v),
            Err(_) => match row.try_get_unchecked::<f64, _>(i) {
                Ok(v) => real(v),
                Err(_) => Value::String(row.try_get_unchecked::<String, _>(i)?),
            },
        },
    })
}

/// Whether `sql` holds `keyword` (lowercase) as a bare word, outside string literals, quoted
/// identifiers and comments.
fn has_keyword(sql: &str, keyword: &str) -> bool {
    let mut chars = sql.chars().peekable();
    let mut word = String::new();
    let mut found = false;
    let mut end_word = |word: &mut String| {
        found |= word.eq_ignore_ascii_case(keyword);
        word.clear();
    };
    while let Some(c) = chars.next() {
        if c.is_alphanumeric() || c == '_' || c == '$' {
            word.push(c);
            continue;
        }
        end_word(&mut word);
        let close = match c {
            '\'' => '\'',
            '"' => '"',
            '`' => '`',
            '[' => ']',
            '-' if chars.peek() == Some(&'-') => '\n',
            '/' if chars.peek() == Some(&'*') => {
                chars.next();
                let mut prev = ' ';
                for c in chars.by_ref() {
                    if prev == '*' && c == '/' {
                        break;
                    }
                    prev = c;
                }
                continue;
            }
            _ => continue,
        };
        // A doubled quote inside a literal closes and reopens it, which this loop handles as
        // two adjacent literals.
        for c in chars.by_ref() {
            if c == close {
                break;
            }
        }
    }
    end_word(&mut word);
    found
}

/// A REAL as a JSON number; JSON has no NaN or infinity, so those become null.
fn real(v: f64) -> Value {
    serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number)
}

/// Lowercase hex of a BLOB.
fn hex(bytes: &[u8]) -> String {
    const DIGITS: &[u8; 16] = b"0123456789abcdef";
    let mut s = String::with_capacity(bytes.len() * 2);
    for b in bytes {
        s.push(char::from(DIGITS[usize::from(b >> 4)]));
        s.push(char::from(DIGITS[usize::from(b & 0x0f)]));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vacuum_found_only_as_a_bare_word() {
        assert!(has_keyword("VACUUM INTO '/tmp/x.db'", "vacuum"));
        assert!(has_keyword("select 1;\n  vacuum", "vacuum"));
        assert!(has_keyword("/* c */vacuum", "vacuum"));
        assert!(!has_keyword(
            "SELECT 'vacuum', \"vacuum\", [vacuum] FROM t",
            "vacuum"
        ));
        assert!(!has_keyword("SELECT vacuums -- vacuum\n", "vacuum"));
        assert!(!has_keyword("SELECT 1 /* vacuum */", "vacuum"));
        assert!(!has_keyword("SELECT 'it''s vacuum'", "vacuum"));
    }

    #[test]
    fn hex_and_non_finite() {
        assert_eq!(hex(&[0x00, 0xab, 0x10]), "00ab10");
        assert_eq!(real(f64::INFINITY), Value::Null);
        assert_eq!(real(2.5), serde_json::json!(2.5));
    }
}
