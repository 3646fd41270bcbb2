//! hope-eval against golden values produced by the official FreiHAND and HO-3D evaluation
//! functions (`fixtures/gen_golden.py`; commits in the JSON's `sources`). Tolerance 1e-6.

use hope_eval::align::{align_sc_tr, align_w_scale};
use hope_eval::fscore::fscore;
use hope_eval::{align, evaluate, Alignment, JointOrder, Keypoints, Mask, Measures, PckRange};
use nalgebra::DMatrix;
use serde_json::Value;

const TOL: f64 = 1e-6;

fn golden() -> Value {
    serde_json::from_str(include_str!("fixtures/golden.json")).expect("golden.json parses")
}

fn floats(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(floats).collect(),
        Value::Number(n) => vec![n.as_f64().unwrap()],
        other => panic!("not numeric: {other}"),
    }
}

fn keypoints(v: &Value) -> Keypoints {
    let frames = v.as_array().unwrap();
    let k = frames[0].as_array().unwrap().len();
    Keypoints::new(floats(v), [frames.len(), k, 3]).unwrap()
}

fn matrix(v: &Value) -> DMatrix<f64> {
    let f = floats(v);
    DMatrix::from_row_slice(f.len() / 3, 3, &f)
}

fn close(a: &[f64], b: &[f64], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= TOL * (1.0 + y.abs()),
            "{what}[{i}]: {x} vs {y}"
        );
    }
}

fn check_measures(m: &Measures, g: &Value, what: &str) {
    close(
        &[m.epe_mean, m.epe_median, m.auc],
        &[&g["epe_mean"], &g["epe_median"], &g["auc"]].map(|v| v.as_f64().unwrap()),
        what,
    );
    close(
        &m.pck_curve,
        &floats(&g["pck_curve"]),
        &format!("{what} pck"),
    );
    if let Some(pj) = g.get("per_joint") {
        for (j, jm) in m.per_joint.iter().enumerate() {
            let n = pj["n_samples"][j].as_u64().unwrap() as usize;
            match jm {
                None => assert_eq!(n, 0, "{what}: joint {j} has samples"),
                Some(jm) => {
                    assert_eq!(jm.samples, n, "{what}: joint {j} samples");
                    let want = [&pj["epe_mean"][j], &pj["epe_median"][j], &pj["auc"][j]]
                        .map(|v| v.as_f64().unwrap());
                    close(
                        &[jm.epe_mean, jm.epe_median, jm.auc],
                        &want,
                        &format!("{what} joint {j}"),
                    );
                    close(
                        &jm.pck_curve,
                        &floats(&pj["pck_curve"][j]),
                        &format!("{what} joint {j} pck"),
                    );
                }
            }
        }
    }
}

#[test]
fn eval_util_measures() {
    let g = golden();
    let (gt, pred) = (
        keypoints(&g["inputs"]["gt"]),
        keypoints(&g["inputs"]["pred"]),
    );
    let range = PckRange::default_3d_mm();
    close(
        &range.thresholds().unwrap(),
        &floats(&g["eval_util"]["thresholds"]),
        "thresholds",
    );

    check_measures(
        &evaluate(&pred, &gt, None, &range).unwrap(),
        &g["eval_util"]["all_visible"],
        "all visible",
    );

    let vis: Vec<bool> = floats(&g["inputs"]["vis"])
        .iter()
        .map(|v| *v != 0.0)
        .collect();
    let mask = Mask::new(vis, [gt.n(), gt.k()]).unwrap();
    check_measures(
        &evaluate(&pred, &gt, Some(&mask), &range).unwrap(),
        &g["eval_util"]["with_vis"],
        "with vis",
    );

    let metres = PckRange {
        min: 0.0,
        max: 0.05,
        steps: 100,
    };
    let m = evaluate(&pred.scaled(1e-3), &gt.scaled(1e-3), None, &metres).unwrap();
    check_measures(&m, &g["eval_util"]["official_units_all_visible"], "metres");

    let tie = &g["eval_util"]["tie_case"];
    check_measures(
        &evaluate(
            &keypoints(&tie["pred"]),
            &keypoints(&tie["gt"]),
            None,
            &range,
        )
        .unwrap(),
        tie,
        "ties",
    );
}

#[test]
fn procrustes_alignment() {
    let g = golden();
    let (gt, pred) = (
        keypoints(&g["inputs"]["gt"]),
        keypoints(&g["inputs"]["pred"]),
    );
    let aligned = align(&pred, &gt, Alignment::Procrustes, JointOrder::Hope).unwrap();
    close(
        aligned.as_slice(),
        &floats(&g["align_w_scale"]["per_frame"]),
        "align_w_scale",
    );
    for case in ["reflection_case", "zero_pred_case"] {
        let c = &g["align_w_scale"][case];
        let out = align_w_scale(&matrix(&c["gt"]), &matrix(&c["pred"]));
        close(out.transpose().as_slice(), &floats(&c["out"]), case);
    }
    let m = evaluate(&aligned, &gt, None, &PckRange::default_3d_mm()).unwrap();
    check_measures(
        &m,
        &g["pipeline_all_visible"]["procrustes_aligned"],
        "procrustes pipeline",
    );
}

#[test]
fn scale_translation_alignment_in_ho3d_order() {
    let g = golden();
    let (gt, pred) = (
        keypoints(&g["inputs"]["gt"]),
        keypoints(&g["inputs"]["pred"]),
    );
    let aligned = align(
        &pred,
        &gt,
        Alignment::ScaleTranslation,
        JointOrder::Ho3dNative,
    )
    .unwrap();
    close(
        aligned.as_slice(),
        &floats(&g["align_sc_tr"]["per_frame"]),
        "align_sc_tr",
    );
    let c = &g["align_sc_tr"]["zero_pred_case"];
    let out = align_sc_tr(&matrix(&c["gt"]), &matrix(&c["pred"]), 0, 4);
    close(out.transpose().as_slice(), &floats(&c["out"]), "zero pred");
    let m = evaluate(&aligned, &gt, None, &PckRange::default_3d_mm()).unwrap();
    check_measures(
        &m,
        &g["pipeline_all_visible"]["scale_trans_aligned"],
        "scale-trans pipeline",
    );
}

#[test]
fn fscores() {
    let g = golden();
    let pts =
        |v: &Value| -> Vec<[f64; 3]> { floats(v).chunks(3).map(|c| [c[0], c[1], c[2]]).collect() };
    let cases = [
        (
            &g["fscore"]["gt_points"],
            &g["fscore"]["pred_points"],
            &g["fscore"]["mm"],
            1.0,
        ),
        (
            &g["fscore"]["gt_points"],
            &g["fscore"]["pred_points"],
            &g["fscore"]["official_units_m"],
            1e-3,
        ),
        (
            &g["fscore"]["tie_case"]["gt_points"],
            &g["fscore"]["tie_case"]["pred_points"],
            &g["fscore"]["tie_case"]["mm"],
            1.0,
        ),
    ];
    for (gt, pred, rows, scale) in cases {
        let (gt, pred): (Vec<_>, Vec<_>) = (pts(gt), pts(pred));
        let scaled = |v: &[[f64; 3]]| v.iter().map(|p| p.map(|c| c * scale)).collect::<Vec<_>>();
        for implementation in ["ho3d", "freihand_open3d"] {
            for row in rows[implementation].as_array().unwrap() {
                let th = row["th"].as_f64().unwrap();
                let f = fscore(&scaled(&gt), &scaled(&pred), th);
                // The official code names the two fractions the other way round.
                let want = ["fscore", "recall", "precision"].map(|k| row[k].as_f64().unwrap());
                close(
                    &[f.fscore, f.precision, f.recall],
                    &want,
                    &format!("{implementation} F@{th}"),
                );
            }
        }
    }
}
