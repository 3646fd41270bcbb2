//! Where the relative image paths of a prepared folder start.
//!
//! `images-{split}.npy` keeps the official scripts' convention: each path is the dataset root as
//! `prepare` was given it, joined with the frame's place in the tree (`target/hope-demo/fpha/
//! Video_files/…`), so a relative root gives paths relative to the directory `prepare` ran in.
//! That directory is recorded in the folder's `summary.json` ([`WORKING_DIR_KEY`]), and
//! [`ImageRoots::resolve`] tries, for each relative path: the root the user gives
//! (`--image-root`), else the current directory, then the recorded one. A frame found under
//! none is an error naming the frame, every root tried and the flag that sets one.

use std::path::{Path, PathBuf};

use crate::error::{DataError, Result};
use crate::prepared::SUMMARY_FILE;
pub use crate::prepared::WORKING_DIR_KEY;

/// The directory `prepare` ran in, as the prepared folder `dir`'s summary records it (`None`
/// for a folder without one, e.g. written by the official scripts).
pub fn recorded_working_dir(dir: &Path) -> Option<PathBuf> {
    let text = std::fs::read_to_string(dir.join(SUMMARY_FILE)).ok()?;
    let summary: serde_json::Value = serde_json::from_str(&text).ok()?;
    summary[WORKING_DIR_KEY].as_str().map(PathBuf::from)
}

/// The roots relative image paths are tried against, in order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ImageRoots {
    roots: Vec<PathBuf>,
}

impl ImageRoots {
    /// For the prepared folder `dir`: `image_root` alone when given; else the current
    /// directory (as the official loaders read the paths) and then the directory recorded in
    /// `dir`'s summary.
    pub fn for_folder(dir: &Path, image_root: Option<&Path>) -> Self {
        let roots = match image_root {
            Some(root) => vec![root.to_path_buf()],
            // The current directory as the empty path: a frame found there keeps its path as
            // written (the frame cache keys on it).
            None => std::iter::once(PathBuf::new())
                .chain(recorded_working_dir(dir))
                .collect(),
        };
        Self { roots }
    }

    /// `paths` resolved: absolute ones as they are, relative ones under the first root where
    /// they exist (the first root when `must_exist` is false and none has them). With
    /// `must_exist`, a frame under no root is an error naming it and the roots tried.
    pub fn resolve(&self, paths: &[String], must_exist: bool) -> Result<Vec<PathBuf>> {
        let mut resolved = Vec::with_capacity(paths.len());
        // The root that held the previous frame: frames of a folder share one.
        let mut last = 0;
        for p in paths.iter().map(PathBuf::from) {
            if p.is_absolute() {
                if must_exist && !p.is_file() {
                    return Err(self.missing(&p));
                }
                resolved.push(p);
                continue;
            }
            let order = std::iter::once(last).chain((0..self.roots.len()).filter(|&i| i != last));
            let found = order
                .filter(|&i| i < self.roots.len())
                .find(|&i| self.roots[i].join(&p).is_file());
            match found {
                Some(i) => {
                    last = i;
                    resolved.push(self.roots[i].join(&p));
                }
                None if must_exist => return Err(self.missing(&p)),
                None => resolved.push(self.roots.first().map_or(p.clone(), |r| r.join(&p))),
            }
        }
        Ok(resolved)
    }

    fn missing(&self, image: &Path) -> DataError {
        let tried: Vec<String> = self
            .roots
            .iter()
            .map(|r| {
                let r = if r.as_os_str().is_empty() {
                    std::env::current_dir().unwrap_or_default()
                } else {
                    std::path::absolute(r).unwrap_or_else(|_| r.clone())
                };
                r.display().to_string()
            })
            .collect();
        DataError::invalid(
            image,
            format!(
                "no such image (relative paths were tried under {}; --image-root sets where they start)",
                tried.join(", ")
            ),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A folder prepared in one directory and read from another finds its frames through the
    /// recorded directory; an explicit root is the only one tried; a frame under no root is an
    /// error naming the roots and the flag.
    #[test]
    fn relative_paths_resolve_against_the_recorded_directory() {
        let tmp = tempfile::tempdir().unwrap();
        let prepared_in = tmp.path().join("elsewhere");
        std::fs::create_dir_all(prepared_in.join("tree/Video_files")).unwrap();
        std::fs::write(prepared_in.join("tree/Video_files/f.jpeg"), b"x").unwrap();
        let npy = tmp.path().join("npy");
        std::fs::create_dir_all(&npy).unwrap();
        let summary = serde_json::json!({ WORKING_DIR_KEY: prepared_in.display().to_string() });
        std::fs::write(npy.join(SUMMARY_FILE), summary.to_string()).unwrap();
        assert_eq!(recorded_working_dir(&npy), Some(prepared_in.clone()));

        let paths = vec!["tree/Video_files/f.jpeg".to_string()];
        let roots = ImageRoots::for_folder(&npy, None);
        let got = roots.resolve(&paths, true).unwrap();
        assert_eq!(got, vec![prepared_in.join("tree/Video_files/f.jpeg")]);

        let explicit = ImageRoots::for_folder(&npy, Some(tmp.path()));
        let err = explicit.resolve(&paths, true).unwrap_err().to_string();
        assert!(
            err.contains("--image-root") && err.contains("f.jpeg"),
            "{err}"
        );
        // Without the check the path is the first root's, as before.
        assert_eq!(
            explicit.resolve(&paths, false).unwrap(),
            vec![tmp.path().join("tree/Video_files/f.jpeg")]
        );
        let none = ImageRoots::for_folder(&tmp.path().join("no-summary"), None);
        let err = none.resolve(&paths, true).unwrap_err().to_string();
        assert!(err.contains("relative paths were tried under"), "{err}");
    }
}
