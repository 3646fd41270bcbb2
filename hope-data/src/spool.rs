//! A points array (N×nodes×dim float64; HOPE's nodes are 29) written as it is produced:
//! `prepare` of a large tree (DexYCB's 580k frames) appends each frame's nodes to a temporary
//! file beside the output and never holds the whole array. [`PointsSpool::finish`] writes the
//! final `.npy` header (the bytes [`crate::npy::points_bytes`] would write); [`Spooled::persist`]
//! renames the finished file into place. [`SplitSpool`] is one split's set: the images (kept in
//! memory) and their `points2d-` and `points3d-` arrays.

use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use hope_geom::skeleton::NUM_NODES;
use hope_pickle::npy::npy_header;

use crate::error::{DataError, Result};
use crate::npy::{strings_npy, write_atomic};
use crate::part::Part;

/// The header of an N×`nodes`×`dim` float64 array (`(0,)` when empty, as numpy saves
/// `np.array([])`).
fn header(rows: usize, nodes: usize, dim: usize) -> Vec<u8> {
    match rows {
        0 => npy_header("<f8", &[0]),
        n => npy_header("<f8", &[n, nodes, dim]),
    }
}

/// A temporary file removed when dropped unless kept: a run that fails half-way leaves no
/// `.partial` file behind.
#[derive(Debug)]
struct PartialFile(Option<PathBuf>);

impl PartialFile {
    fn path(&self) -> &Path {
        self.0.as_deref().expect("a partial file is kept only once")
    }

    fn keep(mut self) -> PathBuf {
        self.0.take().expect("a partial file is kept only once")
    }
}

impl Drop for PartialFile {
    fn drop(&mut self) {
        if let Some(p) = self.0.take() {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// An N×`nodes`×`dim` float64 `.npy` file being written (removed if dropped unfinished).
#[derive(Debug)]
pub struct PointsSpool {
    name: String,
    tmp: PartialFile,
    file: BufWriter<File>,
    nodes: usize,
    dim: usize,
    rows: usize,
    reserved: usize,
}

impl PointsSpool {
    /// Starts the file `name` of N×29×`dim` points in `dir` (written as `.<name>.partial` until
    /// [`Spooled::persist`]); `expected_rows` is the count the placeholder header names.
    pub fn create(dir: &Path, name: &str, dim: usize, expected_rows: usize) -> Result<Self> {
        Self::with_nodes(dir, name, NUM_NODES, dim, expected_rows)
    }

    /// [`PointsSpool::create`] with `nodes` per frame (H2O's two hands: 50).
    pub fn with_nodes(
        dir: &Path,
        name: &str,
        nodes: usize,
        dim: usize,
        expected_rows: usize,
    ) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(DataError::io(dir))?;
        let path = dir.join(format!(".{name}.partial"));
        let file = File::create(&path).map_err(DataError::io(&path))?;
        let tmp = PartialFile(Some(path));
        let mut file = BufWriter::with_capacity(1 << 20, file);
        let reserved = header(expected_rows, nodes, dim);
        file.write_all(&reserved)
            .map_err(DataError::io(tmp.path()))?;
        Ok(Self {
            name: name.to_string(),
            tmp,
            file,
            nodes,
            dim,
            rows: 0,
            reserved: reserved.len(),
        })
    }

    /// Appends one frame's nodes (`dim` values each).
    pub fn push(&mut self, nodes: &[f64]) -> Result<()> {
        assert_eq!(nodes.len(), self.nodes * self.dim, "one frame's nodes");
        for v in nodes {
            self.file
                .write_all(&v.to_le_bytes())
                .map_err(DataError::io(self.tmp.path()))?;
        }
        self.rows += 1;
        Ok(())
    }

    /// Frames appended.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Writes the header for the rows appended.
    pub fn finish(self) -> Result<Spooled> {
        let Self {
            name,
            tmp,
            file,
            nodes,
            dim,
            rows,
            reserved,
        } = self;
        let io = DataError::io(tmp.path());
        let mut file = file.into_inner().map_err(|e| DataError::Io {
            path: tmp.path().to_path_buf(),
            source: e.into_error(),
        })?;
        let final_header = header(rows, nodes, dim);
        // Every N×nodes×dim header (N up to `usize::MAX`, and `(0,)`) pads to the same 128
        // bytes.
        if final_header.len() != reserved {
            return Err(DataError::invalid(
                tmp.path(),
                format!(
                    "header of {} bytes for {reserved} reserved",
                    final_header.len()
                ),
            ));
        }
        file.seek(SeekFrom::Start(0))
            .and_then(|_| file.write_all(&final_header))
            .and_then(|()| file.sync_data())
            .map_err(io)?;
        Ok(Spooled {
            name,
            tmp: tmp.keep(),
            rows,
        })
    }
}

/// A finished spooled array, not yet in place.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Spooled {
    name: String,
    tmp: PathBuf,
    rows: usize,
}

impl Spooled {
    /// Frames in the array.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Moves the file to `dir/<name>` (a rename; a copy across file systems); returns the path.
    /// The spooled file is gone afterwards: a second call is an error naming it.
    pub fn persist(&self, dir: &Path) -> Result<PathBuf> {
        std::fs::create_dir_all(dir).map_err(DataError::io(dir))?;
        let path = dir.join(&self.name);
        if std::fs::rename(&self.tmp, &path).is_err() {
            std::fs::copy(&self.tmp, &path).map_err(DataError::io(&self.tmp))?;
            std::fs::remove_file(&self.tmp).map_err(DataError::io(&self.tmp))?;
        }
        Ok(path)
    }
}

/// One split's `images{infix}-`, `points2d{infix}-` and `points3d{infix}-{part}.npy` being
/// written: the image paths in memory, the points spooled.
#[derive(Debug)]
pub struct SplitSpool {
    infix: String,
    part: Part,
    images: Vec<String>,
    points2d: PointsSpool,
    points3d: PointsSpool,
}

impl SplitSpool {
    /// Starts the split's files in `dir`, `nodes` per frame, `expected_rows` frames expected;
    /// `infix` goes between the stem and the part (`""`, or H2O's `"-both"`).
    pub fn create(
        dir: &Path,
        infix: &str,
        part: Part,
        nodes: usize,
        expected_rows: usize,
    ) -> Result<Self> {
        let name = |stem: &str| format!("{stem}{infix}-{}.npy", part.name());
        Ok(Self {
            infix: infix.to_string(),
            part,
            images: Vec::new(),
            points2d: PointsSpool::with_nodes(dir, &name("points2d"), nodes, 2, expected_rows)?,
            points3d: PointsSpool::with_nodes(dir, &name("points3d"), nodes, 3, expected_rows)?,
        })
    }

    /// Appends one frame: its image and its nodes (m or mm, and px).
    pub fn push(
        &mut self,
        image: &Path,
        points3d: &[[f64; 3]],
        points2d: &[[f64; 2]],
    ) -> Result<()> {
        self.points3d.push(points3d.as_flattened())?;
        self.points2d.push(points2d.as_flattened())?;
        self.images.push(image.to_string_lossy().into_owned());
        Ok(())
    }

    /// Writes the points' headers.
    pub fn finish(self) -> Result<SpooledSplit> {
        Ok(SpooledSplit {
            infix: self.infix,
            part: self.part,
            images: self.images,
            points: [self.points2d.finish()?, self.points3d.finish()?],
        })
    }
}

/// A finished [`SplitSpool`], not yet in place.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SpooledSplit {
    infix: String,
    part: Part,
    /// The frames' images, in order.
    pub images: Vec<String>,
    points: [Spooled; 2],
}

impl SpooledSplit {
    /// Writes `images{infix}-{part}.npy` into `dir` and moves the points beside it (once: the
    /// spooled files move); returns the paths.
    pub fn persist(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        let path = dir.join(format!("images{}-{}.npy", self.infix, self.part.name()));
        write_atomic(&path, &strings_npy(&self.images))?;
        let mut written = vec![path];
        for s in &self.points {
            written.push(s.persist(dir)?);
        }
        Ok(written)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::npy::points_bytes;

    #[test]
    fn a_spooled_array_is_the_in_memory_one_byte_for_byte() {
        let tmp = tempfile::tempdir().unwrap();
        for (rows, expected) in [(0, 5), (3, 3), (7, 0), (2, usize::MAX)] {
            let name = format!("points3d-{rows}.npy");
            let mut spool = PointsSpool::create(tmp.path(), &name, 3, expected).unwrap();
            let values: Vec<f64> = (0..rows * NUM_NODES * 3).map(|i| i as f64 * 0.5).collect();
            for frame in values.chunks(NUM_NODES * 3) {
                spool.push(frame).unwrap();
            }
            assert_eq!(spool.rows(), rows);
            let done = spool.finish().unwrap();
            let path = done.persist(tmp.path()).unwrap();
            assert_eq!(path, tmp.path().join(&name));
            assert!(done.persist(tmp.path()).is_err());
            let bytes = std::fs::read(&path).unwrap();
            assert!(
                bytes == points_bytes(rows, 3, &values, false),
                "{rows} rows"
            );
        }
        // Nothing but the arrays is left behind; a spool dropped unfinished removes its file.
        let spool = PointsSpool::create(tmp.path(), "points2d-x.npy", 2, 9).unwrap();
        drop(spool);
        assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 4);
    }
}
