//! `polydem query "SQL"`: read-only SQL against the database, printed as an aligned table, CSV or
//! JSON, so nobody needs the sqlite3 program.

use super::output::Out;
use crate::cli::{QueryArgs, QueryFormat};
use crate::store::{QuerySink, StoreError};
use anyhow::Context;
use serde_json::Value;
use std::fmt::Write as _;

/// Rows a table is aligned on: the widths come from the first this many rows, later rows are
/// printed as they come (a longer cell only shifts its own line).
const TABLE_ALIGN_ROWS: usize = 1000;

/// Open the database read-only, run the SQL and print the result in the chosen format, row by
/// row as SQLite returns them.
pub fn run(args: &QueryArgs) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let mut printer = Printer::new(args.format);
    runtime.block_on(async {
        let store = super::status::open(&args.db).await?;
        let result = store.query_each(&args.sql, &mut printer).await;
        store.close().await;
        result.map_err(|e| match e {
            StoreError::WriteRefused { message, .. } => anyhow::anyhow!(
                "the query command is read-only and refused a statement that writes ({message}); \
                 the database changes only through polydem run/resume"
            ),
            other => anyhow::Error::new(other),
        })
    })?;
    printer.finish()
}

/// Turns columns and rows into the chosen format as they arrive.
struct Printer {
    format: QueryFormat,
    out: Out,
    columns: Vec<String>,
    /// Table rows held back until the widths are known.
    held: Vec<Vec<Value>>,
    widths: Option<(Vec<usize>, Vec<bool>)>,
    json_keys: Vec<String>,
    rows: usize,
}

impl Printer {
    fn new(format: QueryFormat) -> Self {
        Self {
            format,
            out: Out::default(),
            columns: Vec::new(),
            held: Vec::new(),
            widths: None,
            json_keys: Vec::new(),
            rows: 0,
        }
    }

    /// Print the table header and the rows held back for alignment.
    fn flush_table(&mut self) -> bool {
        let held = std::mem::take(&mut self.held);
        let text = table(&self.columns, &held);
        self.widths = Some(table_layout(&self.columns, &held));
        self.out.write(&text)
    }

    fn finish(mut self) -> anyhow::Result<()> {
        match self.format {
            QueryFormat::Json if self.rows == 0 => self.out.write("[]\n"),
            QueryFormat::Json => self.out.write("\n]\n"),
            QueryFormat::Table if self.widths.is_none() => self.flush_table(),
            _ => true,
        };
        self.out.finish()
    }
}

impl QuerySink for Printer {
    fn columns(&mut self, columns: &[String]) -> bool {
        self.columns = columns.to_vec();
        match self.format {
            QueryFormat::Csv => {
                let header: Vec<String> = columns
                    .iter()
                    .map(|c| csv_field(&Value::String(c.clone())))
                    .collect();
                self.out.write(&format!("{}\n", header.join(",")))
            }
            QueryFormat::Json => {
                self.json_keys = json_keys(columns);
                true
            }
            QueryFormat::Table => true,
        }
    }

    fn row(&mut self, row: Vec<Value>) -> bool {
        self.rows += 1;
        match self.format {
            QueryFormat::Csv => {
                let fields: Vec<String> = row.iter().map(csv_field).collect();
                self.out.write(&format!("{}\n", fields.join(",")))
            }
            QueryFormat::Json => {
                let open = if self.rows == 1 { "[\n" } else { ",\n" };
                self.out
                    .write(&format!("{open}{}", json_row(&self.json_keys, &row)))
            }
            QueryFormat::Table => match &self.widths {
                Some((widths, numeric)) => self.out.write(&table_line(
                    &row.iter().map(table_cell).collect::<Vec<_>>(),
                    widths,
                    numeric,
                )),
                None => {
                    self.held.push(row);
                    if self.held.len() >= TABLE_ALIGN_ROWS {
                        return self.flush_table();
                    }
                    true
                }
            },
        }
    }
}

/// A cell as table text: NULL spelled out, control characters escaped so a row stays one line.
pub(crate) fn table_cell(v: &Value) -> String {
    match v {
        Value::Null => "NULL".into(),
        Value::String(s) => s
            .chars()
            .map(|c| match c {
                '\n' => "\\n".to_string(),
                '\r' => "\\r".to_string(),
                '\t' => "\\t".to_string(),
                c if c.is_control() => c.escape_unicode().to_string(),
                c => c.to_string(),
            })
            .collect(),
        other => other.to_string(),
    }
}

/// Column widths and which columns are numeric (only numbers and NULL: right-aligned).
fn table_layout(columns: &[String], rows: &[Vec<Value>]) -> (Vec<usize>, Vec<bool>) {
    let numeric: Vec<bool> = (0..columns.len())
        .map(|i| {
            rows.iter().any(|r| r[i].is_number())
                && rows.iter().all(|r| r[i].is_number() || r[i].is_null())
        })
        .collect();
    let mut widths: Vec<usize> = columns.iter().map(|c| c.chars().count()).collect();
    for row in rows {
        for (w, v) in widths.iter_mut().zip(row) {
            *w = (*w).max(table_cell(v).chars().count());
        }
    }
    (widths, numeric)
}

/// One aligned line.
fn table_line(cells: &[String], widths: &[usize], numeric: &[bool]) -> String {
    let mut l = String::new();
    for (i, cell) in cells.iter().enumerate() {
        if i > 0 {
            l.push_str("  ");
        }
        let w = widths.get(i).copied().unwrap_or(0);
        if numeric.get(i).copied().unwrap_or(false) {
            let _ = write!(l, "{cell:>w$}");
        } else {
            let _ = write!(l, "{cell:<w$}");
        }
    }
    let mut l = l.trim_end().to_string();
    l.push('\n');
    l
}

/// Aligned columns: header, a rule line, the rows.
fn table(columns: &[String], rows: &[Vec<Value>]) -> String {
    let (widths, numeric) = table_layout(columns, rows);
    let mut out = table_line(columns, &widths, &numeric);
    let rules: Vec<String> = widths.iter().map(|&w| "-".repeat(w)).collect();
    out.push_str(&table_line(&rules, &widths, &numeric));
    for row in rows {
        let cells: Vec<String> = row.iter().map(table_cell).collect();
        out.push_str(&table_line(&cells, &widths, &numeric));
    }
    out
}

/// One CSV field with RFC 4180 quoting (quotes around fields holding a comma, a quote, CR or
/// LF; inner quotes doubled). NULL is an empty field, the empty string a quoted `""`.
pub(crate) fn csv_field(v: &Value) -> String {
    let s = match v {
        Value::Null => return String::new(),
        Value::String(s) if s.is_empty() => return "\"\"".into(),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    if s.contains([',', '"', '\r', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s
    }
}

/// JSON object keys in column order (a repeated column name gets a `_2`, `_3`, … suffix so no
/// value is lost), already quoted.
fn json_keys(columns: &[String]) -> Vec<String> {
    let mut keys: Vec<String> = Vec::with_capacity(columns.len());
    for c in columns {
        let mut key = c.clone();
        let mut n = 2;
        while keys.contains(&key) {
            key = format!("{c}_{n}");
            n += 1;
        }
        keys.push(key);
    }
    keys.iter()
        .map(|k| Value::String(k.clone()).to_string())
        .collect()
}

/// One row as a JSON object line of the output array.
fn json_row(keys: &[String], row: &[Value]) -> String {
    let mut out = String::from("  {");
    for (i, (key, value)) in keys.iter().zip(row).enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        let _ = write!(out, "{key}: {value}");
    }
    out.push('}');
    out
}
