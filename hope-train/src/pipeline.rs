//! The image input pipeline: frames decoded and resized in parallel ahead of the step that needs
//! them (prefetch), and resized frames cached on disk so that later epochs decode no JPEG.
//!
//! The network input is exactly the official transform `Resize((S, S))` + `ToTensor()` of
//! [`hope_data::frame`]: the cache stores the resized RGB bytes, from which the input is derived
//! without loss, so a cached and an uncached epoch feed the same numbers.

use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver};
use std::sync::Arc;
use std::thread::JoinHandle;

use hope_data::frame::{chw_from_rgb, resized_rgb_with, JpegDecode};
use rayon::prelude::*;

use crate::packed::PackedFrames;
use crate::stamp::FileStamp;
use crate::{Result, TrainError};

/// First bytes of a cache entry.
const CACHE_MAGIC: &[u8; 8] = b"HOPEFRM1";

/// Batches decoded ahead of the one being trained on.
pub const PREFETCH_DEPTH: usize = 2;

/// Resized frames on disk, keyed by the image's path, the size, how JPEGs are decoded and the
/// file's modification time (an edited image is decoded again).
#[derive(Debug, Clone)]
pub struct FrameCache {
    dir: PathBuf,
}

impl FrameCache {
    /// A cache in `dir` (created).
    pub fn new(dir: impl Into<PathBuf>) -> Result<Self> {
        let dir = dir.into();
        std::fs::create_dir_all(&dir).map_err(TrainError::io(&dir))?;
        Ok(Self { dir })
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn entry(&self, image: &Path, size: u32, decode: JpegDecode) -> Result<PathBuf> {
        let stamp = FileStamp::of(image)?;
        let mut h = DefaultHasher::new();
        (stamp.absolute, size, stamp.mtime_ns, stamp.len).hash(&mut h);
        // Exact entries keep the keys they always had; draft ones get their own.
        if decode == JpegDecode::Draft {
            "draft".hash(&mut h);
        }
        Ok(self.dir.join(format!("{:016x}-{size}.rgb", h.finish())))
    }

    /// The resized RGB bytes of `image`, from the cache or decoded as `decode` says (and then
    /// stored).
    pub fn rgb(&self, image: &Path, size: u32, decode: JpegDecode) -> Result<Vec<u8>> {
        let entry = self.entry(image, size, decode)?;
        let expected = 3 * (size as usize) * (size as usize);
        if let Ok(bytes) = std::fs::read(&entry) {
            if bytes.len() == CACHE_MAGIC.len() + expected && bytes.starts_with(CACHE_MAGIC) {
                return Ok(bytes[CACHE_MAGIC.len()..].to_vec());
            }
            // A damaged entry (an interrupted write cannot leave one: entries are renamed into
            // place) is decoded again and replaced.
        }
        let rgb = resized_rgb_with(image, size, decode)?;
        let mut bytes = Vec::with_capacity(CACHE_MAGIC.len() + rgb.len());
        bytes.extend_from_slice(CACHE_MAGIC);
        bytes.extend_from_slice(&rgb);
        hope_geom::io::write_atomic(&entry, &bytes)?;
        Ok(rgb)
    }
}

/// The images of a split as network input.
#[derive(Debug, Clone)]
pub struct ImageSource {
    paths: Vec<PathBuf>,
    size: u32,
    cache: Option<FrameCache>,
    decode: JpegDecode,
    packed: Option<Arc<PackedFrames>>,
}

impl ImageSource {
    /// Frames `paths` at `size × size`, cached in `cache` if given, JPEGs decoded in full
    /// (the official preprocessing; [`Self::with_decode`] changes it).
    pub fn new(paths: Vec<PathBuf>, size: u32, cache: Option<FrameCache>) -> Self {
        Self {
            paths,
            size,
            cache,
            decode: JpegDecode::Exact,
            packed: None,
        }
    }

    /// The same frames read from `packed` (built from these paths at this size: see
    /// [`PackedFrames::open_or_build`]).
    ///
    /// # Errors
    /// `packed` holding another number of frames.
    pub fn with_packed(mut self, packed: Arc<PackedFrames>) -> Result<Self> {
        if packed.len() != self.paths.len() {
            return Err(TrainError::Config(format!(
                "{}: {} packed frames for {} images",
                packed.path().display(),
                packed.len(),
                self.paths.len()
            )));
        }
        self.packed = Some(packed);
        Ok(self)
    }

    /// The frames' paths.
    pub fn paths(&self) -> &[PathBuf] {
        &self.paths
    }

    /// How JPEGs are decoded.
    pub fn decode(&self) -> JpegDecode {
        self.decode
    }

    /// The same frames with JPEGs decoded as `decode` says.
    pub fn with_decode(mut self, decode: JpegDecode) -> Self {
        self.decode = decode;
        self
    }

    /// Frames.
    pub fn len(&self) -> usize {
        self.paths.len()
    }

    /// No frame.
    pub fn is_empty(&self) -> bool {
        self.paths.is_empty()
    }

    /// Image side.
    pub fn size(&self) -> u32 {
        self.size
    }

    /// One frame's resized RGB bytes.
    pub fn rgb(&self, row: usize) -> Result<Vec<u8>> {
        if let Some(p) = &self.packed {
            return p.rgb(row);
        }
        let path = &self.paths[row];
        match &self.cache {
            Some(c) => c.rgb(path, self.size, self.decode),
            None => Ok(resized_rgb_with(path, self.size, self.decode)?),
        }
    }

    /// Frames `rows` as `[B, 3, S, S]` row-major values in `[0, 1]`, decoded in parallel.
    pub fn batch(&self, rows: &[usize]) -> Result<Vec<f32>> {
        let frames = rows
            .par_iter()
            .map(|&r| self.rgb(r).map(|rgb| chw_from_rgb(&rgb, self.size)))
            .collect::<Result<Vec<_>>>()?;
        Ok(frames.concat())
    }
}

/// Decodes a list of batches on a background thread, [`PREFETCH_DEPTH`] ahead of the consumer.
/// Dropping it stops the thread after the batch it is decoding.
pub struct Prefetcher {
    rx: Option<Receiver<Result<Vec<f32>>>>,
    handle: Option<JoinHandle<()>>,
}

impl Prefetcher {
    /// Starts decoding `batches` (rows of `source`) in order.
    pub fn spawn(source: Arc<ImageSource>, batches: Vec<Vec<usize>>) -> Self {
        let (tx, rx) = sync_channel(PREFETCH_DEPTH);
        let handle = std::thread::spawn(move || {
            for rows in batches {
                if tx.send(source.batch(&rows)).is_err() {
                    return;
                }
            }
        });
        Self {
            rx: Some(rx),
            handle: Some(handle),
        }
    }

    /// The next batch's pixels, in the order given to [`spawn`](Self::spawn).
    pub fn next_batch(&mut self) -> Option<Result<Vec<f32>>> {
        self.rx.as_ref()?.recv().ok()
    }
}

impl Drop for Prefetcher {
    fn drop(&mut self) {
        // Closing the channel makes the producer's next send fail.
        self.rx.take();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(dir: &Path, n: usize) -> Vec<PathBuf> {
        std::fs::create_dir_all(dir).unwrap();
        (0..n)
            .map(|i| {
                let p = dir.join(format!("f{i}.png"));
                let img = image_rgb(40 + i as u32, 30, i as u8);
                std::fs::write(&p, img).unwrap();
                p
            })
            .collect()
    }

    /// A PNG of `w × h` pixels (written with the `image` crate through hope-data's dependency).
    fn image_rgb(w: u32, h: u32, seed: u8) -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        let pixels: Vec<u8> = (0..w * h * 3)
            .map(|i| (i as u8).wrapping_mul(7).wrapping_add(seed))
            .collect();
        image::write_buffer_with_format(
            &mut out,
            &pixels,
            w,
            h,
            image::ExtendedColorType::Rgb8,
            image::ImageFormat::Png,
        )
        .unwrap();
        out.into_inner()
    }

    #[test]
    fn cached_prefetched_frames_equal_direct_decoding() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("hope-pipeline");
        let paths = frames(&dir.join("img"), 5);
        let direct: Vec<f32> = paths
            .iter()
            .flat_map(|p| hope_data::frame::network_input(p, 16).unwrap())
            .collect();
        let cache = FrameCache::new(dir.join("cache")).unwrap();
        let source = Arc::new(ImageSource::new(paths.clone(), 16, Some(cache.clone())));
        for pass in 0..2 {
            let mut pre = Prefetcher::spawn(source.clone(), vec![vec![0, 1, 2], vec![3, 4]]);
            let mut got = pre.next_batch().unwrap().unwrap();
            got.extend(pre.next_batch().unwrap().unwrap());
            assert!(pre.next_batch().is_none());
            assert_eq!(got, direct, "pass {pass}");
            assert_eq!(std::fs::read_dir(cache.dir()).unwrap().count(), 5);
        }
        // A changed image is decoded again.
        std::thread::sleep(std::time::Duration::from_millis(20));
        std::fs::write(&paths[0], image_rgb(20, 20, 99)).unwrap();
        let fresh = hope_data::frame::network_input(&paths[0], 16).unwrap();
        assert_eq!(source.batch(&[0]).unwrap(), fresh);
        // A missing image is an error naming it.
        std::fs::remove_file(&paths[4]).unwrap();
        let err = source.batch(&[4]).unwrap_err().to_string();
        assert!(err.contains("f4.png"), "{err}");
        // Dropping a prefetcher mid-way stops it.
        let pre = Prefetcher::spawn(source, vec![vec![1]; 20]);
        drop(pre);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
