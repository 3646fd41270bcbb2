//! `resample::resize_bilinear` equals Pillow's `Image.resize(…, Image.BILINEAR)` byte for byte
//! (fixtures made by `tests/fixtures/resample/gen_resample.py` with Pillow 13), and so does
//! `frame::network_input` (torchvision's `Resize` + `ToTensor` on a PIL image).

use std::path::{Path, PathBuf};

use hope_data::resample::resize_bilinear;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/resample")
        .join(name)
}

fn rgb(path: &Path) -> (Vec<u8>, usize, usize) {
    let img = image::open(path).unwrap().to_rgb8();
    let (w, h) = img.dimensions();
    (img.into_raw(), w as usize, h as usize)
}

#[test]
fn equals_pillow_byte_for_byte() {
    for case in ["down", "strong", "up", "wide", "horizontal", "vertical"] {
        let (src, w, h) = rgb(&fixture(&format!("{case}-in.png")));
        let (expected, ow, oh) = rgb(&fixture(&format!("{case}-out.png")));
        let got = resize_bilinear(&src, w, h, ow, oh);
        let differing = got.iter().zip(&expected).filter(|(a, b)| a != b).count();
        assert_eq!(
            differing, 0,
            "{case}: {w}×{h} → {ow}×{oh}: {differing} bytes differ"
        );
    }
}

#[test]
fn network_input_is_torchvision_on_pil() {
    let (expected, ow, oh) = rgb(&fixture("down-out.png"));
    assert_eq!((ow, oh), (224, 224));
    let x = hope_data::frame::network_input(&fixture("down-in.png"), 224).unwrap();
    let plane = 224 * 224;
    for (i, px) in expected.chunks_exact(3).enumerate() {
        for c in 0..3 {
            assert_eq!(x[c * plane + i], f32::from(px[c]) / 255.0);
        }
    }
}
