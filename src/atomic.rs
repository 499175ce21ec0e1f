//! Atomic file writes: write a temporary file beside the target, fsync, rename.
//!
//! A reader (or a crash) sees either the old file or the whole new one, never half of it.
//! [`Batch`] does the same for several files at once: every file is written to its temporary
//! first, and only when all of them are written are they renamed into place, so a tool with
//! several outputs (`plan-spray -o plan.json --json-summary s.json`) writes all or none; a rename
//! that fails half-way undoes the renames before it.
//!
//! Temporary files are registered while they exist; [`remove_temporaries`] deletes them, which
//! [`crate::cli`]'s SIGINT/SIGTERM handler does before the process exits, so an interrupted write
//! leaves nothing behind (a normal error path deletes them on drop).

use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Temporary files being written, removed by [`remove_temporaries`] on an interrupt.
static TEMPORARIES: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
/// Held while a [`Batch`] renames its files into place; [`remove_temporaries`] waits for it, so
/// a signal in the middle of a commit lets it finish (all the files, not some).
static COMMIT: Mutex<()> = Mutex::new(());

fn register(p: &Path) {
    if let Ok(mut t) = TEMPORARIES.lock() {
        t.push(p.to_path_buf());
    }
}

fn unregister(p: &Path) {
    if let Ok(mut t) = TEMPORARIES.lock() {
        t.retain(|q| q != p);
    }
}

/// Deletes every temporary file still being written (for a signal handler, before exiting),
/// after any commit under way has renamed all its files.
pub fn remove_temporaries() {
    let _commit = COMMIT.lock();
    let paths = match TEMPORARIES.lock() {
        Ok(mut t) => std::mem::take(&mut *t),
        Err(_) => return,
    };
    for p in paths {
        let _ = std::fs::remove_file(p);
    }
}

/// One file written to its temporary, not yet in place.
struct Pending {
    target: PathBuf,
    tmp: Option<tempfile::NamedTempFile>,
    tmp_path: PathBuf,
}

impl Drop for Pending {
    fn drop(&mut self) {
        // The temporary is deleted by NamedTempFile's own drop; forget it here.
        unregister(&self.tmp_path);
    }
}

/// Several files written all or none (see the module docs).
#[derive(Default)]
pub struct Batch {
    pending: Vec<Pending>,
}

impl Batch {
    /// An empty batch.
    pub fn new() -> Self {
        Batch::default()
    }

    /// Writes `bytes` to a temporary beside `path` (synced to disk); the file appears at `path`
    /// only on [`Batch::commit`]. An error leaves no temporary behind.
    pub fn add(&mut self, path: &Path, bytes: &[u8]) -> Result<()> {
        let dir = parent(path);
        if path.is_dir() {
            return Err(Error::io(
                path,
                std::io::Error::new(std::io::ErrorKind::IsADirectory, "is a directory"),
            ));
        }
        let tmp = tempfile::Builder::new()
            .prefix(".muralist-")
            .tempfile_in(dir)
            .map_err(|e| Error::io(path, e))?;
        let pending = Pending {
            target: path.to_path_buf(),
            tmp_path: tmp.path().to_path_buf(),
            tmp: Some(tmp),
        };
        register(&pending.tmp_path);
        let file = pending.tmp.as_ref().expect("just created").as_file();
        (&*file).write_all(bytes).map_err(|e| Error::io(path, e))?;
        // Temporary files are private (0600); the result is an ordinary file: keep the mode of the
        // file it replaces, else readable by all (0644) like a file made by `>`.
        let perms = match std::fs::metadata(path) {
            Ok(m) => m.permissions(),
            Err(_) => default_permissions(file).map_err(|e| Error::io(path, e))?,
        };
        file.set_permissions(perms).map_err(|e| Error::io(path, e))?;
        file.sync_all().map_err(|e| Error::io(path, e))?;
        self.pending.push(pending);
        Ok(())
    }

    /// Renames every file into place (an interrupt waits until all are). When one rename fails,
    /// those already made are undone: the files they replaced come back (kept meanwhile as hard
    /// links beside them), the new ones they created go, so a failure still writes none.
    pub fn commit(mut self) -> Result<()> {
        let _commit = COMMIT.lock();
        let mut done: Vec<(PathBuf, Option<PathBuf>)> = Vec::new();
        let mut failed = None;
        let n = self.pending.len();
        for (k, mut p) in self.pending.drain(..).enumerate() {
            let tmp = p.tmp.take().expect("a pending file has its temporary");
            // Only a rename that a later failure may have to undo needs the old file kept: not
            // the last one (so a single file, fly's state after every valve event, costs nothing).
            let keep = if k + 1 < n { keep_old(&p.target) } else { Ok(None) };
            let old = match keep {
                Ok(old) => old,
                Err(e) => {
                    failed = Some(Error::io(&p.target, e));
                    break;
                }
            };
            if let Err(e) = tmp.persist(&p.target) {
                if let Some(o) = &old {
                    let _ = std::fs::remove_file(o);
                    unregister(o);
                }
                failed = Some(Error::io(&p.target, e.error));
                break;
            }
            done.push((p.target.clone(), old));
        }
        if let Some(e) = failed {
            for (target, old) in done.into_iter().rev() {
                let _ = match &old {
                    Some(o) => std::fs::rename(o, &target),
                    None => std::fs::remove_file(&target),
                };
                if let Some(o) = old {
                    unregister(&o);
                }
            }
            return Err(e);
        }
        for (target, old) in done {
            if let Some(o) = old {
                let _ = std::fs::remove_file(&o);
                unregister(&o);
            }
            if let Ok(d) = std::fs::File::open(parent(&target)) {
                // Makes the rename itself durable; not all platforms allow syncing a directory.
                let _ = d.sync_all();
            }
        }
        Ok(())
    }
}

fn parent(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// A hard link to the file at `target` (if one is there) under a fresh name beside it, so that
/// a failed batch can put it back; `None` when there is no file to keep.
fn keep_old(target: &Path) -> std::io::Result<Option<PathBuf>> {
    if !target.is_file() {
        return Ok(None);
    }
    // A fresh unused name: made by tempfile, then freed for the link.
    let name = tempfile::Builder::new()
        .prefix(".muralist-old-")
        .tempfile_in(parent(target))?
        .into_temp_path();
    let path = name.to_path_buf();
    name.close()?;
    match std::fs::hard_link(target, &path) {
        Ok(()) => {}
        // A file system without hard links: a copy does as well.
        Err(_) => {
            std::fs::copy(target, &path)?;
        }
    }
    register(&path);
    Ok(Some(path))
}

/// Replaces `path` with `bytes` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut b = Batch::new();
    b.add(path, bytes)?;
    b.commit()
}

#[cfg(unix)]
fn default_permissions(_: &std::fs::File) -> std::io::Result<std::fs::Permissions> {
    use std::os::unix::fs::PermissionsExt;
    Ok(std::fs::Permissions::from_mode(0o644))
}

#[cfg(not(unix))]
fn default_permissions(f: &std::fs::File) -> std::io::Result<std::fs::Permissions> {
    Ok(f.metadata()?.permissions())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_the_whole_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("state.json");
        std::fs::write(&p, "old old old").unwrap();
        write_atomic(&p, b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[cfg(unix)]
    #[test]
    fn new_files_are_readable_and_replaced_files_keep_their_mode() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("plan.json");
        write_atomic(&p, b"1").unwrap();
        assert_eq!(std::fs::metadata(&p).unwrap().permissions().mode() & 0o777, 0o644);
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o640)).unwrap();
        write_atomic(&p, b"2").unwrap();
        assert_eq!(std::fs::metadata(&p).unwrap().permissions().mode() & 0o777, 0o640);
    }

    #[test]
    fn a_batch_whose_second_rename_fails_undoes_the_first() {
        let dir = tempfile::tempdir().unwrap();
        let plan = dir.path().join("plan.json");
        std::fs::write(&plan, "old plan").unwrap();
        let fresh = dir.path().join("fresh.json");
        let sub = dir.path().join("sub");
        std::fs::create_dir(&sub).unwrap();
        let summary = sub.join("summary.json");
        let mut b = Batch::new();
        b.add(&plan, b"new plan").unwrap();
        b.add(&fresh, b"new file").unwrap();
        b.add(&summary, b"summary").unwrap();
        // The third target's directory goes (its temporary with it): its rename fails.
        std::fs::remove_dir_all(&sub).unwrap();
        let e = b.commit().unwrap_err();
        assert!(e.to_string().contains("summary.json"), "{e}");
        // None written: the replaced file is back, the new one is gone, nothing else left.
        assert_eq!(std::fs::read_to_string(&plan).unwrap(), "old plan");
        assert!(!fresh.exists());
        let left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left, vec![std::ffi::OsString::from("plan.json")], "{left:?}");
    }

    #[test]
    fn a_batch_replacing_files_leaves_no_kept_copy() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.json");
        let b = dir.path().join("b.json");
        std::fs::write(&a, "old a").unwrap();
        std::fs::write(&b, "old b").unwrap();
        let mut batch = Batch::new();
        batch.add(&a, b"new a").unwrap();
        batch.add(&b, b"new b").unwrap();
        batch.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "new a");
        assert_eq!(std::fs::read_to_string(&b).unwrap(), "new b");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }

    #[test]
    fn a_missing_directory_is_an_io_error() {
        let e = write_atomic(Path::new("/nonexistent-dir/x.json"), b"x").unwrap_err();
        assert_eq!(e.exit_code(), 1);
        assert!(e.to_string().starts_with("/nonexistent-dir/x.json: "));
    }

    #[test]
    fn a_batch_writes_all_or_none() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.json");
        std::fs::write(&a, "old").unwrap();
        let mut b = Batch::new();
        b.add(&a, b"new").unwrap();
        // The second target is a directory: the batch fails, and the first file is untouched.
        let e = b.add(dir.path(), b"x").unwrap_err();
        assert!(e.to_string().contains("is a directory"), "{e}");
        drop(b);
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "old");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "no temporary left"
        );
        let mut b = Batch::new();
        b.add(&a, b"new").unwrap();
        b.add(&dir.path().join("b.json"), b"bee").unwrap();
        assert_eq!(
            std::fs::read_to_string(&a).unwrap(),
            "old",
            "nothing moves before commit"
        );
        b.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "new");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }

    #[test]
    fn temporaries_are_registered_while_they_exist() {
        let dir = tempfile::tempdir().unwrap();
        let mine = || {
            TEMPORARIES
                .lock()
                .unwrap()
                .iter()
                .filter(|p| p.starts_with(dir.path()))
                .count()
        };
        let mut b = Batch::new();
        b.add(&dir.path().join("a.json"), b"x").unwrap();
        assert_eq!(mine(), 1, "an interrupt would remove it");
        drop(b);
        assert_eq!(mine(), 0);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
