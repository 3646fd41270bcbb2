//! The pipeline rows' frames: generated textured 1920×1080 JPEGs, or the first of a folder's
//! own JPEGs, in the folder that both sides of [`super::side_by_side`] read.

use std::path::{Path, PathBuf};

use crate::{Result, TrainError};

/// Frames of the input-pipeline rows.
pub const PIPELINE_FRAMES: usize = 16;

/// FPHA's colour frames, the pipeline rows' input.
const FRAME_SIZE: (u32, u32) = (1920, 1080);
/// JPEG quality of the generated frames.
const JPEG_QUALITY: u8 = 90;

/// `dir` created, and emptied of the `.jpg` files that an earlier run left (the PyTorch script
/// reads every `.jpg` in it); nothing else in it is touched.
fn fresh_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(TrainError::io(dir))?;
    for entry in std::fs::read_dir(dir).map_err(TrainError::io(dir))? {
        let entry = entry.map_err(TrainError::io(dir))?;
        let path = entry.path();
        let file = entry.file_type().map_err(TrainError::io(&path))?.is_file();
        if file && path.extension().is_some_and(|e| e == "jpg") {
            std::fs::remove_file(&path).map_err(TrainError::io(&path))?;
        }
    }
    Ok(())
}

/// `n` textured 1920×1080 JPEGs (quality 90) in `dir` (its earlier `.jpg` files removed), written
/// anew: the pipeline rows' input.
pub fn textured_jpegs(dir: &Path, n: usize) -> Result<Vec<PathBuf>> {
    fresh_dir(dir)?;
    (0..n)
        .map(|i| {
            let path = dir.join(format!("{i:03}.jpg"));
            let img = image::RgbImage::from_fn(FRAME_SIZE.0, FRAME_SIZE.1, |x, y| {
                let v = (x * 7 + y * 13 + i as u32 * 31) ^ (x * y / 97);
                image::Rgb([v as u8, (v >> 3) as u8, (x / 8 + y / 5) as u8])
            });
            let mut bytes = Vec::new();
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, JPEG_QUALITY)
                .encode_image(&img)
                .map_err(|e| TrainError::Io {
                    path: path.clone(),
                    message: format!("encoding the JPEG: {e}"),
                })?;
            std::fs::write(&path, bytes).map_err(TrainError::io(&path))?;
            Ok(path)
        })
        .collect()
}

/// The first `n` `.jpg`/`.jpeg` files under `from` (recursively, in path order; symbolic links
/// to folders are not followed, and `dir` itself is skipped), copied into `dir` (emptied of
/// earlier `.jpg` files first) as `000.jpg`, `001.jpg`, …: pairs of (source, copy). An error
/// when there are none.
pub fn copied_jpegs(from: &Path, dir: &Path, n: usize) -> Result<Vec<(PathBuf, PathBuf)>> {
    fn walk(folder: &Path, skip: &Path, found: &mut Vec<PathBuf>) -> Result<()> {
        let entries = std::fs::read_dir(folder).map_err(TrainError::io(folder))?;
        for entry in entries {
            let entry = entry.map_err(TrainError::io(folder))?;
            let path = entry.path();
            let kind = entry.file_type().map_err(TrainError::io(&path))?;
            if kind.is_dir() {
                if std::fs::canonicalize(&path).ok().as_deref() != Some(skip) {
                    walk(&path, skip, found)?;
                }
            } else if (kind.is_file() || path.is_file())
                && path.extension().is_some_and(|e| {
                    e.eq_ignore_ascii_case("jpg") || e.eq_ignore_ascii_case("jpeg")
                })
            {
                found.push(path);
            }
        }
        Ok(())
    }
    fresh_dir(dir)?;
    let skip = std::fs::canonicalize(dir).map_err(TrainError::io(dir))?;
    let mut found = Vec::new();
    walk(from, &skip, &mut found)?;
    if found.is_empty() {
        return Err(TrainError::Io {
            path: from.to_path_buf(),
            message: "no .jpg or .jpeg files under this folder for the pipeline rows".into(),
        });
    }
    found.sort();
    found
        .into_iter()
        .take(n)
        .enumerate()
        .map(|(i, src)| {
            let to = dir.join(format!("{i:03}.jpg"));
            std::fs::copy(&src, &to).map_err(TrainError::io(&src))?;
            Ok((src, to))
        })
        .collect()
}

/// [`textured_jpegs`] ([`PIPELINE_FRAMES`] of them) in `dir`, and what they are
/// ([`describe_jpegs`]).
pub(super) fn generated_jpegs(dir: &Path) -> Result<(Vec<PathBuf>, String)> {
    let paths = textured_jpegs(dir, PIPELINE_FRAMES)?;
    let label = format!("{PIPELINE_FRAMES} textured q{JPEG_QUALITY} JPEGs");
    let what = describe_jpegs(&paths, &label)?;
    Ok((paths, what))
}

/// [`copied_jpegs`] of the first [`PIPELINE_FRAMES`] under `from` into `dir`, and what they
/// are ([`describe_jpegs`], checked on the sources so that an error names the user's file).
pub(super) fn given_jpegs(from: &Path, dir: &Path) -> Result<(Vec<PathBuf>, String)> {
    let pairs = copied_jpegs(from, dir, PIPELINE_FRAMES)?;
    let label = format!("{} JPEGs from {}", pairs.len(), from.display());
    let sources: Vec<PathBuf> = pairs.iter().map(|(src, _)| src.clone()).collect();
    let what = describe_jpegs(&sources, &label)?;
    Ok((pairs.into_iter().map(|(_, copy)| copy).collect(), what))
}

/// `label` and the frames' size, e.g. `"16 textured q90 JPEGs (1920×1080, 2287 KiB on
/// average)"`: what the pipeline rows decode. Every frame must have the first one's size (the
/// rows compare rates per frame).
fn describe_jpegs(paths: &[PathBuf], label: &str) -> Result<String> {
    let mut size = None;
    let mut bytes = 0u64;
    for path in paths {
        let dims = image::image_dimensions(path).map_err(|e| TrainError::Io {
            path: path.clone(),
            message: format!("reading the JPEG's header: {e}"),
        })?;
        if size.is_some_and(|s| s != dims) {
            let (w, h) = size.unwrap_or(dims);
            return Err(TrainError::Io {
                path: path.clone(),
                message: format!(
                    "{}×{} px, where the pipeline rows' first frame is {w}×{h}",
                    dims.0, dims.1
                ),
            });
        }
        size = Some(dims);
        bytes += std::fs::metadata(path).map_err(TrainError::io(path))?.len();
    }
    let (w, h) = size.unwrap_or((0, 0));
    let kib = bytes as f64 / paths.len().max(1) as f64 / 1024.0;
    Ok(format!("{label} ({w}×{h}, {kib:.0} KiB on average)"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_jpeg(path: &Path, (w, h): (u32, u32)) {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        image::RgbImage::from_fn(w, h, |x, y| image::Rgb([x as u8, y as u8, 7]))
            .save_with_format(path, image::ImageFormat::Jpeg)
            .unwrap();
    }

    #[test]
    fn given_frames_are_found_recursively_and_copied_in_path_order() {
        let tmp = tempfile::tempdir().unwrap();
        let tree = tmp.path().join("Video_files");
        write_jpeg(&tree.join("Subject_2/a/1/color/color_0000.jpeg"), (32, 16));
        write_jpeg(&tree.join("Subject_1/a/1/color/color_0001.JPG"), (32, 16));
        write_jpeg(&tree.join("Subject_1/a/1/color/color_0000.jpeg"), (32, 16));
        std::fs::write(tree.join("Subject_1/a/1/color/notes.txt"), "not a frame").unwrap();
        // A link back up the tree is not followed (it would walk the tree again and again).
        #[cfg(unix)]
        std::os::unix::fs::symlink(&tree, tree.join("Subject_1/loop")).unwrap();
        // The bench's own folder, here inside the tree: a frame left there by an earlier run is
        // removed (the PyTorch script reads every .jpg in it) and not taken as a source; other
        // files in it stay.
        let work = tree.join("Subject_0/bench/frames");
        write_jpeg(&work.join("099.jpg"), (8, 8));
        std::fs::write(work.join("keep.txt"), "mine").unwrap();
        let (paths, what) = given_jpegs(&tree, &work).unwrap();
        assert_eq!(paths.len(), 3);
        let pairs = copied_jpegs(&tree, &work, 2).unwrap();
        let color = tree.join("Subject_1/a/1/color");
        assert_eq!(
            pairs,
            vec![
                (color.join("color_0000.jpeg"), work.join("000.jpg")),
                (color.join("color_0001.JPG"), work.join("001.jpg")),
            ]
        );
        let mut left: Vec<_> = std::fs::read_dir(&work)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        left.sort();
        assert_eq!(left, ["000.jpg", "001.jpg", "keep.txt"]);
        let first = std::fs::read(color.join("color_0000.jpeg")).unwrap();
        assert_eq!(std::fs::read(&pairs[0].1).unwrap(), first);
        let prefix = format!("3 JPEGs from {} (32×16, ", tree.display());
        assert!(
            what.starts_with(&prefix) && what.ends_with(" KiB on average)"),
            "{what}"
        );
    }

    #[test]
    fn a_folder_without_frames_or_with_mixed_sizes_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let empty = tmp.path().join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        let err = given_jpegs(&empty, &tmp.path().join("w"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("empty") && err.contains("no .jpg or .jpeg"),
            "{err}"
        );
        // The error names the user's file, not its copy.
        let mixed = tmp.path().join("mixed");
        write_jpeg(&mixed.join("a.jpg"), (32, 16));
        write_jpeg(&mixed.join("b.jpg"), (16, 16));
        let err = given_jpegs(&mixed, &tmp.path().join("w"))
            .unwrap_err()
            .to_string();
        let b = mixed.join("b.jpg").display().to_string();
        assert!(
            err.contains(&b) && err.contains("16×16") && err.contains("32×16"),
            "{err}"
        );
    }
}
