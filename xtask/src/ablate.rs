//! `cargo xtask ablate --data DIR --out DIR [--seeds 3] [--epochs N]`: the paper's Tables 1–3
//! on a HOPE `.npy` folder ([`hope_train::ablate::ablate`]).

use std::path::PathBuf;

use hope_train::ablate::{ablate, AblateOptions, TABLE_TITLES};

/// The flags of `ablate`.
#[derive(clap::Args, Debug, Clone)]
pub struct AblateArgs {
    /// HOPE `.npy` folder with train, val and test splits (what `prepare` writes).
    #[arg(long)]
    pub data: PathBuf,
    /// Output folder (ablation.md, ablation.json, ablation.png/svg, robustness.png/svg, runs/).
    #[arg(long)]
    pub out: PathBuf,
    /// Seeds per row.
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// Epochs of every run (the same budget for every row).
    #[arg(long, default_value_t = 30)]
    pub epochs: usize,
    /// Frames per step.
    #[arg(long, default_value_t = 64)]
    pub batch: usize,
    /// σ values (px) of the robustness experiment for Table 1's rows.
    #[arg(long, value_delimiter = ',', default_value = "20,50")]
    pub noise: Vec<f64>,
    /// Millimetres per unit of the 3D labels (1000 for HO-3D / ObMan).
    #[arg(long, default_value_t = 1.0)]
    pub mm_per_unit: f64,
}

/// Runs `ablate` and prints each table's verdict.
pub fn run(a: &AblateArgs) -> anyhow::Result<()> {
    let report = ablate(&AblateOptions {
        data: a.data.clone(),
        out: a.out.clone(),
        seeds: a.seeds,
        epochs: a.epochs,
        batch: a.batch,
        noise: a.noise.clone(),
        mm_per_unit: a.mm_per_unit,
        verbose: true,
    })?;
    for row in &report.rows {
        println!(
            "table {} {:<28} {:9.2} ± {:6.2} mm   (paper {:.2})",
            row.table, row.name, row.mean_mm, row.std_mm, row.paper_mm
        );
    }
    for o in &report.orderings {
        let t = usize::from(o.table);
        println!(
            "{}: the paper's best row {}; its full order {}",
            TABLE_TITLES[t.clamp(1, 3) - 1],
            if o.best_holds {
                "is best here too"
            } else {
                "is NOT best here"
            },
            if o.full_order_holds {
                "holds"
            } else {
                "does not hold"
            }
        );
    }
    println!("ablate: {}", a.out.join("ablation.md").display());
    Ok(())
}
