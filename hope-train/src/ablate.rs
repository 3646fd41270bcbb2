//! The paper's ablations (Tables 1–3) on any HOPE `.npy` folder: 2D → 3D networks trained with
//! the same budget on ground-truth 2D, scored on the test split over several seeds, with the
//! paper's numbers beside them and, for Table 1, the robustness experiment (Gaussian noise on
//! the input 2D). What `cargo xtask ablate` runs.
//!
//! Every variant uses the official recipe (Adam, lr 1e-3, StepLR 100/0.9, MSE on 3D) with the
//! labels normalised on the training split ([`crate::normalization`]), so that short budgets
//! learn; the budget (epochs, batch) is the same for all.

use std::path::{Path, PathBuf};

use hope_data::HopeSplit;
use hope_eval::Keypoints;
use hope_model::adjacency::AdjacencyInit;
use hope_model::checkpoint::ModelConfig;
use hope_model::graph_net::GraphNetConfig;
use hope_model::graph_unet::GraphUNetConfig;
use hope_model::lifter::LifterConfig;
use hope_model::mlp::FullyConnectedConfig;
use hope_model::node_pool::Pooling;
use serde::Serialize;

use hope_model::adjacency::NUM_NODES;

use crate::config::Overrides;
use crate::eval::{add_noise, mean_error};
use crate::normalization::Normalization;
use crate::predict::Runner;
use crate::preset::Preset;
use crate::stage::{Stage, StageSelection};
use crate::train::{train, TrainOptions};
use crate::{DeviceKind, Result, TrainError};

/// One row of a table: a network and the paper's error for it.
#[derive(Debug, Clone)]
pub struct Variant {
    /// 1, 2 or 3.
    pub table: u8,
    /// The row's name, as in the paper.
    pub name: &'static str,
    /// The paper's average error (mm).
    pub paper_mm: f64,
    /// The network.
    pub model: LifterConfig,
}

/// The rows of Tables 1–3, in the paper's order (its best row last in each table).
pub fn variants() -> Vec<Variant> {
    let unet = GraphUNetConfig::new;
    let v = |table, name, paper_mm, model| Variant {
        table,
        name,
        paper_mm,
        model,
    };
    vec![
        v(
            1,
            "Fully Connected",
            185.18,
            LifterConfig::FullyConnected(FullyConnectedConfig::new()),
        ),
        v(
            1,
            "Adaptive Graph Convolution",
            68.93,
            LifterConfig::GraphConv(GraphNetConfig::new(2, 3)),
        ),
        v(
            1,
            "Adaptive Graph U-Net",
            6.81,
            LifterConfig::GraphUNet(unet()),
        ),
        v(
            2,
            "gPool",
            153.28,
            LifterConfig::GraphUNet(unet().with_pooling(Pooling::GPool)),
        ),
        v(
            2,
            "Fixed Pooling Layers",
            7.41,
            LifterConfig::GraphUNet(unet().with_pooling(Pooling::Fixed)),
        ),
        v(
            2,
            "Trainable Pooling",
            6.81,
            LifterConfig::GraphUNet(unet()),
        ),
        v(
            3,
            "Zeros",
            92805.02,
            LifterConfig::GraphUNet(unet().with_adjacency(AdjacencyInit::Zeros)),
        ),
        v(
            3,
            "Random Initialization",
            94.42,
            LifterConfig::GraphUNet(unet().with_adjacency(AdjacencyInit::Random)),
        ),
        v(
            3,
            "Ones",
            63.25,
            LifterConfig::GraphUNet(unet().with_adjacency(AdjacencyInit::Ones)),
        ),
        v(
            3,
            "Skeleton",
            12.91,
            LifterConfig::GraphUNet(unet().with_adjacency(AdjacencyInit::Skeleton)),
        ),
        v(
            3,
            "Identity",
            6.81,
            LifterConfig::GraphUNet(unet().with_adjacency(AdjacencyInit::Identity)),
        ),
    ]
}

/// Titles of the tables.
pub const TABLE_TITLES: [&str; 3] = [
    "Table 1: architecture (2D → 3D on ground-truth 2D)",
    "Table 2: pooling",
    "Table 3: initial adjacency",
];

/// What [`ablate`] runs.
#[derive(Debug, Clone)]
pub struct AblateOptions {
    /// The HOPE `.npy` folder (train, val and test splits).
    pub data: PathBuf,
    /// Output folder: `ablation.{md,json}`, the charts, one run folder per variant and seed.
    pub out: PathBuf,
    /// Seeds per variant (1, 2, …).
    pub seeds: u64,
    /// Epochs of every run.
    pub epochs: usize,
    /// Frames per step.
    pub batch: usize,
    /// σ values (px) of the robustness experiment, for Table 1's rows.
    pub noise: Vec<f64>,
    /// Millimetres per unit of the 3D labels.
    pub mm_per_unit: f64,
    /// Print a line per run.
    pub verbose: bool,
}

/// One row's result.
#[derive(Debug, Clone, Serialize)]
pub struct RowResult {
    /// Table number.
    pub table: u8,
    /// Row name.
    pub name: String,
    /// The paper's error (mm).
    pub paper_mm: f64,
    /// Test MPJPE per seed (mm).
    pub mpjpe_mm: Vec<f64>,
    /// Their mean.
    pub mean_mm: f64,
    /// Their standard deviation (population).
    pub std_mm: f64,
    /// (σ px, mean MPJPE mm over seeds) with noisy input 2D (Table 1 rows only).
    pub noisy_mm: Vec<(f64, f64)>,
    /// Seeds whose run diverged (a non-finite loss or weight), with where: their MPJPE is NaN
    /// and the mean is over the other seeds (NaN if none).
    pub diverged: Vec<String>,
}

/// Whether each table's rows are ordered as in the paper (by error, best last).
#[derive(Debug, Clone, Serialize)]
pub struct Ordering {
    /// Table number.
    pub table: u8,
    /// The paper's best row is also ours.
    pub best_holds: bool,
    /// Every pair of rows is ordered as in the paper.
    pub full_order_holds: bool,
    /// Our order, best first.
    pub ours_best_first: Vec<String>,
}

/// The recipe every row is trained with.
pub const ABLATION_RECIPE: &str = "official (Adam 1e-3, StepLR 100/0.9, MSE on 3D), labels normalised on the train split, ground-truth 2D input";

/// What [`ablate`] measured: the rows of Tables 1–3 and whether each table's order holds
/// (`ablation.json` is its JSON).
#[derive(Debug, Clone, Serialize)]
pub struct AblationReport {
    /// The `.npy` folder.
    pub data: String,
    /// Frames of its test split.
    pub test_frames: usize,
    /// Seeds per row.
    pub seeds: u64,
    /// Epochs per run.
    pub epochs: usize,
    /// Batch size.
    pub batch: usize,
    /// [`ABLATION_RECIPE`].
    pub recipe: String,
    /// Every row, Table 1 first.
    pub rows: Vec<RowResult>,
    /// Per table.
    pub orderings: Vec<Ordering>,
}

impl AblationReport {
    /// The report as JSON (what `ablation.json` holds and `cargo xtask ablate` prints).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("a report serialises")
    }
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

fn slug(s: &str) -> String {
    s.to_lowercase()
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect()
}

/// Trains every variant with every seed and writes the report; returns the rows and orderings.
pub fn ablate(o: &AblateOptions) -> Result<AblationReport> {
    let test = HopeSplit::load(&o.data, "test")?;
    if test.is_empty() {
        return Err(TrainError::Config(format!(
            "{}: the test split has no frame",
            o.data.display()
        )));
    }
    let gt = Keypoints::new(test.points3d.clone(), [test.len(), NUM_NODES, 3])?;
    // MPJPE is homogeneous: errors in label units times mm per unit are errors in mm.
    let mpjpe_mm = |pred: &[f32]| -> Result<f64> { Ok(mean_error(pred, &gt)? * o.mm_per_unit) };
    let normalization = Normalization::fit_dir(&o.data)?;
    let mut rows: Vec<RowResult> = Vec::new();
    // The paper's best model is a row of every table: the same network and seeds train to the
    // same weights, so it is trained once.
    let mut done: Vec<(String, RowResult)> = Vec::new();
    for (k, variant) in variants().into_iter().enumerate() {
        let key = serde_json::to_string(&variant.model).expect("a config serialises");
        if let Some((_, r)) = done.iter().find(|(k, _)| *k == key) {
            rows.push(RowResult {
                table: variant.table,
                name: variant.name.into(),
                paper_mm: variant.paper_mm,
                noisy_mm: if variant.table == 1 {
                    r.noisy_mm.clone()
                } else {
                    Vec::new()
                },
                ..r.clone()
            });
            continue;
        }
        let row = run_variant(o, &variant, k, &normalization, &test.points2d, &mpjpe_mm)?;
        done.push((key, row.clone()));
        rows.push(row);
    }
    let orderings: Vec<Ordering> = (1..=3).map(|t| ordering(&rows, t)).collect();
    let report = AblationReport {
        data: o.data.display().to_string(),
        test_frames: test.len(),
        seeds: o.seeds,
        epochs: o.epochs,
        batch: o.batch,
        recipe: ABLATION_RECIPE.into(),
        rows,
        orderings,
    };
    let json = report.to_json();
    std::fs::create_dir_all(&o.out).map_err(TrainError::io(&o.out))?;
    hope_geom::io::write_atomic(
        &o.out.join("ablation.json"),
        serde_json::to_string_pretty(&json)
            .expect("JSON serialises")
            .as_bytes(),
    )?;
    hope_geom::io::write_atomic(
        &o.out.join("ablation.md"),
        markdown(o, &report.rows, &report.orderings, test.len()).as_bytes(),
    )?;
    #[cfg(feature = "plots")]
    charts(&o.out, &report.rows, &o.noise)?;
    Ok(report)
}

/// Trains `variant` (row `k` of [`variants`]) once per seed and scores it on the test split
/// (`points2d` input, `mpjpe_mm` the error of a prediction); a run that diverges is recorded.
///
/// Over 100 lines: per seed, the variant's config, its training, its test error and (Table 1)
/// its errors under noise, gathered into one row.
fn run_variant(
    o: &AblateOptions,
    variant: &Variant,
    k: usize,
    normalization: &Normalization,
    points2d: &[f64],
    mpjpe_mm: &dyn Fn(&[f32]) -> Result<f64>,
) -> Result<RowResult> {
    let mut errors = Vec::new();
    let mut diverged = Vec::new();
    let mut noisy: Vec<Vec<f64>> = vec![Vec::new(); o.noise.len()];
    for seed in 1..=o.seeds.max(1) {
        let run = o.out.join("runs").join(format!(
            "t{}-{:02}-{}-seed{seed}",
            variant.table,
            k,
            slug(variant.name)
        ));
        let _ = std::fs::remove_dir_all(&run);
        let mut config = Preset::Official
            .config(
                ModelConfig::Lifter(variant.model.clone()),
                StageSelection::One(Stage::GraphUNet),
            )?
            .with_overrides(&Overrides {
                epochs: Some(o.epochs),
                batch: Some(o.batch),
                seed: Some(seed),
                val_every: Some(0),
                checkpoint_every: Some(o.epochs.max(1)),
                mm_per_unit: Some(o.mm_per_unit),
                ..Default::default()
            })?;
        config.preset = format!("ablation ({})", variant.name);
        config.normalization = Some(normalization.clone());
        let started = std::time::Instant::now();
        let trained = train(
            &config,
            &TrainOptions {
                data: o.data.clone(),
                out: run.clone(),
                ..Default::default()
            },
        );
        match trained {
            Ok(_) => {}
            Err(e @ (TrainError::NonFiniteLoss { .. } | TrainError::NonFiniteWeights { .. })) => {
                if o.verbose {
                    println!(
                        "  table {} {:<28} seed {seed}: diverged: {e}",
                        variant.table, variant.name
                    );
                }
                diverged.push(format!("seed {seed}: {e}"));
                errors.push(f64::NAN);
                for v in &mut noisy {
                    v.push(f64::NAN);
                }
                continue;
            }
            Err(e) => return Err(e),
        }
        let runner = Runner::load(
            &run.join(crate::state::LAST),
            &config.model,
            512,
            DeviceKind::Cpu,
        )?;
        let e = mpjpe_mm(&runner.lift(points2d)?)?;
        if variant.table == 1 {
            for (i, &sigma) in o.noise.iter().enumerate() {
                let x = add_noise(points2d, sigma, seed);
                noisy[i].push(mpjpe_mm(&runner.lift(&x)?)?);
            }
        }
        if o.verbose {
            println!(
                "  table {} {:<28} seed {seed}: {e:8.2} mm ({:.1} s)",
                variant.table,
                variant.name,
                started.elapsed().as_secs_f64()
            );
        }
        errors.push(e);
    }
    let (mean_mm, std_mm) = mean_std(&errors);
    Ok(RowResult {
        table: variant.table,
        name: variant.name.into(),
        paper_mm: variant.paper_mm,
        mpjpe_mm: errors,
        mean_mm,
        std_mm,
        noisy_mm: if variant.table == 1 {
            o.noise
                .iter()
                .zip(&noisy)
                .map(|(&s, v)| (s, mean_std(v).0))
                .collect()
        } else {
            Vec::new()
        },
        diverged,
    })
}

/// Table `t`'s rows ordered by our mean error against the order of the paper's errors.
fn ordering(rows: &[RowResult], t: u8) -> Ordering {
    let of: Vec<&RowResult> = rows.iter().filter(|r| r.table == t).collect();
    let by = |key: fn(&RowResult) -> f64| {
        let mut v = of.clone();
        v.sort_by(|a, b| key(a).total_cmp(&key(b)));
        v.into_iter().map(|r| r.name.clone()).collect::<Vec<_>>()
    };
    // A row that diverged in every seed (NaN) sorts last: worst.
    let ours = by(|r| r.mean_mm);
    let paper = by(|r| r.paper_mm);
    Ordering {
        table: t,
        best_holds: ours.first() == paper.first(),
        full_order_holds: ours == paper,
        ours_best_first: ours,
    }
}

fn markdown(
    o: &AblateOptions,
    rows: &[RowResult],
    orderings: &[Ordering],
    frames: usize,
) -> String {
    use std::fmt::Write as _;
    let mut md = String::from("# Ablations (Tables 1–3 of the paper) on this data\n\n");
    let _ = writeln!(
        md,
        "Data `{}` (test split, {frames} frames); {} seed(s) per row, {} epochs at batch {}; the official recipe on labels normalised on the train split, ground-truth 2D input. Errors are test MPJPE over the 29 nodes (mm), mean ± std over seeds; the paper's are on FPHA.\n",
        o.data.display(),
        o.seeds,
        o.epochs,
        o.batch
    );
    for t in 1..=3u8 {
        let _ = writeln!(md, "## {}\n", TABLE_TITLES[t as usize - 1]);
        let noise_cols: String = rows
            .iter()
            .find(|r| r.table == t)
            .map(|r| {
                r.noisy_mm
                    .iter()
                    .map(|(s, _)| format!(" σ = {s} px (mm) |"))
                    .collect()
            })
            .unwrap_or_default();
        let _ = writeln!(md, "| row | ours (mm) |{noise_cols} paper (mm) |");
        let _ = writeln!(
            md,
            "|---|---:|{}---:|",
            "---:|".repeat(noise_cols.matches('|').count())
        );
        for r in rows.iter().filter(|r| r.table == t) {
            let noisy: String = r
                .noisy_mm
                .iter()
                .map(|(_, m)| format!(" {m:.2} |"))
                .collect();
            let ours = if r.diverged.is_empty() {
                format!("{:.2} ± {:.2}", r.mean_mm, r.std_mm)
            } else {
                format!(
                    "{:.2} ± {:.2}, diverged in {} of {} seeds",
                    r.mean_mm,
                    r.std_mm,
                    r.diverged.len(),
                    r.mpjpe_mm.len()
                )
            };
            let _ = writeln!(md, "| {} | {ours} |{noisy} {:.2} |", r.name, r.paper_mm);
        }
        let ord = &orderings[t as usize - 1];
        let _ = writeln!(
            md,
            "\nOurs, best first: {}. The paper's best row is {}best here; the paper's full order {}.\n",
            ord.ours_best_first.join(" < "),
            if ord.best_holds { "also " } else { "**not** the " },
            if ord.full_order_holds {
                "holds"
            } else {
                "does **not** hold"
            }
        );
    }
    md
}

#[cfg(feature = "plots")]
fn charts(out: &Path, rows: &[RowResult], noise: &[f64]) -> Result<()> {
    use hope_eval::plots::{render, BarChart};
    render(
        &BarChart {
            title: "Ablations: test MPJPE on ground-truth 2D (mean over seeds)".into(),
            y_label: "MPJPE (mm)".into(),
            categories: rows
                .iter()
                .map(|r| format!("T{} {}", r.table, r.name))
                .collect(),
            series: vec![(
                "hope-rs".into(),
                rows.iter()
                    .map(|r| Some(r.mean_mm).filter(|m| m.is_finite()))
                    .collect(),
            )],
        },
        &out.join("ablation"),
    )?;
    let table1: Vec<&RowResult> = rows.iter().filter(|r| r.table == 1).collect();
    let mut series = vec![(
        "ground-truth 2D".to_string(),
        table1
            .iter()
            .map(|r| Some(r.mean_mm).filter(|m| m.is_finite()))
            .collect(),
    )];
    for (i, s) in noise.iter().enumerate() {
        series.push((
            format!("+ N(0, {s}²) px"),
            table1
                .iter()
                .map(|r| r.noisy_mm.get(i).map(|x| x.1))
                .collect(),
        ));
    }
    render(
        &BarChart {
            title: "Table 1 models with noisy input 2D".into(),
            y_label: "MPJPE (mm)".into(),
            categories: table1.iter().map(|r| r.name.clone()).collect(),
            series,
        },
        &out.join("robustness"),
    )?;
    Ok(())
}

#[cfg(not(feature = "plots"))]
#[allow(dead_code)]
fn charts(_: &Path, _: &[RowResult], _: &[f64]) -> Result<()> {
    Ok(())
}
