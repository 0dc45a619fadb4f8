//! CSV export: one file per topic, columns flattened from each message's JSON form.

use crate::dispatch::decode_json;
use crate::reader::Recording;
use crate::{BINCODE_ENCODING, RecordingError, Result, io_err};
use serde_json::Value;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Arrays longer than this become a single `<path>.len` column (a model file's bytes would
/// otherwise become millions of columns).
pub const MAX_ARRAY_COLUMNS: usize = 256;

/// Flattens a JSON value into (column, cell) pairs: object fields join with '.', array elements
/// by index (`zones.0.air_temperature_c`), null → empty cell.
pub fn flatten_json(value: &Value, out: &mut Vec<(String, String)>) {
    fn walk(value: &Value, path: &mut String, out: &mut Vec<(String, String)>) {
        let mut child = |key: &str, v: &Value, path: &mut String| {
            let len = path.len();
            if !path.is_empty() {
                path.push('.');
            }
            path.push_str(key);
            walk(v, path, out);
            path.truncate(len);
        };
        match value {
            Value::Object(map) => {
                for (k, v) in map {
                    child(k, v, path);
                }
            }
            Value::Array(items) if items.len() > MAX_ARRAY_COLUMNS => {
                child("len", &Value::from(items.len()), path);
            }
            Value::Array(items) => {
                for (i, v) in items.iter().enumerate() {
                    child(&i.to_string(), v, path);
                }
            }
            Value::Null => out.push((path.clone(), String::new())),
            Value::Bool(b) => out.push((path.clone(), b.to_string())),
            Value::Number(n) => out.push((path.clone(), n.to_string())),
            Value::String(s) => out.push((path.clone(), s.clone())),
        }
    }
    let mut path = String::new();
    walk(value, &mut path, out);
}

/// The CSV dialect of the export: the `csv` crate's defaults, spelled out because the export's
/// bytes are compared across builds (`scripts/compare-recordings.sh`): ',' between fields, '\n'
/// after each record, and a field quoted only when it contains ',', '"', '\r' or '\n' (inner
/// quotes doubled).
fn csv_writer<W: std::io::Write>(out: W) -> ::csv::Writer<W> {
    ::csv::WriterBuilder::new()
        .delimiter(b',')
        .terminator(::csv::Terminator::Any(b'\n'))
        .quote_style(::csv::QuoteStyle::Necessary)
        .double_quote(true)
        .from_writer(out)
}

/// Writes `<dir>/<topic>.csv` for every bincode topic of the recording that has messages.
/// Columns: `log_time_ns`, `publish_time_ns`, `sequence`, then the flattened message in the order
/// fields first appear (later-appearing columns, e.g. an `Option` that becomes `Some`, are
/// appended; rows lacking a column leave it empty). Returns the files with their row counts.
pub fn export_csv(path: impl AsRef<Path>, dir: impl AsRef<Path>) -> Result<Vec<(String, PathBuf, u64)>> {
    let recording = Recording::open(path.as_ref())?;
    let dir = dir.as_ref();
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let mut written = Vec::new();
    for topic in recording.summary().topics {
        if topic.message_encoding != BINCODE_ENCODING || topic.message_count == 0 {
            continue;
        }
        // Pass 1: the column set (stable: order of first appearance).
        let mut columns: Vec<String> = Vec::new();
        let mut index: HashMap<String, usize> = HashMap::new();
        let mut cells = Vec::new();
        for message in recording.raw_messages(&[&topic.topic])? {
            let message = message?;
            flatten_message(&recording, &message, &mut cells)?;
            for (column, _) in cells.drain(..) {
                if !index.contains_key(&column) {
                    index.insert(column.clone(), columns.len());
                    columns.push(column);
                }
            }
        }
        // Pass 2: the rows.
        let file_path = dir.join(format!("{}.csv", topic.topic.replace('/', "_")));
        let file = std::fs::File::create(&file_path).map_err(io_err(&file_path))?;
        let csv_err = |e: ::csv::Error| io_err(&file_path)(e.into());
        let mut out = csv_writer(file);
        let header =
            ["log_time_ns", "publish_time_ns", "sequence"].into_iter().chain(columns.iter().map(String::as_str));
        out.write_record(header).map_err(csv_err)?;
        let mut row = vec![String::new(); columns.len()];
        let mut rows = 0u64;
        for message in recording.raw_messages(&[&topic.topic])? {
            let message = message?;
            flatten_message(&recording, &message, &mut cells)?;
            row.iter_mut().for_each(String::clear);
            for (column, value) in cells.drain(..) {
                row[index[&column]] = value;
            }
            let times = [message.log_time, message.publish_time, u64::from(message.sequence)].map(|n| n.to_string());
            let record = times.iter().map(String::as_str).chain(row.iter().map(String::as_str));
            out.write_record(record).map_err(csv_err)?;
            rows += 1;
        }
        out.flush().map_err(io_err(&file_path))?;
        written.push((topic.topic.clone(), file_path, rows));
    }
    Ok(written)
}

fn flatten_message(
    recording: &Recording,
    message: &crate::RawMessage,
    cells: &mut Vec<(String, String)>,
) -> Result<()> {
    let value = match decode_json(message) {
        Some(Ok(value)) => value,
        Some(Err(source)) => {
            return Err(RecordingError::Decode {
                path: recording.path().to_path_buf(),
                topic: message.topic().into(),
                sequence: message.sequence,
                source,
            });
        }
        None => {
            return Err(RecordingError::Invalid {
                path: recording.path().to_path_buf(),
                reason: format!("topic {:?}: unknown message type {:?}", message.topic(), message.type_name()),
            });
        }
    };
    flatten_json(&value, cells);
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn fields_are_quoted_only_when_they_must_be() {
        // The quoting of the hand-written writer this replaced, byte for byte.
        let mut out = super::csv_writer(Vec::new());
        out.write_record(["plain", "a,b", "say \"hi\"", "", "two\nlines", "cr\r", "12.5"]).unwrap();
        out.write_record([""; 7]).unwrap();
        let bytes = out.into_inner().unwrap();
        assert_eq!(
            String::from_utf8(bytes).unwrap(),
            "plain,\"a,b\",\"say \"\"hi\"\"\",,\"two\nlines\",\"cr\r\",12.5\n,,,,,,\n"
        );
    }
}
