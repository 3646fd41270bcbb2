//! The HPE evaluator's ground truth of a split, as `HPEEvaluator._generate_anno_file` builds it:
//! every frame of the split in dataset order, unlabelled ones (`joint_3d` all −1) left out,
//! `joint_3d × 1000` computed in float32 (the label's dtype), then as float64 — millimetres.

use std::path::Path;

use hope_geom::skeleton::NUM_HAND_JOINTS;
use rayon::prelude::*;

use super::index::Index;
use super::label::{read_label_with, Arrays};
use super::split::Setup;
use crate::error::Result;
use crate::part::Part;

/// Millimetres per metre, applied in float32 as the evaluator does.
const MM_PER_M: f32 = 1000.0;

/// The labelled frames of `setup`'s `part` under `root`: (dataset index, 21 joints row-major,
/// mm). An unreadable label is an error naming it (the evaluator stops on it too).
pub fn hpe_ground_truth(
    root: &Path,
    setup: Setup,
    part: Part,
) -> Result<Vec<(usize, [f64; 3 * NUM_HAND_JOINTS])>> {
    let index = Index::build(root, setup, &[part])?;
    let frames: Vec<_> = index.frames(part).collect();
    let labels: Vec<Result<_>> = frames
        .par_iter()
        .map(|f| read_label_with(&f.label(), Arrays::Poses))
        .collect();
    let mut out = Vec::new();
    for (f, label) in frames.iter().zip(labels) {
        let label = label?;
        if !label.is_labelled() {
            continue;
        }
        let mut mm = [0.0; 3 * NUM_HAND_JOINTS];
        for (v, &m) in mm.iter_mut().zip(label.joint_3d.iter().flatten()) {
            *v = f64::from(m as f32 * MM_PER_M);
        }
        out.push((f.index, mm));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::super::synth::{write_tree, SynthConfig};
    use super::*;

    #[test]
    fn labelled_frames_in_dataset_order_in_float32_millimetres() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().join("dexycb");
        let config = SynthConfig {
            subjects: vec![6],
            quirks: true,
            ..SynthConfig::tiny()
        };
        let synth = write_tree(&root, &config).unwrap();
        std::fs::remove_file(synth.truncated.unwrap()).unwrap();
        let gt = hpe_ground_truth(&root, Setup::S1, Part::Val);
        // The truncated archive was removed: the evaluator would stop on it, and so do we.
        assert!(gt.unwrap_err().to_string().contains("labels_000000.npz"));
        let config = SynthConfig {
            quirks: false,
            ..config
        };
        write_tree(&root, &config).unwrap();
        let gt = hpe_ground_truth(&root, Setup::S1, Part::Val).unwrap();
        assert_eq!(gt.len(), 800);
        assert!(gt.windows(2).all(|w| w[0].0 < w[1].0));
        let index = Index::build(&root, Setup::S1, &[Part::Val]).unwrap();
        let f = index.frames(Part::Val).nth(9).unwrap();
        let label = super::super::label::read_label(&f.label()).unwrap();
        let expected = f64::from(label.joint_3d[4][2] as f32 * 1000.0);
        assert_eq!(gt[9].1[14], expected);
    }
}
