//! Writing the emitted files into an output folder, all or nothing.
//!
//! Owns: the one way the CLI and the build.rs API put files on disk. Each file is first
//! written to a temporary file with a unique name, created exclusively in the output folder
//! (`create_new`: O_CREAT | O_EXCL, so an existing file or symbolic link at that name is
//! never opened or followed); only when every temporary file is complete and synced are they
//! renamed over their targets. A failure at any step removes every temporary file; a failure
//! during the renames puts back the targets already replaced (from hard-linked backups) or
//! removes those that did not exist before. Concurrent writers into one folder never share a
//! temporary name, so each either succeeds or fails cleanly. Must not: write outside `dir`,
//! or leave a temporary file behind.

use crate::error::{Diagnostic, Result};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// How a file was handled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Written {
    /// Written (new, or its contents changed).
    Yes,
    /// Already held exactly these bytes: left alone (its mtime too).
    Unchanged,
}

fn io_error(path: &Path, what: &str, e: std::io::Error) -> Diagnostic {
    Diagnostic::internal(format!("{what}: {e}")).file(path)
}

/// A name for a temporary file that no other writer (thread or process) will pick.
fn unique_suffix() -> String {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    // Mix the address of a stack value in as well: differs between processes with ASLR.
    let local = 0u8;
    let addr = &local as *const u8 as u64;
    let mix =
        crate::ingest::fnv1a64(&[t.to_le_bytes(), addr.to_le_bytes(), n.to_le_bytes()].concat());
    format!("{}.{n}.{mix:016x}", std::process::id())
}

/// Create a new file next to `target`, exclusively, with a fresh unique name.
fn create_exclusive(dir: &Path, stem: &str, tag: &str) -> Result<(PathBuf, File)> {
    let mut last = None;
    for _ in 0..16 {
        let p = dir.join(format!(".{stem}.{}.{tag}", unique_suffix()));
        match OpenOptions::new().write(true).create_new(true).open(&p) {
            Ok(f) => return Ok((p, f)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => last = Some(e),
            Err(e) => return Err(io_error(&p, "cannot create a temporary output file", e)),
        }
    }
    let e = last.unwrap_or_else(|| std::io::Error::other("no unique name"));
    Err(io_error(dir, "cannot create a temporary output file", e))
}

/// Whether `name` is a plain file name (no folder part, not `.`/`..`).
fn plain_name(name: &str) -> bool {
    !name.is_empty()
        && name != "."
        && name != ".."
        && !name.contains(['/', '\\', '\0'])
        && name.len() <= 200
}

/// Write every `(name, bytes)` into `dir` (created if missing), all or nothing. With
/// `skip_unchanged`, a file that already holds exactly its bytes is not rewritten.
pub fn write_all(
    dir: &Path,
    files: &[(String, Vec<u8>)],
    skip_unchanged: bool,
) -> Result<Vec<Written>> {
    for (name, _) in files {
        if !plain_name(name) {
            return Err(Diagnostic::internal(format!(
                "output file name `{name}` is not a plain file name"
            )));
        }
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| io_error(dir, "cannot create the output directory", e))?;
    let mut status = Vec::with_capacity(files.len());
    // 1. Temporary files, all complete and synced.
    let mut tmps: Vec<Option<PathBuf>> = Vec::with_capacity(files.len());
    let cleanup = |tmps: &[Option<PathBuf>]| {
        for t in tmps.iter().flatten() {
            let _ = std::fs::remove_file(t);
        }
    };
    for (name, data) in files {
        let target = dir.join(name);
        if skip_unchanged && std::fs::read(&target).is_ok_and(|old| old == *data) {
            status.push(Written::Unchanged);
            tmps.push(None);
            continue;
        }
        let (tmp, mut f) = match create_exclusive(dir, name, "pmsmc-tmp") {
            Ok(x) => x,
            Err(e) => {
                cleanup(&tmps);
                return Err(e);
            }
        };
        tmps.push(Some(tmp.clone()));
        if let Err(e) = f.write_all(data).and_then(|_| f.sync_all()) {
            cleanup(&tmps);
            return Err(io_error(&target, "cannot write the output", e));
        }
        status.push(Written::Yes);
    }
    // 2. Renames; on a failure, undo the ones done.
    // (target, backup of what it held, or None when it did not exist)
    let mut done: Vec<(PathBuf, Option<PathBuf>)> = Vec::new();
    let undo = |done: &[(PathBuf, Option<PathBuf>)]| {
        for (target, backup) in done.iter().rev() {
            match backup {
                Some(b) => {
                    let _ = std::fs::rename(b, target);
                }
                None => {
                    let _ = std::fs::remove_file(target);
                }
            }
        }
    };
    let drop_backups = |done: &[(PathBuf, Option<PathBuf>)]| {
        for (_, b) in done {
            if let Some(b) = b {
                let _ = std::fs::remove_file(b);
            }
        }
    };
    for (k, (name, _)) in files.iter().enumerate() {
        let Some(tmp) = &tmps[k] else { continue };
        let target = dir.join(name);
        // A backup of the current target (a hard link: no copy, created exclusively).
        let backup = match std::fs::symlink_metadata(&target) {
            Ok(m) if m.is_file() => {
                let b = dir.join(format!(".{name}.{}.pmsmc-old", unique_suffix()));
                std::fs::hard_link(&target, &b).ok().map(|_| b)
            }
            _ => None,
        };
        if let Err(e) = std::fs::rename(tmp, &target) {
            if let Some(b) = &backup {
                let _ = std::fs::remove_file(b);
            }
            undo(&done);
            drop_backups(&done);
            cleanup(&tmps[k..]);
            return Err(io_error(&target, "cannot write the output", e));
        }
        done.push((target, backup));
    }
    drop_backups(&done);
    Ok(status)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("pmsmc-output-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn writes_all_and_leaves_no_temporary() {
        let d = temp_dir("ok");
        let files = vec![
            ("a.h".to_string(), b"A".to_vec()),
            ("a.c".to_string(), b"C".to_vec()),
        ];
        assert_eq!(write_all(&d, &files, false).unwrap(), vec![Written::Yes; 2]);
        assert_eq!(names(&d), ["a.c", "a.h"]);
        assert_eq!(
            write_all(&d, &files, true).unwrap(),
            vec![Written::Unchanged; 2]
        );
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_failed_second_rename_restores_the_first() {
        let d = temp_dir("undo");
        std::fs::write(d.join("a.h"), "old").unwrap();
        std::fs::create_dir(d.join("a.c")).unwrap(); // the rename onto a folder fails
        let files = vec![
            ("a.h".to_string(), b"new".to_vec()),
            ("a.c".to_string(), b"C".to_vec()),
        ];
        assert!(write_all(&d, &files, false).is_err());
        assert_eq!(std::fs::read_to_string(d.join("a.h")).unwrap(), "old");
        assert_eq!(names(&d), ["a.c", "a.h"]);
        // A target that did not exist before is removed again.
        std::fs::remove_file(d.join("a.h")).unwrap();
        assert!(write_all(&d, &files, false).is_err());
        assert_eq!(names(&d), ["a.c"]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn symlinks_are_never_followed() {
        let d = temp_dir("link");
        let outside = temp_dir("link-outside");
        let victim = outside.join("victim");
        std::fs::write(&victim, "keep").unwrap();
        // A link at the target name: replaced by the file, the victim untouched.
        std::os::unix::fs::symlink(&victim, d.join("a.h")).unwrap();
        write_all(&d, &[("a.h".to_string(), b"new".to_vec())], false).unwrap();
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
        assert!(!std::fs::symlink_metadata(d.join("a.h"))
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read_to_string(d.join("a.h")).unwrap(), "new");
        std::fs::remove_dir_all(&d).unwrap();
        std::fs::remove_dir_all(&outside).unwrap();
    }

    #[test]
    fn names_with_folders_are_refused() {
        let d = temp_dir("names");
        for bad in ["../x.h", "a/b.h", "", ".."] {
            assert!(
                write_all(&d, &[(bad.to_string(), vec![])], false).is_err(),
                "{bad}"
            );
        }
        std::fs::remove_dir_all(&d).unwrap();
    }
}
