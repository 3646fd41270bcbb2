//! `cargo xtask bench fpha [--frames N] [--official make_data.py]`: annotation export on a
//! generated FPHA-like tree (216 sequences), ours against the official script in the same run.
//! `bench pickle`: meta pickles against CPython. `bench model [--hope DIR --python PY]`:
//! HOPE-Net's image path against PyTorch eager ([`hope_train::speed::side_by_side`]).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use hope_data::fpha::synth::{write_tree, SynthConfig};
use hope_data::fpha::{prepare, Index, PrepareOptions};
use hope_data::Export;
use hope_geom::ObbMethod;

/// Flags of `bench fpha`.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// Frames per sequence (93 gives ~20,000 frames over 216 sequences).
    #[arg(long, default_value_t = 93)]
    pub frames: u32,
    /// The official `datasets/fhad/make_data.py` to time on the same tree (needs python3 with
    /// numpy and trimesh).
    #[arg(long)]
    pub official: Option<PathBuf>,
    /// Working folder.
    #[arg(long, default_value = "target/hope-bench")]
    pub out: PathBuf,
}

pub fn run(a: &BenchArgs) -> anyhow::Result<()> {
    let tree = a.out.join("tree");
    let _ = std::fs::remove_dir_all(&a.out);
    let config = SynthConfig::fpha_like(a.frames);
    let report = write_tree(&tree, &config)?;
    println!(
        "tree: {} frames in 216 sequences ({})",
        report.frames,
        tree.display()
    );
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let start = Instant::now();
        let index = Index::build(&tree)?;
        let prepared = prepare(
            &index,
            &PrepareOptions {
                obb: ObbMethod::MinVolume,
                ..Default::default()
            },
            |_| {},
        )?;
        prepared.write_npy(&a.out.join("ours"))?;
        best = best.min(start.elapsed().as_secs_f64());
    }
    let ours = report.frames as f64 / best;
    println!("hope-rs prepare (--obb min-volume, best of 5): {best:.3} s = {ours:.0} frames/s");
    if let Some(script) = &a.official {
        let official = time_official(script, &tree, &a.out.join("official"))?;
        let rate = report.frames as f64 / official;
        println!("official make_data.py: {official:.3} s = {rate:.0} frames/s");
        println!("ratio: {:.1}× faster", ours / rate);
    }
    Ok(())
}

fn time_official(script: &Path, tree: &Path, work: &Path) -> anyhow::Result<f64> {
    let source =
        std::fs::read_to_string(script).with_context(|| format!("reading {}", script.display()))?;
    let root = std::fs::canonicalize(tree)?;
    let lines: Vec<&str> = source
        .lines()
        .filter(|l| l.trim_start().starts_with("root = "))
        .collect();
    if lines.len() != 1 {
        bail!(
            "{}: expected one `root = …` line to point at the tree, found {}",
            script.display(),
            lines.len()
        );
    }
    let patched = source.replace(
        lines[0],
        &format!("root = {:?}", root.display().to_string()),
    );
    std::fs::create_dir_all(work)?;
    std::fs::write(work.join("make_data.py"), patched)?;
    let start = Instant::now();
    let status = std::process::Command::new("python3")
        .arg("make_data.py")
        .current_dir(work)
        .stdout(std::process::Stdio::null())
        .status()
        .context("running python3")?;
    let elapsed = start.elapsed().as_secs_f64();
    if !status.success() {
        bail!("the official script failed ({status})");
    }
    Ok(elapsed)
}

/// Flags of `bench dexycb`.
#[derive(clap::Args, Debug, Clone)]
pub struct DexycbBenchArgs {
    /// Frames per sequence and camera (13 gives 104,000 frames over the 10 subjects).
    #[arg(long, default_value_t = 13)]
    pub frames: u32,
    /// A checkout of the official toolkit (github NVlabs/dex-ycb-toolkit) whose reading path
    /// the Python loop (`hope-data/bench/dexycb_loop.py`) times on the same tree.
    #[arg(long)]
    pub toolkit: Option<PathBuf>,
    /// The Python with numpy and PyYAML for the loop.
    #[arg(long, default_value = "python3")]
    pub python: PathBuf,
    /// Working folder (the tree is kept there and reused while its frame count is the same).
    #[arg(long, default_value = "target/hope-bench-dexycb")]
    pub out: PathBuf,
}

/// The `peak memory: N MB` line `prepare dexycb` prints, read from its output.
fn peak_mb(stdout: &str) -> Option<f64> {
    stdout.lines().find_map(|l| {
        l.strip_prefix("peak memory: ")?
            .strip_suffix(" MB")?
            .parse()
            .ok()
    })
}

/// `bench dexycb`: `prepare dexycb --split s0 --obb aabb` (a child process, for its peak
/// memory) on a generated tree of all ten subjects, then the Python loop on the toolkit's
/// reading path over the same tree, alternating, best of each.
pub fn run_dexycb(a: &DexycbBenchArgs) -> anyhow::Result<()> {
    use hope_data::dexycb::{write_tree, SynthConfig};
    let tree = a.out.join("tree");
    let stamp = a.out.join("tree-frames.txt");
    let frames_per = a.frames.to_string();
    if std::fs::read_to_string(&stamp).ok().as_deref() != Some(frames_per.as_str()) {
        let _ = std::fs::remove_dir_all(&a.out);
        let start = Instant::now();
        let config = SynthConfig {
            frames: a.frames,
            ..SynthConfig::tiny()
        };
        let r = write_tree(&tree, &config)?;
        hope_data::npy::write_atomic(&stamp, frames_per.as_bytes())?;
        println!(
            "tree: {} frames in {} sequences, written in {:.1} s ({})",
            r.frames,
            r.sequences,
            start.elapsed().as_secs_f64(),
            tree.display()
        );
    }
    let frames = 10 * 100 * 8 * a.frames as usize;
    let exe = std::env::current_exe()?;
    let (mut ours, mut python) = (f64::INFINITY, f64::INFINITY);
    let mut peak = None;
    let rounds = if a.toolkit.is_some() { 3 } else { 1 };
    for _ in 0..rounds {
        let start = Instant::now();
        let run = std::process::Command::new(&exe)
            .args([
                "prepare", "dexycb", "--split", "s0", "--obb", "aabb", "--root",
            ])
            .arg(&tree)
            .arg("--out")
            .arg(a.out.join("ours"))
            .output()
            .context("running prepare dexycb")?;
        ours = ours.min(start.elapsed().as_secs_f64());
        let stdout = String::from_utf8_lossy(&run.stdout);
        if !run.status.success() {
            bail!(
                "prepare dexycb failed: {}",
                String::from_utf8_lossy(&run.stderr)
            );
        }
        peak = peak_mb(&stdout).or(peak);
        if let Some(toolkit) = &a.toolkit {
            let script =
                Path::new(env!("CARGO_MANIFEST_DIR")).join("../hope-data/bench/dexycb_loop.py");
            let start = Instant::now();
            let status = std::process::Command::new(&a.python)
                .arg(script)
                .arg("--toolkit")
                .arg(toolkit)
                .arg("--tree")
                .arg(&tree)
                .arg("--out")
                .arg(a.out.join("python"))
                .stdout(std::process::Stdio::null())
                .status()
                .context("running the Python loop")?;
            python = python.min(start.elapsed().as_secs_f64());
            if !status.success() {
                bail!("the Python loop failed ({status})");
            }
        }
    }
    let rate = frames as f64 / ours;
    println!("hope-rs prepare dexycb (best of {rounds}): {ours:.2} s = {rate:.0} frames/s");
    if let Some(mb) = peak {
        println!("prepare's peak memory: {mb:.0} MB");
    }
    if a.toolkit.is_some() {
        let py = frames as f64 / python;
        println!("python loop on the toolkit's reading path: {python:.2} s = {py:.0} frames/s");
        println!("ratio: {:.1}× faster", rate / py);
    }
    Ok(())
}

/// Flags of `bench pickle`.
#[derive(clap::Args, Debug, Clone)]
pub struct PickleBenchArgs {
    /// Meta pickles to decode.
    #[arg(long, default_value_t = 10_000)]
    pub files: usize,
    /// Working folder.
    #[arg(long, default_value = "target/hope-bench-pickle")]
    pub out: PathBuf,
}

/// Decodes HO-3D-sized meta pickles from memory — the numpy-written HO-3D fixture and our
/// synthetic metas — ours against CPython's `pickle.loads` (with numpy) on the same bytes in the
/// same run.
pub fn run_pickle(a: &PickleBenchArgs) -> anyhow::Result<()> {
    use hope_data::ho3d::synth::{write_tree, SynthConfig};
    let _ = std::fs::remove_dir_all(&a.out);
    write_tree(
        &a.out,
        &SynthConfig {
            frames: 1,
            quirks: false,
            ..SynthConfig::tiny()
        },
    )?;
    let sets = [
        (
            "numpy-written HO-3D meta",
            PathBuf::from("hope-data/tests/fixtures/pickle/ho3d_meta_np1_p2.pkl"),
        ),
        (
            "synthetic HO-3D meta",
            a.out.join("train/ABF10/meta/0000.pkl"),
        ),
    ];
    for (what, path) in sets {
        let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let start = Instant::now();
            for _ in 0..a.files {
                std::hint::black_box(hope_data::pickle::from_slice(std::hint::black_box(&bytes))?);
            }
            best = best.min(start.elapsed().as_secs_f64());
        }
        let ours = a.files as f64 / best;
        println!(
            "{what} ({} B) × {}: hope-rs {ours:.0} files/s (one core, best of 5)",
            bytes.len(),
            a.files
        );
        let script = format!(
            "import pickle, time\nb=open({:?},'rb').read()\nbest=1e9\nfor _ in range(5):\n    t=time.perf_counter()\n    for i in range({}): pickle.loads(b)\n    best=min(best, time.perf_counter()-t)\nprint({}/best)\n",
            path.display().to_string(),
            a.files,
            a.files
        );
        match std::process::Command::new("python3")
            .args(["-c", &script])
            .output()
        {
            Ok(o) if o.status.success() => {
                let rate: f64 = String::from_utf8_lossy(&o.stdout)
                    .trim()
                    .parse()
                    .context("python's output")?;
                println!(
                    "  CPython pickle.loads (with numpy): {rate:.0} files/s — ratio {:.1}×",
                    ours / rate
                );
            }
            Ok(o) => println!(
                "  CPython baseline unavailable: {}",
                String::from_utf8_lossy(&o.stderr)
                    .lines()
                    .last()
                    .unwrap_or("")
            ),
            Err(e) => println!("  CPython baseline unavailable: {e}"),
        }
    }
    Ok(())
}

/// Flags of `bench model`.
#[derive(clap::Args, Debug, Clone)]
pub struct ModelBenchArgs {
    /// A checkout of the official HOPE code: also time PyTorch eager on the same shapes.
    #[arg(long)]
    pub hope: Option<PathBuf>,
    /// The Python with torch and torchvision that runs the PyTorch column.
    #[arg(long, default_value = "python3")]
    pub python: PathBuf,
    /// Three repetitions instead of ten.
    #[arg(long)]
    pub quick: bool,
    /// Rounds of (our rows, PyTorch's); the table gives each number's median over them.
    #[arg(long, default_value_t = hope_train::speed::DEFAULT_ROUNDS)]
    pub rounds: usize,
    /// Working folder; the table is also written there (`speed.md`, `speed.json`).
    #[arg(long, default_value = "target/hope-bench-model")]
    pub out: PathBuf,
    /// JPEGs for the pipeline rows: the first 16 under this folder (recursively, e.g. a
    /// tree's `Video_files`) instead of generated textured 1920×1080 frames.
    #[arg(long)]
    pub frames: Option<PathBuf>,
}

/// Prints the side-by-side table (and writes it to `OUT/speed.md` and `OUT/speed.json`).
pub fn run_model(a: &ModelBenchArgs) -> anyhow::Result<()> {
    let table = hope_train::speed::side_by_side(
        &hope_train::speed::SpeedOptions {
            hope: a.hope.clone(),
            python: a.python.clone(),
            work: a.out.clone(),
            quick: a.quick,
            rounds: a.rounds,
            frames: a.frames.clone(),
        },
        |row| eprintln!("timing {row} …"),
    )?;
    let versions = table
        .pytorch_versions
        .as_deref()
        .map_or("no PyTorch column (give --hope)".into(), |v| {
            format!("PyTorch eager: {v}")
        });
    let text = format!(
        "{} threads on each side; {versions}; medians of {} rounds\n\n{}",
        table.threads,
        table.rounds,
        table.markdown()
    );
    println!("{text}");
    hope_data::npy::write_atomic(&a.out.join("speed.md"), text.as_bytes())?;
    hope_data::npy::write_atomic(
        &a.out.join("speed.json"),
        serde_json::to_string_pretty(&table)?.as_bytes(),
    )?;
    Ok(())
}
