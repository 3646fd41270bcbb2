//! Writing files so that nothing is lost: the workspace's one `write_atomic`.
//!
//! Every output of hope-rs (prepared `.npy` files, reports, plots, checkpoints) is written to a
//! temporary file beside its destination and renamed into place, so a reader sees the old file
//! or the new one, never half of one, and an interrupted run leaves no truncated output behind.
//! It lives in hope-geom, the crate every other hope crate with outputs already depends on
//! (hope-data, hope-eval, hope-train).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// A file that could not be written, with the path that failed (the destination, its folder or
/// the temporary file).
#[derive(Debug, thiserror::Error)]
#[error("{}: {source}", path.display())]
pub struct WriteError {
    /// The path the failing operation was on.
    pub path: PathBuf,
    /// What the operating system said.
    #[source]
    pub source: std::io::Error,
}

/// Writes `bytes` to `path` atomically: into a temporary file in the same folder (created if
/// missing), then renamed over `path`.
///
/// The temporary name is unique to the call (`.{name}.tmp-{process id}-{call counter}`), so
/// threads or processes writing the same path at once never write into one temporary file:
/// each renames a whole file into place and the last rename wins. A failed write removes its
/// temporary file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    static CALLS: AtomicU64 = AtomicU64::new(0);
    let fail = |p: &Path| {
        let p = p.to_path_buf();
        move |source| WriteError { path: p, source }
    };
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(fail(parent))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let call = CALLS.fetch_add(1, Ordering::Relaxed);
    let tmp = parent.join(format!(".{name}.tmp-{}-{call}", std::process::id()));
    let written = std::fs::write(&tmp, bytes)
        .map_err(fail(&tmp))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(fail(path)));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_and_replaces_and_makes_the_folder() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a/b/out.bin");
        write_atomic(&path, b"one").unwrap();
        write_atomic(&path, b"two!").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"two!");
        let left: Vec<_> = std::fs::read_dir(path.parent().unwrap()).unwrap().collect();
        assert_eq!(left.len(), 1, "no temporary file is left");
    }

    /// Two threads writing one path at once, many times: the file always holds one writer's
    /// whole output, and no temporary file is left behind.
    #[test]
    fn two_writers_racing_on_one_path_never_mix() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("shared.txt");
        let contents = [vec![b'a'; 1 << 16], vec![b'b'; 1 << 15]];
        let (path, contents) = (&path, &contents);
        std::thread::scope(|s| {
            for bytes in contents {
                s.spawn(move || {
                    for _ in 0..200 {
                        write_atomic(path, bytes).unwrap();
                        let read = std::fs::read(path).unwrap();
                        assert!(read == contents[0] || read == contents[1], "a mixed file");
                    }
                });
            }
        });
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["shared.txt"]);
    }

    #[test]
    fn a_failure_names_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("plain");
        std::fs::write(&file, b"x").unwrap();
        // A folder cannot be made under a file.
        let err = write_atomic(&file.join("out.txt"), b"y").unwrap_err();
        assert!(err.to_string().contains("plain"), "{err}");
    }
}
