//! Snapshot files: the one compare-or-bless function every suite uses.
//!
//! A test produces text and the path of its snapshot; without `PMSMC_BLESS=1` the two must
//! be equal (the message names the first differing line), with it the snapshot is written.
//! Review the diff after blessing.

use std::path::{Path, PathBuf};

/// Whether this run writes snapshots (`PMSMC_BLESS=1`) instead of comparing with them.
pub fn blessing() -> bool {
    std::env::var_os("PMSMC_BLESS").is_some_and(|v| v == "1")
}

/// Compare `text` with the snapshot at `path`, or write it when blessing. The error says
/// where the first difference is.
pub fn check(path: &Path, text: &str) -> Result<(), String> {
    let want = std::fs::read_to_string(path).ok();
    if blessing() {
        if want.as_deref() != Some(text) {
            if let Some(d) = path.parent() {
                std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
            }
            std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))?;
        }
        return Ok(());
    }
    let Some(want) = want else {
        return Err(format!(
            "{}: no snapshot (PMSMC_BLESS=1 writes it)",
            path.display()
        ));
    };
    if want == text {
        return Ok(());
    }
    let line = want
        .lines()
        .zip(text.lines())
        .position(|(a, b)| a != b)
        .unwrap_or(want.lines().count().min(text.lines().count()));
    Err(format!(
        "{}:{}: differs from the output: {:?} in the snapshot, {:?} now",
        path.display(),
        line + 1,
        want.lines().nth(line).unwrap_or("(end)"),
        text.lines().nth(line).unwrap_or("(end)")
    ))
}

/// Check every `(path, text)`; with `dir`, also refuse files in it that no test produces
/// (stale snapshots; removed when blessing). Panics with every difference.
pub fn check_all(items: &[(PathBuf, String)], dir: Option<&Path>) {
    let mut errors: Vec<String> = items
        .iter()
        .filter_map(|(p, t)| check(p, t).err())
        .collect();
    if let Some(dir) = dir {
        for f in files_under(dir) {
            if !items.iter().any(|(p, _)| *p == f) {
                if blessing() {
                    let _ = std::fs::remove_file(&f);
                } else {
                    errors.push(format!(
                        "{}: no test produces it (PMSMC_BLESS=1 removes it)",
                        f.display()
                    ));
                }
            }
        }
    }
    assert!(
        errors.is_empty(),
        "{} snapshot(s) differ; if the change is intended, run the test with PMSMC_BLESS=1 and review the diff:\n{}",
        errors.len(),
        errors.join("\n")
    );
}

fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = vec![];
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(files_under(&p));
        } else {
            out.push(p);
        }
    }
    out
}
