//! `cargo xtask export dexycb --pred points3d.npy --prepared DIR [--part test] --out FILE`: a
//! prepared DexYCB folder's predictions as the HPE evaluator's results file
//! ([`hope_eval::protocol::dexycb::results_text`]): one line per frame, the toolkit's dataset
//! index (`dataset_index-{part}.npy`) then the 21 joints in mm.

use std::path::PathBuf;

use anyhow::{bail, Context};
use hope_eval::protocol::dexycb::{results_text, Joints, JOINTS};

use crate::npy::read_keypoints;
use crate::score::Units;

/// Flags of `export dexycb`.
#[derive(clap::Args, Debug, Clone)]
pub struct DexycbArgs {
    /// Predictions in the prepared folder's frame order, N×21×3 or N×29×3 (`predict`'s
    /// points3d.npy); the first 21 nodes are the joints.
    #[arg(long)]
    pub pred: PathBuf,
    /// The `prepare dexycb` folder the frames came from (its `dataset_index-{part}.npy`).
    #[arg(long)]
    pub prepared: PathBuf,
    /// The part predicted.
    #[arg(long, default_value = "test")]
    pub part: String,
    /// Units of the predictions (DexYCB's labels are metres).
    #[arg(long, value_enum, default_value = "m")]
    pub units: Units,
    /// The results file to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// Writes the results file; returns the number of lines.
pub fn run_dexycb(a: &DexycbArgs) -> anyhow::Result<usize> {
    let pred = read_keypoints(&a.pred)?;
    let index_file = a.prepared.join(format!("dataset_index-{}.npy", a.part));
    let bytes = std::fs::read(&index_file).with_context(|| format!("{}", index_file.display()))?;
    let (shape, index) = match hope_data::npy::read_npy(&bytes) {
        Ok(hope_data::npy::Npy::Array(a)) => (a.shape.clone(), a.to_f64_c_order()),
        Ok(_) => bail!("{}: strings, expected int64 indices", index_file.display()),
        Err(e) => bail!("{}: {e}", index_file.display()),
    };
    if shape.len() != 1 || shape[0] != pred.n() {
        bail!(
            "{}: {shape:?} indices for {} predicted frames in {}",
            index_file.display(),
            pred.n(),
            a.pred.display()
        );
    }
    if pred.k() < JOINTS || pred.d() != 3 {
        bail!(
            "{}: {:?}, expected N×21×3 or N×29×3",
            a.pred.display(),
            pred.shape()
        );
    }
    let scale = if a.units == Units::M { 1000.0 } else { 1.0 };
    let lines: Vec<(usize, Joints)> = index
        .iter()
        .enumerate()
        .map(|(i, &id)| {
            (
                id as usize,
                std::array::from_fn(|k| pred.pose(i)[k] * scale),
            )
        })
        .collect();
    hope_data::npy::write_atomic(&a.out, results_text(&lines).as_bytes())
        .with_context(|| format!("writing {}", a.out.display()))?;
    println!("wrote {} lines to {}", lines.len(), a.out.display());
    Ok(lines.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_prepared_split_exports_the_results_the_protocol_scores() {
        use hope_data::dexycb::{prepare_tree, write_tree, PrepareOptions, Setup, SynthConfig};
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().join("dexycb");
        let config = SynthConfig {
            subjects: vec![6],
            ..SynthConfig::tiny()
        };
        write_tree(&root, &config).unwrap();
        let out = tmp.path().join("prepared");
        let options = PrepareOptions {
            setup: Setup::S1,
            parts: vec![hope_data::Part::Val],
            ..PrepareOptions::default()
        };
        prepare_tree(&root, &out, &options, |_, _| {}).unwrap();
        // The ground truth itself as the prediction (metres, 29 nodes): 0 mm everywhere.
        let args = DexycbArgs {
            pred: out.join("points3d-val.npy"),
            prepared: out.clone(),
            part: "val".into(),
            units: Units::M,
            out: tmp.path().join("results.txt"),
        };
        assert_eq!(run_dexycb(&args).unwrap(), 800);
        let score = crate::score::ScoreArgs {
            pred: None,
            gt: None,
            protocol: Some(crate::score::Protocol::Dexycb),
            results: Some(args.out.clone()),
            root: Some(root),
            split: "s1_val".into(),
            align: hope_eval::Alignment::None,
            units: Units::Mm,
            order: crate::score::Order::Hope,
            wrist_only: false,
            report: None,
        };
        let json = crate::score::score(&score).unwrap();
        // float32 metres × 1000 in float64 vs the evaluator's float32 product: < 1 µm.
        assert!(
            json["absolute"]["mpjpe_mm"].as_f64().unwrap() < 1e-3,
            "{json}"
        );
        let bad = DexycbArgs {
            part: "test".into(),
            ..args
        };
        assert!(run_dexycb(&bad)
            .unwrap_err()
            .to_string()
            .contains("dataset_index-test.npy"));
    }
}
