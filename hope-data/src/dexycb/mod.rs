//! DexYCB (Chao et al., CVPR 2021): index, the official s0–s3 splits, label archives, YAML
//! metas, 8-corner object annotations, validation, export and synthetic trees. Facts from the
//! official toolkit (github NVlabs/dex-ycb-toolkit, `dex_ycb_toolkit/dex_ycb.py`).
//!
//! Layout: `<root>/<subject>/<sequence>/<serial>/{color_%06d.jpg, labels_%06d.npz}`, each
//! sequence's `meta.yml`, `calibration/intrinsics/<serial>_640x480.yml`,
//! `calibration/mano_<calib>/mano.yml` and `models/<ycb>/textured_simple.obj`. Units: metres
//! (joints, poses, models), pixels of the 640×480 colour frame.

pub mod annotate;
pub mod check;
pub mod ground_truth;
pub mod index;
pub mod label;
pub mod meta;
pub mod prepare;
pub mod split;
pub mod synth;

/// The ten subjects, in the toolkit's order (the splits index this list).
pub const SUBJECTS: [&str; 10] = [
    "20200709-subject-01",
    "20200813-subject-02",
    "20200820-subject-03",
    "20200903-subject-04",
    "20200908-subject-05",
    "20200918-subject-06",
    "20200928-subject-07",
    "20201002-subject-08",
    "20201015-subject-09",
    "20201022-subject-10",
];

/// The eight camera serials, in the toolkit's order (it ignores each meta's `serials`).
pub const SERIALS: [&str; 8] = [
    "836212060125",
    "839512060362",
    "840412060917",
    "841412060263",
    "932122060857",
    "932122060861",
    "932122061900",
    "932122062010",
];

/// The YCB objects by DexYCB id (1-based: `YCB_CLASSES[id - 1]`), as the toolkit names them;
/// each is `models/<name>/textured_simple.obj`.
pub const YCB_CLASSES: [&str; 21] = [
    "002_master_chef_can",
    "003_cracker_box",
    "004_sugar_box",
    "005_tomato_soup_can",
    "006_mustard_bottle",
    "007_tuna_fish_can",
    "008_pudding_box",
    "009_gelatin_box",
    "010_potted_meat_can",
    "011_banana",
    "019_pitcher_base",
    "021_bleach_cleanser",
    "024_bowl",
    "025_mug",
    "035_power_drill",
    "036_wood_block",
    "037_scissors",
    "040_large_marker",
    "051_large_clamp",
    "052_extra_large_clamp",
    "061_foam_brick",
];

/// Sequences every subject folder holds (the toolkit asserts it: the splits pick sequences by
/// their position in the sorted listing).
pub const SEQUENCES_PER_SUBJECT: usize = 100;

/// Colour frame width, px.
pub const IMAGE_WIDTH: u32 = 640;
/// Colour frame height, px.
pub const IMAGE_HEIGHT: u32 = 480;

/// Each sequence's metadata file.
pub const META_FILE: &str = "meta.yml";
/// The calibration folder under the root.
pub const CALIBRATION_DIR: &str = "calibration";
/// The YCB models folder under the root.
pub const MODELS_DIR: &str = "models";
/// The model file in each `models/<ycb>/` folder.
pub const MODEL_FILE: &str = "textured_simple.obj";

/// `color_%06d.jpg` of frame `f`.
pub fn color_file(f: u32) -> String {
    format!("color_{f:06}.jpg")
}

/// `labels_%06d.npz` of frame `f`.
pub fn label_file(f: u32) -> String {
    format!("labels_{f:06}.npz")
}

/// `calibration/intrinsics/<serial>_640x480.yml`, relative to the root.
pub fn intrinsics_file(serial: &str) -> std::path::PathBuf {
    std::path::Path::new(CALIBRATION_DIR)
        .join("intrinsics")
        .join(format!("{serial}_{IMAGE_WIDTH}x{IMAGE_HEIGHT}.yml"))
}

/// `calibration/mano_<calib>/mano.yml`, relative to the root.
pub fn mano_file(calib: &str) -> std::path::PathBuf {
    std::path::Path::new(CALIBRATION_DIR)
        .join(format!("mano_{calib}"))
        .join("mano.yml")
}

/// `models/<ycb>/textured_simple.obj` of DexYCB object `id` (1–21), relative to the root;
/// `None` for an id outside [`YCB_CLASSES`].
pub fn model_file(id: i64) -> Option<std::path::PathBuf> {
    let name = YCB_CLASSES.get(usize::try_from(id).ok()?.checked_sub(1)?)?;
    Some(std::path::Path::new(MODELS_DIR).join(name).join(MODEL_FILE))
}

pub use self::check::{check, CheckReport};
pub use self::ground_truth::hpe_ground_truth;
pub use self::index::{FrameRef, Index, Sequence};
pub use self::label::Label;
pub use self::prepare::{prepare_tree, PrepareOptions, Prepared};
pub use self::split::Setup;
pub use self::synth::{write_tree, SynthConfig, SynthReport};
