//! JPEG decoding of FPHA-sized frames (1920×1080, camera-noise-like texture, quality 90):
//! libjpeg-turbo (hope-jpeg, the default) against the `image` crate's pure-Rust decoder in the
//! same process, and the network input (decode + Pillow's resize to 224²) decoded in full or
//! DCT-downscaled first (`JpegDecode::Draft`). Criterion reports frames per second.
//!
//! `cargo bench -p hope-data --bench decode`

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use hope_data::frame::{resized_rgb_with, JpegDecode, NETWORK_IMAGE_SIZE};

/// FPHA's colour frames.
const FRAME: (u32, u32) = (1920, 1080);

/// A frame with detail at every scale and per-pixel noise, as a camera frame has (the noise is
/// what makes Huffman decoding the bulk of the work).
fn frame_jpeg() -> Vec<u8> {
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let img = image::RgbImage::from_fn(FRAME.0, FRAME.1, |x, y| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let n = (state >> 58) as u32;
        let v = (x * 7 + y * 13) ^ (x * y / 97);
        image::Rgb([
            (v + n) as u8,
            ((v >> 3) + n) as u8,
            (x / 8 + y / 5 + n) as u8,
        ])
    });
    let mut bytes = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, 90)
        .encode_image(&img)
        .expect("the frame encodes");
    bytes
}

fn decode(c: &mut Criterion) {
    let jpeg = frame_jpeg();
    let dir = std::env::temp_dir().join("hope-bench-decode");
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    let path = dir.join("frame.jpg");
    std::fs::write(&path, &jpeg).expect("the frame is written");
    println!("frame: {}×{}, {} KB", FRAME.0, FRAME.1, jpeg.len() / 1024);
    let mut group = c.benchmark_group("decode");
    group.throughput(Throughput::Elements(1));
    group.sample_size(20);
    group.bench_function("jpeg1080_libjpeg_turbo", |b| {
        b.iter(|| hope_jpeg::decode_rgb(std::hint::black_box(&jpeg), hope_jpeg::Scale::Full))
    });
    group.bench_function("jpeg1080_image_crate", |b| {
        b.iter(|| image::load_from_memory(std::hint::black_box(&jpeg)).map(|i| i.into_rgb8()))
    });
    for (name, mode) in [("exact", JpegDecode::Exact), ("draft", JpegDecode::Draft)] {
        group.bench_function(format!("jpeg1080_to_224_{name}"), |b| {
            b.iter(|| resized_rgb_with(&path, NETWORK_IMAGE_SIZE, mode))
        });
    }
    group.finish();
}

criterion_group!(benches, decode);
criterion_main!(benches);
