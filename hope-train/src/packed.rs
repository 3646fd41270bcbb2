//! A split's frames at the training size, packed in one file: written once (decoded in
//! parallel), then read back with one positioned read per frame, so an epoch's input costs a
//! copy out of the page cache and no decoding, no file per frame to open.
//!
//! The file is `DIR/{key}.frames`, where the key hashes every frame's absolute path, size and
//! modification time with the side and the JPEG decoding: a changed frame, size or decoding is
//! a new file. Layout (little-endian): [`PACKED_MAGIC`], then `u32` format version, `u32` side,
//! `u64` frames, `u64` key, `u64` content hash of the pixels ([`content_hash`]), then each
//! frame's `side · side · 3` RGB bytes in row order. Opening checks the file's length, its
//! header and the content hash; a file that fails is rebuilt. It is written to a temporary file
//! and renamed into place, so an interrupted build leaves nothing half-written.
//!
//! The pixels are [`hope_data::frame::resized_rgb_with`]'s, as the per-frame cache's, so an
//! epoch reads the same numbers from either. (Positioned reads rather than a memory map: this
//! crate has no `unsafe`, and the page cache holds the file either way.)

use std::collections::hash_map::DefaultHasher;
use std::fs::File;
use std::hash::{Hash, Hasher};
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use hope_data::frame::{resized_rgb_with, JpegDecode};
use rayon::prelude::*;

use crate::stamp::FileStamp;
use crate::{Result, TrainError};

/// First bytes of a packed file.
pub const PACKED_MAGIC: &[u8; 8] = b"HOPEPAK1";

/// The layout's version (after the magic).
const FORMAT_VERSION: u32 = 1;

/// Header bytes: magic, version, side, frames, key, content hash.
const HEADER_BYTES: usize = 8 + 4 + 4 + 8 + 8 + 8;

/// Frames decoded (in parallel) per write while building.
const BUILD_CHUNK: usize = 256;

/// FNV-1a over the bytes taken eight at a time (little-endian words, then the tail): a
/// corruption check for the packed pixels, not a cryptographic hash.
pub fn content_hash(bytes: &[u8], mut h: u64) -> u64 {
    const PRIME: u64 = 0x0000_0100_0000_01B3;
    let mut words = bytes.chunks_exact(8);
    for w in &mut words {
        let v = u64::from_le_bytes(w.try_into().expect("8 bytes"));
        h = (h ^ v).wrapping_mul(PRIME);
    }
    for &b in words.remainder() {
        h = (h ^ u64::from(b)).wrapping_mul(PRIME);
    }
    h
}

/// `buf.len()` bytes of `file` from `offset` (one positioned read; the file's cursor is not
/// shared, so threads read frames at once).
fn read_at(file: &File, buf: &mut [u8], offset: u64) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        std::os::unix::fs::FileExt::read_exact_at(file, buf, offset)
    }
    #[cfg(windows)]
    {
        let mut done = 0;
        while done < buf.len() {
            let n = std::os::windows::fs::FileExt::seek_read(
                file,
                &mut buf[done..],
                offset + done as u64,
            )?;
            if n == 0 {
                return Err(std::io::ErrorKind::UnexpectedEof.into());
            }
            done += n;
        }
        Ok(())
    }
}

/// `bytes` written to `file` at `offset`.
fn write_at(file: &File, bytes: &[u8], offset: u64) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        std::os::unix::fs::FileExt::write_all_at(file, bytes, offset)
    }
    #[cfg(windows)]
    {
        let mut done = 0;
        while done < bytes.len() {
            done += std::os::windows::fs::FileExt::seek_write(
                file,
                &bytes[done..],
                offset + done as u64,
            )?;
        }
        Ok(())
    }
}

/// The content hash's starting value (FNV-1a's offset basis).
const HASH_START: u64 = 0xCBF2_9CE4_8422_2325;

/// A split's frames packed at one side ([module docs](self)).
#[derive(Debug)]
pub struct PackedFrames {
    file: File,
    path: PathBuf,
    frames: usize,
    side: u32,
}

/// The key of `paths` at `side` decoded as `decode`: what the file name carries.
fn key(paths: &[PathBuf], side: u32, decode: JpegDecode) -> Result<u64> {
    let mut h = DefaultHasher::new();
    (
        FORMAT_VERSION,
        side,
        decode == JpegDecode::Draft,
        paths.len(),
    )
        .hash(&mut h);
    for p in paths {
        FileStamp::of(p)?.hash(&mut h);
    }
    Ok(h.finish())
}

fn header(side: u32, frames: usize, key: u64, hash: u64) -> Vec<u8> {
    let mut h = Vec::with_capacity(HEADER_BYTES);
    h.extend_from_slice(PACKED_MAGIC);
    h.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    h.extend_from_slice(&side.to_le_bytes());
    h.extend_from_slice(&(frames as u64).to_le_bytes());
    h.extend_from_slice(&key.to_le_bytes());
    h.extend_from_slice(&hash.to_le_bytes());
    h
}

impl PackedFrames {
    /// The packed file of `paths` at `side × side` in `dir`: opened when a valid one is there,
    /// else built (frames decoded in parallel as `decode` says; `progress(done, total)` after
    /// each chunk) and then opened.
    ///
    /// # Errors
    /// A frame that cannot be read or decoded (naming it), or the folder/file not writable.
    pub fn open_or_build(
        dir: &Path,
        paths: &[PathBuf],
        side: u32,
        decode: JpegDecode,
        mut progress: impl FnMut(usize, usize),
    ) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(TrainError::io(dir))?;
        let key = key(paths, side, decode)?;
        let path = dir.join(format!("{key:016x}.frames"));
        if let Some(packed) = Self::open(&path, paths.len(), side, key)? {
            return Ok(packed);
        }
        let frame = 3 * side as usize * side as usize;
        let tmp = path.with_extension("frames.tmp");
        let result = (|| -> Result<()> {
            let file = File::create(&tmp).map_err(TrainError::io(&tmp))?;
            let mut out = BufWriter::new(file);
            // The header's hash is written last, once the pixels are known.
            out.write_all(&header(side, paths.len(), key, 0))
                .map_err(TrainError::io(&tmp))?;
            let mut hash = HASH_START;
            for (k, chunk) in paths.chunks(BUILD_CHUNK).enumerate() {
                let rgb = chunk
                    .par_iter()
                    .map(|p| resized_rgb_with(p, side, decode))
                    .collect::<std::result::Result<Vec<_>, _>>()?;
                for bytes in &rgb {
                    debug_assert_eq!(bytes.len(), frame);
                    hash = content_hash(bytes, hash);
                    out.write_all(bytes).map_err(TrainError::io(&tmp))?;
                }
                progress(
                    (k * BUILD_CHUNK + chunk.len()).min(paths.len()),
                    paths.len(),
                );
            }
            let file = out
                .into_inner()
                .map_err(|e| TrainError::io(&tmp)(e.into_error()))?;
            write_at(&file, &header(side, paths.len(), key, hash), 0)
                .map_err(TrainError::io(&tmp))?;
            file.sync_all().map_err(TrainError::io(&tmp))?;
            std::fs::rename(&tmp, &path).map_err(TrainError::io(&path))
        })();
        if let Err(e) = result {
            let _ = std::fs::remove_file(&tmp);
            return Err(e);
        }
        // Just written and hashed: no second pass over the file to check it.
        Ok(Self {
            file: File::open(&path).map_err(TrainError::io(&path))?,
            path,
            frames: paths.len(),
            side,
        })
    }

    /// `path` opened if it holds `frames` frames at `side` with `key` and its pixels hash as
    /// its header says; `None` when it is missing or fails a check.
    fn open(path: &Path, frames: usize, side: u32, key: u64) -> Result<Option<Self>> {
        let Ok(mut file) = File::open(path) else {
            return Ok(None);
        };
        let frame = 3 * side as u64 * side as u64;
        let expected_len = HEADER_BYTES as u64 + frames as u64 * frame;
        let len = file.metadata().map_err(TrainError::io(path))?.len();
        let mut head = [0u8; HEADER_BYTES];
        if len != expected_len || file.read_exact(&mut head).is_err() {
            return Ok(None);
        }
        let stored_hash = u64::from_le_bytes(head[HEADER_BYTES - 8..].try_into().expect("8"));
        if head[..HEADER_BYTES - 8] != header(side, frames, key, 0)[..HEADER_BYTES - 8] {
            return Ok(None);
        }
        // The content hash, over the whole file once per open.
        let mut hash = HASH_START;
        let mut buf = vec![0u8; frame as usize * 64];
        let mut left = frames as u64 * frame;
        while left > 0 {
            let n = left.min(buf.len() as u64) as usize;
            file.read_exact(&mut buf[..n])
                .map_err(TrainError::io(path))?;
            hash = content_hash(&buf[..n], hash);
            left -= n as u64;
        }
        if hash != stored_hash {
            return Ok(None);
        }
        Ok(Some(Self {
            file,
            path: path.to_path_buf(),
            frames,
            side,
        }))
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Frames in the file.
    pub fn len(&self) -> usize {
        self.frames
    }

    /// No frame.
    pub fn is_empty(&self) -> bool {
        self.frames == 0
    }

    /// Frame `row`'s `side · side · 3` RGB bytes.
    ///
    /// # Errors
    /// A row past the end, or the read failing.
    pub fn rgb(&self, row: usize) -> Result<Vec<u8>> {
        if row >= self.frames {
            return Err(TrainError::Config(format!(
                "{}: frame {row} of {}",
                self.path.display(),
                self.frames
            )));
        }
        let frame = 3 * self.side as usize * self.side as usize;
        let mut rgb = vec![0u8; frame];
        read_at(&self.file, &mut rgb, (HEADER_BYTES + row * frame) as u64)
            .map_err(TrainError::io(&self.path))?;
        Ok(rgb)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png(path: &Path, w: u32, h: u32, seed: u8) {
        let img = image::RgbImage::from_fn(w, h, |x, y| {
            image::Rgb([
                (x * 5) as u8 ^ seed,
                (y * 3) as u8,
                seed.wrapping_mul(x as u8),
            ])
        });
        img.save(path).unwrap();
    }

    /// The packed frames are the per-frame decoding's; a second open reuses the file; a
    /// damaged file and a changed frame are rebuilt; a missing frame is an error naming it.
    #[test]
    fn packed_frames_equal_decoding_and_are_rebuilt_when_stale() {
        let tmp = tempfile::tempdir().unwrap();
        let paths: Vec<PathBuf> = (0..5)
            .map(|i| {
                let p = tmp.path().join(format!("f{i}.png"));
                png(&p, 40 + i, 30, i as u8);
                p
            })
            .collect();
        let dir = tmp.path().join("packed");
        let mut seen = Vec::new();
        let packed = PackedFrames::open_or_build(&dir, &paths, 16, JpegDecode::Exact, |d, n| {
            seen.push((d, n))
        })
        .unwrap();
        assert_eq!(seen, [(5, 5)]);
        for (i, p) in paths.iter().enumerate() {
            let direct = resized_rgb_with(p, 16, JpegDecode::Exact).unwrap();
            assert_eq!(packed.rgb(i).unwrap(), direct, "frame {i}");
        }
        assert!(packed.rgb(5).is_err());
        let file = packed.path().to_path_buf();
        drop(packed);

        // Reopened without decoding.
        let mut built = false;
        PackedFrames::open_or_build(&dir, &paths, 16, JpegDecode::Exact, |_, _| built = true)
            .unwrap();
        assert!(!built);

        // One flipped pixel byte: the content hash fails and the file is rebuilt.
        let mut bytes = std::fs::read(&file).unwrap();
        bytes[HEADER_BYTES + 7] ^= 1;
        std::fs::write(&file, &bytes).unwrap();
        let again =
            PackedFrames::open_or_build(&dir, &paths, 16, JpegDecode::Exact, |_, _| built = true)
                .unwrap();
        assert!(built);
        assert_eq!(
            again.rgb(0).unwrap(),
            resized_rgb_with(&paths[0], 16, JpegDecode::Exact).unwrap()
        );

        // A changed frame: another key, another file.
        std::thread::sleep(std::time::Duration::from_millis(20));
        png(&paths[2], 20, 20, 99);
        let changed =
            PackedFrames::open_or_build(&dir, &paths, 16, JpegDecode::Exact, |_, _| {}).unwrap();
        assert_ne!(changed.path(), file);
        assert_eq!(
            changed.rgb(2).unwrap(),
            resized_rgb_with(&paths[2], 16, JpegDecode::Exact).unwrap()
        );

        let missing = vec![tmp.path().join("nope.png")];
        let err = PackedFrames::open_or_build(&dir, &missing, 16, JpegDecode::Exact, |_, _| {})
            .unwrap_err()
            .to_string();
        assert!(err.contains("nope.png"), "{err}");
        // No temporary file is left behind by the failed build.
        assert!(std::fs::read_dir(&dir).unwrap().all(|e| !e
            .unwrap()
            .path()
            .to_string_lossy()
            .ends_with(".tmp")));
    }
}
