//! Decoded bytes equal Pillow's (fixtures by `tests/fixtures/gen_pil.py`: Pillow 13.0 with
//! libjpeg-turbo 3.2), at every scale; refusals are typed errors.

use std::path::PathBuf;

use hope_jpeg::{decode_rgb, output_size, JpegError, Scale};

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

const CASES: [&str; 6] = [
    "baseline420",
    "baseline422",
    "baseline444",
    "progressive420",
    "gray",
    "restart420",
];

#[test]
fn every_case_and_scale_is_pillows_byte_for_byte() {
    for case in CASES {
        let data = std::fs::read(fixtures().join(format!("{case}.jpg"))).unwrap();
        for scale in Scale::ALL {
            let d = scale.denominator();
            let expected = std::fs::read(fixtures().join(format!("{case}.s{d}.rgb"))).unwrap();
            let img = decode_rgb(&data, scale).unwrap();
            assert_eq!(
                (img.width, img.height),
                scale.apply((77, 53)),
                "{case} 1/{d}"
            );
            assert_eq!(output_size(&data, scale).unwrap(), (img.width, img.height));
            let differ = img
                .rgb
                .iter()
                .zip(&expected)
                .filter(|(a, b)| a != b)
                .count();
            assert_eq!(img.rgb.len(), expected.len(), "{case} 1/{d}");
            assert_eq!(
                differ, 0,
                "{case} at 1/{d}: {differ} bytes differ from Pillow's"
            );
        }
    }
}

#[test]
fn truncated_corrupt_and_oversized_files_are_refused() {
    let data = std::fs::read(fixtures().join("baseline420.jpg")).unwrap();
    // Cut in the scan: Pillow says "image file is truncated".
    match decode_rgb(&data[..data.len() / 2], Scale::Full) {
        Err(JpegError::Truncated(m)) => assert!(m.contains("Premature end"), "{m}"),
        other => panic!("{other:?}"),
    }
    // Without its end marker only: Pillow refuses that too.
    assert!(matches!(
        decode_rgb(&data[..data.len() - 2], Scale::Full),
        Err(JpegError::Truncated(_))
    ));
    match decode_rgb(b"GIF89a not a jpeg at all", Scale::Full) {
        Err(JpegError::Corrupt(m)) => assert!(m.contains("Not a JPEG"), "{m}"),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        decode_rgb(&[], Scale::Half),
        Err(JpegError::Corrupt(_))
    ));
    // A header declaring 65500 × 65500 pixels: refused before the output is allocated.
    let mut huge = data.clone();
    let sof = huge.windows(2).position(|w| w == [0xFF, 0xC0]).unwrap();
    huge[sof + 5..sof + 9].copy_from_slice(&[0xFF, 0xDC, 0xFF, 0xDC]);
    match decode_rgb(&huge, Scale::Full) {
        Err(e @ JpegError::TooLarge { .. }) => assert!(e.to_string().contains("65500×65500")),
        other => panic!("{other:?}"),
    }
    // At 1/8 the same header fits.
    assert_eq!(output_size(&huge, Scale::Eighth).unwrap(), (8188, 8188));
}
