//! `results.csv`: read back for `--resume` (a line cut short by a kill is dropped), appended
//! row by row as cells finish, and rewritten sorted at the end so the same study gives the
//! same file.

use super::{Condition, Row};
use std::collections::HashSet;
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;

/// What identifies a row: instance, seed, knowledge, noise (bits), method.
pub type Key = (String, u64, String, u64, String);

/// The key of `method`'s row for `instance`, `seed` and `c`.
pub fn key(instance: &str, seed: u64, c: &Condition, method: &str) -> Key {
    (
        instance.to_string(),
        seed,
        c.knowledge.name().to_string(),
        c.obs_noise().to_bits(),
        method.to_string(),
    )
}

/// The rows already in `path` (none if it does not exist). A last line without its newline
/// (the study was killed mid-write) is cut off the file.
pub fn read<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<T>, String> {
    let mut file = match OpenOptions::new().read(true).write(true).open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(format!("{}: {e}", path.display())),
    };
    let mut text = String::new();
    file.read_to_string(&mut text)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let whole = text.rfind('\n').map_or(0, |i| i + 1);
    if whole < text.len() {
        file.set_len(whole as u64)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        text.truncate(whole);
    }
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    reader
        .deserialize()
        .enumerate()
        .map(|(i, r)| r.map_err(|e| format!("{}: row {}: {e}", path.display(), i + 1)))
        .collect()
}

/// Appends rows to `path`, with the header first if the file is new or empty.
pub fn append<T: serde::Serialize>(path: &Path, rows: &[T]) -> Result<(), String> {
    let fail = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let mut file = OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| fail(&e))?;
    let empty = file.seek(SeekFrom::End(0)).map_err(|e| fail(&e))? == 0;
    let mut w = csv::WriterBuilder::new()
        .has_headers(empty)
        .from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(|e| fail(&e))?;
    }
    let bytes = w.into_inner().map_err(|e| fail(&e))?;
    // One write per cell: a kill leaves whole cells and at most one cut line.
    file.write_all(&bytes).map_err(|e| fail(&e))?;
    Ok(())
}

/// Rewrites `path` with `rows` sorted by `key`, through a temporary file and a rename.
pub fn rewrite_sorted<T: serde::Serialize, K: Ord>(
    path: &Path,
    rows: &mut [T],
    key: impl Fn(&T) -> K,
) -> Result<(), String> {
    rows.sort_by_key(key);
    let tmp = path.with_extension("csv.tmp");
    let fail = |e: &dyn std::fmt::Display| format!("{}: {e}", tmp.display());
    {
        let file = File::create(&tmp).map_err(|e| fail(&e))?;
        let mut w = csv::Writer::from_writer(file);
        for r in rows.iter() {
            w.serialize(r).map_err(|e| fail(&e))?;
        }
        w.flush().map_err(|e| fail(&e))?;
    }
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))
}

/// The keys of `rows`.
pub fn keys(rows: &[Row]) -> HashSet<Key> {
    rows.iter().map(Row::key).collect()
}
