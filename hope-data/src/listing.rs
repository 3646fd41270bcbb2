//! Sorted directory listings shared by the dataset indexes (so every index is deterministic,
//! whatever order the file system returns). An unreadable entry is an error naming the folder.

use std::path::{Path, PathBuf};

use crate::error::{DataError, Result};

/// The sub-folders of `path`, sorted by name.
pub fn sorted_dirs(path: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(path).map_err(DataError::io(path))? {
        let p = entry.map_err(DataError::io(path))?.path();
        if p.is_dir() {
            out.push(p);
        }
    }
    out.sort();
    Ok(out)
}

/// The stems of the files in `path` whose extension is one of `extensions`, sorted (each stem
/// once).
pub fn sorted_stems(path: &Path, extensions: &[&str]) -> Result<Vec<String>> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(path).map_err(DataError::io(path))? {
        let p = entry.map_err(DataError::io(path))?.path();
        let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
        if extensions.contains(&ext) && p.is_file() {
            if let Some(stem) = p.file_stem() {
                out.push(stem.to_string_lossy().into_owned());
            }
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn listings_are_sorted_and_filtered() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("hope-listing");
        for d in ["b", "a", "c.pkl"] {
            std::fs::create_dir_all(dir.join(d)).unwrap();
        }
        for f in ["2.pkl", "10.pkl", "1.png", "1.jpg", "x.txt"] {
            std::fs::write(dir.join(f), b"").unwrap();
        }
        let dirs: Vec<_> = sorted_dirs(&dir).unwrap();
        assert_eq!(dirs, vec![dir.join("a"), dir.join("b"), dir.join("c.pkl")]);
        assert_eq!(sorted_stems(&dir, &["pkl"]).unwrap(), vec!["10", "2"]);
        assert_eq!(sorted_stems(&dir, &["png", "jpg"]).unwrap(), vec!["1"]);
        let e = sorted_dirs(&dir.join("absent")).unwrap_err().to_string();
        assert!(e.contains("absent"), "{e}");
        let _ = std::fs::remove_dir_all(dir);
    }
}
