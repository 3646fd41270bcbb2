//! What every dataset's `prepare` returns, in one shape: the kept frames per [`Part`], the
//! frames left out with their reasons, a `summary.json`, and the rule for a run that kept
//! nothing. `fpha::Prepared`, `ho3d::Prepared` and `obman::Prepared` implement [`Export`], so
//! `cargo xtask prepare`, `hope_rs.*.prepare` and a Rust caller write the same files.

use std::path::{Path, PathBuf};

use crate::error::{DataError, Result};
use crate::npy::write_atomic;
use crate::part::Part;

/// The name of the summary each `prepare` writes beside its `.npy` files.
pub const SUMMARY_FILE: &str = "summary.json";

/// The key of [`SUMMARY_FILE`] holding the absolute directory `prepare` ran in, where the
/// relative image paths of `images-*.npy` start ([`crate::image_roots`] reads it).
pub const WORKING_DIR_KEY: &str = "working_dir";

/// How many skip reasons a terminal report shows ([`Export::skip_report`]); all of them are in
/// [`SUMMARY_FILE`].
pub const SKIPS_PRINTED: usize = 5;

/// The fields of a `serde_json::json!({…})` object literal, for
/// [`Export::summary_fields`] (no copy).
pub(crate) fn object_fields(
    value: serde_json::Value,
) -> serde_json::Map<String, serde_json::Value> {
    match value {
        serde_json::Value::Object(fields) => fields,
        other => unreachable!("summary fields are a JSON object, not {other}"),
    }
}

/// A frame left out, with the reason.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Skipped {
    /// The part the frame belongs to.
    pub part: Part,
    /// Its colour image.
    pub image: PathBuf,
    /// Why (naming the file and what was expected).
    pub reason: String,
}

impl Skipped {
    /// Records this frame in `skipped`; with `strict`, the error naming its image (`reason
    /// (--strict)`) that stops the run instead.
    pub(crate) fn record(self, skipped: &mut Vec<Skipped>, strict: bool) -> Result<()> {
        if strict {
            return Err(DataError::invalid(
                &self.image,
                format!("{} (--strict)", self.reason),
            ));
        }
        skipped.push(self);
        Ok(())
    }
}

/// The outputs of a dataset's `prepare`.
pub trait Export {
    /// Frames kept in `part`.
    fn kept(&self, part: Part) -> usize;

    /// Frames left out, in the order they were met.
    fn skipped(&self) -> &[Skipped];

    /// The dataset's fields of `summary.json` beside the common ones (`root`, `frames`,
    /// `skipped_frames`, `skipped`, which [`Export::summary`] adds).
    fn summary_fields(&self) -> serde_json::Map<String, serde_json::Value>;

    /// The dataset root the frames came from.
    fn root(&self) -> &Path;

    /// Writes the `.npy` files into `dir`; returns their paths.
    fn write_npy(&self, dir: &Path) -> Result<Vec<PathBuf>>;

    /// Frames kept in all parts.
    fn frames(&self) -> usize {
        Part::ALL.iter().map(|&p| self.kept(p)).sum()
    }

    /// The whole summary: `root`, `working_dir` (the absolute directory `prepare` ran in, where
    /// relative image paths start), `frames` per part, `skipped_frames`, `skipped` (every frame
    /// left out as `{part, image, reason}`), `refused_parts`, then the dataset's fields.
    fn summary(&self) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        m.insert("root".into(), self.root().display().to_string().into());
        if let Ok(dir) = std::env::current_dir() {
            m.insert(WORKING_DIR_KEY.into(), dir.display().to_string().into());
        }
        m.insert(
            "frames".into(),
            Part::ALL
                .iter()
                .map(|&p| (p.name().to_string(), self.kept(p).into()))
                .collect::<serde_json::Map<_, _>>()
                .into(),
        );
        m.insert("skipped_frames".into(), self.skipped().len().into());
        m.insert(
            "skipped".into(),
            self.skipped()
                .iter()
                .map(|s| {
                    serde_json::json!({
                        "part": s.part.name(),
                        "image": s.image.display().to_string(),
                        "reason": s.reason,
                    })
                })
                .collect(),
        );
        m.insert(
            "refused_parts".into(),
            self.refused_parts().iter().map(|p| p.name()).collect(),
        );
        m.extend(self.summary_fields());
        serde_json::Value::Object(m)
    }

    /// Writes the `.npy` files and [`SUMMARY_FILE`] into `dir` (each through a temporary file
    /// and a rename); returns the paths, the summary last.
    fn write(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        let mut written = self.write_npy(dir)?;
        let path = dir.join(SUMMARY_FILE);
        let text = serde_json::to_string_pretty(&self.summary())
            .map_err(|e| DataError::invalid(&path, e.to_string()))?;
        write_atomic(&path, text.as_bytes())?;
        written.push(path);
        Ok(written)
    }

    /// Parts in which every frame was refused: frames were met and none was kept.
    fn refused_parts(&self) -> Vec<Part> {
        Part::ALL
            .into_iter()
            .filter(|&p| self.kept(p) == 0 && self.skipped().iter().any(|s| s.part == p))
            .collect()
    }

    /// An error ([`DataError::Refused`]) naming the first part whose every frame was refused,
    /// with its count and first reason; `Ok` when every part that had frames kept some.
    fn check_refusals(&self) -> Result<()> {
        match self.refused_parts().first() {
            None => Ok(()),
            Some(&part) => {
                let of_part: Vec<&Skipped> =
                    self.skipped().iter().filter(|s| s.part == part).collect();
                Err(DataError::Refused {
                    part: part.name(),
                    skipped: of_part.len(),
                    image: of_part[0].image.clone(),
                    reason: of_part[0].reason.clone(),
                })
            }
        }
    }

    /// The terminal report of the skipped frames: the count, then the first [`SKIPS_PRINTED`]
    /// reasons, one per line.
    fn skip_report(&self) -> String {
        let skipped = self.skipped();
        let mut s = format!(
            "skipped {} frames (all reasons in {SUMMARY_FILE})\n",
            skipped.len()
        );
        for k in skipped.iter().take(SKIPS_PRINTED) {
            s += &format!("  {} {}: {}\n", k.part.name(), k.image.display(), k.reason);
        }
        if skipped.len() > SKIPS_PRINTED {
            s += &format!("  … and {} more\n", skipped.len() - SKIPS_PRINTED);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Fake {
        kept: [usize; 3],
        skipped: Vec<Skipped>,
    }

    impl Export for Fake {
        fn kept(&self, part: Part) -> usize {
            self.kept[part as usize]
        }
        fn skipped(&self) -> &[Skipped] {
            &self.skipped
        }
        fn summary_fields(&self) -> serde_json::Map<String, serde_json::Value> {
            [("obb".to_string(), "pca".into())].into_iter().collect()
        }
        fn root(&self) -> &Path {
            Path::new("/data/fpha")
        }
        fn write_npy(&self, _: &Path) -> Result<Vec<PathBuf>> {
            Ok(Vec::new())
        }
    }

    fn skip(part: Part, n: usize) -> Skipped {
        Skipped {
            part,
            image: PathBuf::from(format!("/data/fpha/{}/{n}.jpeg", part.name())),
            reason: format!("reason {n}"),
        }
    }

    #[test]
    fn a_part_whose_every_frame_was_refused_is_an_error_naming_it() {
        let mut f = Fake {
            kept: [4, 0, 2],
            skipped: vec![skip(Part::Train, 0), skip(Part::Val, 1), skip(Part::Val, 2)],
        };
        assert_eq!(f.refused_parts(), vec![Part::Val]);
        let e = f.check_refusals().unwrap_err().to_string();
        assert!(
            e.contains("every frame of the val split was refused")
                && e.contains("2 skipped")
                && e.contains("/data/fpha/val/1.jpeg: reason 1"),
            "{e}"
        );
        // A part with no frames at all is not refused; one kept frame is enough.
        f.kept = [4, 1, 0];
        f.skipped.truncate(1);
        assert!(f.check_refusals().is_ok());
    }

    #[test]
    fn the_summary_has_the_common_fields_and_the_datasets() {
        let f = Fake {
            kept: [0, 0, 0],
            skipped: (0..7).map(|n| skip(Part::Test, n)).collect(),
        };
        let s = f.summary();
        assert_eq!(s["root"], "/data/fpha");
        assert_eq!(s["frames"]["test"], 0);
        assert_eq!(s["skipped_frames"], 7);
        assert_eq!(s["skipped"][6]["reason"], "reason 6");
        assert_eq!(s["skipped"][6]["part"], "test");
        assert_eq!(s["refused_parts"], serde_json::json!(["test"]));
        assert_eq!(s["obb"], "pca");
        let report = f.skip_report();
        assert_eq!(report.lines().count(), 1 + SKIPS_PRINTED + 1, "{report}");
        assert!(report.ends_with("… and 2 more\n"), "{report}");
    }

    #[test]
    fn write_puts_the_summary_beside_the_arrays() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("hope-prepared");
        let f = Fake {
            kept: [1, 1, 1],
            skipped: Vec::new(),
        };
        let written = f.write(&dir).unwrap();
        assert_eq!(written, vec![dir.join(SUMMARY_FILE)]);
        let back: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&written[0]).unwrap()).unwrap();
        assert_eq!(back, f.summary());
        let _ = std::fs::remove_dir_all(dir);
    }
}
