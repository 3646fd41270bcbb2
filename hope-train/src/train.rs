//! The training loop: stages, epochs, steps, validation, checkpoints and resume.
//!
//! Determinism: with the same config, seed and thread count a run ends with the same weights,
//! bit for bit, whether it ran straight through or was killed (even with SIGKILL) and resumed
//! from `last.bpk` any number of times. Everything random is a pure function of the seed and the
//! counters a checkpoint stores ([`crate::rng`]), the learning rate is a function of the epoch
//! ([`crate::schedule`]), and the optimizer's moments and step counts are saved exactly
//! ([`crate::state`]). A different thread count changes how Burn splits its reductions and so the
//! last bits of the results.

use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::Instant;

use hope_model::burn::module::{ModuleVisitor, Param};
use hope_model::burn::optim::ModuleOptimizer;
use hope_model::burn::prelude::*;
use hope_model::checkpoint::Model;

use crate::batcher::{batches, images_tensor, points_tensor, SplitData};
use crate::config::{StageConfig, TrainingConfig};
use crate::loss::{mse, TermValues, Terms};
use crate::metrics::MetricsRow;
use crate::pipeline::Prefetcher;
use crate::rng::{permutation, Purpose};
use crate::run_options::load_splits;
pub use crate::run_options::TrainOptions;
use crate::stage::Stage;
use crate::state::{self, Progress, BEST, CONFIG_FILE, LAST};
use crate::step::{descend, end_to_end_terms};
use crate::validate::{validate, Validation};
use crate::{Result, TrainError};

/// What a run did.
#[derive(Debug, Clone)]
pub struct TrainSummary {
    /// The run folder.
    pub run: PathBuf,
    /// Steps taken since the start of the run.
    pub steps: usize,
    /// Whether every stage finished (false after `halt_after_steps` or `stop_after_stages`).
    pub finished: bool,
    /// Every metrics row.
    pub metrics: Vec<MetricsRow>,
    /// The best validation MPJPE (mm) and the epoch it was reached at.
    pub best: Option<(f64, usize)>,
}

/// Runs (or, with [`TrainOptions::resume`], continues) a training run.
///
/// On CPU, call [`crate::memory::reuse_freed_memory`] at the start of `main` first (as
/// `cargo xtask` does): with glibc's defaults every step faults its freed buffers back in.
pub fn train(config: &TrainingConfig, options: &TrainOptions) -> Result<TrainSummary> {
    match options.threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
            .map_err(|e| TrainError::Config(format!("a pool of {n} threads: {e}")))?
            .install(|| Run::start(config, options)?.run()),
        None => Run::start(config, options)?.run(),
    }
}

/// A run in progress.
struct Run<'a> {
    config: &'a TrainingConfig,
    options: &'a TrainOptions,
    device: Device,
    /// `None` only while the optimizer holds it.
    model: Option<Model>,
    progress: Progress,
    optimizer: Option<hope_model::burn::optim::OptimizerRecord>,
    train: SplitData,
    val: SplitData,
}

impl<'a> Run<'a> {
    fn start(config: &'a TrainingConfig, options: &'a TrainOptions) -> Result<Self> {
        config.validate()?;
        let out = &options.out;
        let device = options.device.device()?.autodiff();
        let last = out.join(LAST);
        let (model, mut progress, optimizer) = if options.resume {
            if !last.is_file() {
                return Err(TrainError::NothingToResume(out.clone()));
            }
            let ck = state::load(&last, &device)?;
            let fields = ck.config.differences(config);
            if !fields.is_empty() {
                return Err(TrainError::ConfigChanged {
                    path: out.join(CONFIG_FILE),
                    fields,
                });
            }
            (ck.model, ck.progress, ck.optimizer)
        } else {
            if last.is_file() {
                return Err(TrainError::Config(format!(
                    "{} already holds a run: continue it with --resume, or choose another --out",
                    out.display()
                )));
            }
            // Burn's random initialisation draws from one generator per backend, shared by the
            // whole process: seeding and drawing happen under its lock, so that runs started
            // side by side (tests, sweeps) each get the weights of their own seed. A load takes
            // the lock itself (and overwrites what it drew).
            let model = match &options.init {
                Some(init) => state::load_init(init, &config.model, &device)?,
                None => {
                    let _generator = hope_model::generator::lock();
                    device.seed(config.seed);
                    let model = config.model.init(&device);
                    // Parameters are drawn lazily, on first use: draw them all now.
                    non_finite_parameters(&model);
                    model
                }
            };
            (model, Progress::default(), None)
        };
        let threads = rayon::current_num_threads();
        if options.resume && progress.threads != threads && options.verbose {
            eprintln!(
                "warning: the run used {} threads, this process has {threads}: the result will not be bit-identical to an uninterrupted run",
                progress.threads
            );
        }
        progress.threads = threads;
        hope_geom::io::write_atomic(&out.join(CONFIG_FILE), config.to_json().as_bytes())?;
        if options.verbose {
            println!(
                "config ({}):\n{}",
                out.join(CONFIG_FILE).display(),
                config.to_json()
            );
        }

        let (train, val) = load_splits(config, options)?;
        // Rows written after the checkpoint (by a run that was then killed) are dropped.
        crate::metrics::write(out, &progress.metrics)?;
        Ok(Self {
            config,
            options,
            device,
            model: Some(model),
            progress,
            optimizer,
            train,
            val,
        })
    }

    fn model(&self) -> &Model {
        self.model.as_ref().expect("held between steps")
    }

    fn summary(&self, finished: bool) -> TrainSummary {
        TrainSummary {
            run: self.options.out.clone(),
            steps: self.progress.global_step,
            finished,
            metrics: self.progress.metrics.clone(),
            best: self.progress.best,
        }
    }

    fn run(mut self) -> Result<TrainSummary> {
        let stages = self.config.stages.len();
        let end = self
            .options
            .stop_after_stages
            .map_or(stages, |n| n.min(stages));
        while self.progress.stage < end {
            let stage = &self.config.stages[self.progress.stage];
            let mut opt = stage.optimizer.init();
            if let Some(record) = self.optimizer.take() {
                opt = opt.load_record(record);
            }
            if !self.stage(stage, &mut opt)? {
                return Ok(self.summary(false));
            }
        }
        Ok(self.summary(self.progress.stage >= stages))
    }

    /// Runs the rest of the current stage; `false` when halted.
    fn stage(&mut self, sc: &StageConfig, opt: &mut ModuleOptimizer) -> Result<bool> {
        let per_epoch = self.train.frames.div_ceil(sc.batch);
        let bar = progress_bar(
            self.options.verbose,
            (sc.epochs * per_epoch) as u64,
            (self.progress.epoch * per_epoch + self.progress.step_in_epoch) as u64,
            sc.stage,
        );
        let index = self.progress.stage;
        // `end_epoch` moves the progress to the next stage after the last epoch.
        while self.progress.stage == index {
            let started = Instant::now();
            let lr = sc.schedule.lr(sc.optimizer.lr, self.progress.epoch);
            let order = permutation(
                self.train.frames,
                self.config.seed,
                self.progress.stage,
                self.progress.epoch,
            );
            let epoch_batches = batches(&order, sc.batch);
            let start = self.progress.step_in_epoch;
            let mut prefetch = match (&self.train.images, sc.stage.needs_images()) {
                (Some(images), true) => Some(Prefetcher::spawn(
                    images.clone(),
                    epoch_batches[start..].to_vec(),
                )),
                _ => None,
            };
            for (i, rows) in epoch_batches.iter().enumerate().skip(start) {
                let pixels = match prefetch.as_mut() {
                    Some(p) => Some(p.next_batch().expect("one decoded batch per batch")?),
                    None => None,
                };
                let step_lr = match sc.anneal {
                    Some(anneal) => {
                        let step = self.progress.epoch * per_epoch + i;
                        lr * anneal.factor(step, sc.epochs * per_epoch)
                    }
                    None => lr,
                };
                let values = self.step(sc, opt, step_lr, rows, pixels, i)?;
                self.progress.step_in_epoch = i + 1;
                self.progress.global_step += 1;
                self.progress.epoch_sums.add(&values, rows.len());
                bar.inc(1);
                bar.set_message(format!("loss {:.4e}", values.total));
                if self.options.halt_after_steps == Some(self.progress.global_step) {
                    bar.abandon();
                    return Ok(false);
                }
                if self
                    .options
                    .interrupt
                    .as_ref()
                    .is_some_and(|f| f.load(Ordering::SeqCst))
                {
                    bar.abandon();
                    let last = self.options.out.join(LAST);
                    state::save(&last, self.model(), Some(opt), self.config, &self.progress)?;
                    return Err(TrainError::Interrupted(last));
                }
            }
            drop(prefetch);
            self.end_epoch(sc, opt, lr, started)?;
        }
        bar.finish_and_clear();
        Ok(true)
    }

    /// One optimizer step on `rows`; returns the loss terms' values.
    fn step(
        &mut self,
        sc: &StageConfig,
        opt: &mut ModuleOptimizer,
        lr: f64,
        rows: &[usize],
        pixels: Option<Vec<f32>>,
        index: usize,
    ) -> Result<TermValues> {
        let device = &self.device;
        let gt2d = || self.train.tensor(rows, 2, device);
        let gt3d = || self.train.tensor(rows, 3, device);
        let images = pixels.map(|p| images_tensor(p, self.config.image_size, device));
        let images = || images.clone().expect("the stage's images");
        let noisy2d = || {
            let mut values = self.train.rows(rows, 2);
            self.add_noise(sc, &mut values);
            points_tensor(values, 2, device)
        };
        let terms = match (self.model(), sc.stage) {
            (Model::Lifter(m), _) => Terms {
                points3d: Some(mse(m.forward(noisy2d()), gt3d())),
                ..Default::default()
            },
            (Model::HopeNet(m), Stage::GraphUNet) => Terms {
                points3d: Some(mse(m.graphunet.forward(noisy2d()), gt3d())),
                ..Default::default()
            },
            (Model::HopeNet(m), Stage::Encoder) => Terms {
                init2d: Some(mse(m.resnet.forward(images()).0, gt2d())),
                ..Default::default()
            },
            (Model::HopeNet(m), Stage::GraphNet) => {
                // The encoder is frozen: evaluated without autodiff, BatchNorm on its running
                // statistics; its outputs enter the graph as constants.
                let (init2d, features) = m.resnet.valid().forward(images().inner());
                // The stage's noise on the encoder's 2D, as on ground-truth 2D in the Graph
                // U-Net stage: the encoder is better on the frames it was trained on than on
                // new ones (Session 20's demo: 105 px EPE on training frames, 122 px on test),
                // so its training-set output understates the error the graph part will meet.
                let init2d = if sc.noise_px > 0.0 {
                    let mut noise = vec![0.0; init2d.shape().num_elements()];
                    self.add_noise(sc, &mut noise);
                    init2d + points_tensor(noise, 2, device).inner()
                } else {
                    init2d
                };
                let refined = m
                    .graphnet
                    .forward_shared(init2d.autodiff(), features.autodiff());
                let points3d = m.graphunet.forward(refined.clone());
                Terms {
                    refined2d: Some(mse(refined, gt2d())),
                    points3d: Some(mse(points3d, gt3d())),
                    ..Default::default()
                }
            }
            (Model::HopeNet(m), Stage::EndToEnd) => end_to_end_terms(m, images(), gt2d(), gt3d()),
        };
        let (loss, values) = terms.weighted(&sc.loss);
        if let Some((term, value)) = values.non_finite() {
            let last = self.options.out.join(LAST);
            return Err(TrainError::NonFiniteLoss {
                stage: sc.stage.name().into(),
                epoch: self.progress.epoch,
                step: index + 1,
                global_step: self.progress.global_step + 1,
                term: term.into(),
                value,
                kept: last.is_file().then_some(last),
            });
        }
        let model = self.model.take().expect("held between steps");
        self.model = Some(descend(model, loss, opt, lr));
        Ok(values)
    }

    /// Adds the stage's noise, σ = `noise_px` pixels per coordinate, to 2D `values` in the
    /// labels' units (normalised ones if the config normalises); drawn from the step's own
    /// stream, so a resumed run draws the same.
    fn add_noise(&self, sc: &StageConfig, values: &mut [f32]) {
        if sc.noise_px <= 0.0 {
            return;
        }
        let px = self
            .config
            .normalization
            .as_ref()
            .map_or(1.0, |n| n.scale2d);
        let mut s = Purpose::Noise.stream(self.config.seed, &[self.progress.global_step as u64]);
        for v in values {
            *v += (sc.noise_px / px * s.normal()) as f32;
        }
    }

    /// An error if a parameter turned non-finite during the epoch (the last checkpoint is kept).
    fn check_finite(&self, sc: &StageConfig) -> Result<()> {
        let bad = non_finite_parameters(self.model());
        if bad == 0 {
            return Ok(());
        }
        let last = self.options.out.join(LAST);
        Err(TrainError::NonFiniteWeights {
            stage: sc.stage.name().into(),
            epoch: self.progress.epoch + 1,
            global_step: self.progress.global_step,
            tensors: bad,
            kept: last.is_file().then_some(last),
        })
    }

    /// The epoch's validation, when it is due (every `val_every` epochs and at a stage's end).
    fn validation(&self, sc: &StageConfig, stage_done: bool) -> Result<Validation> {
        let every = self.config.val_every;
        let due = self.val.frames > 0
            && every > 0
            && (self.progress.epoch.is_multiple_of(every) || stage_done);
        if !due {
            return Ok(Validation::default());
        }
        let (px, mm) = match &self.config.normalization {
            Some(n) => (n.scale2d, n.scale3d * self.config.mm_per_unit),
            None => (1.0, self.config.mm_per_unit),
        };
        validate(
            self.model(),
            &self.val,
            sc.stage,
            self.config.image_size,
            px,
            mm,
        )
    }

    /// Validation, metrics, `best.bpk` and `last.bpk` after an epoch, in this order (metrics
    /// row, best, then last) so that an interrupted run resumes exactly.
    fn end_epoch(
        &mut self,
        sc: &StageConfig,
        opt: &ModuleOptimizer,
        lr: f64,
        started: Instant,
    ) -> Result<()> {
        self.check_finite(sc)?;
        let p = &mut self.progress;
        p.epoch += 1;
        p.step_in_epoch = 0;
        p.global_epoch += 1;
        let stage_done = p.epoch == sc.epochs;
        let validation = self.validation(sc, stage_done)?;
        let p = &mut self.progress;
        let sums = std::mem::take(&mut p.epoch_sums);
        let row = MetricsRow {
            epoch: p.global_epoch,
            stage: sc.stage.name().into(),
            stage_epoch: p.epoch,
            step: p.global_step,
            lr,
            loss: sums.mean(sums.total),
            loss_init2d: sums.init2d.map(|v| sums.mean(v)),
            loss_2d: sums.refined2d.map(|v| sums.mean(v)),
            loss_3d: sums.points3d.map(|v| sums.mean(v)),
            val_init2d_px: validation.init2d_px,
            val_2d_px: validation.refined2d_px,
            val_mpjpe_mm: validation.mpjpe_mm,
            seconds: started.elapsed().as_secs_f64(),
        };
        if self.options.verbose {
            print_row(&row);
        }
        p.metrics.push(row);
        // A stage that measures the MPJPE on another input path (ground-truth 2D vs images)
        // starts a new comparison: best.bpk ends as the best model of the last such path.
        let improved = match (validation.mpjpe_mm, p.best) {
            (Some(_), None) => true,
            (Some(_), Some(_)) if p.best_full_path != validation.full_path => true,
            (Some(m), Some((best, _))) => m < best,
            (None, _) => false,
        };
        if improved {
            p.best = validation.mpjpe_mm.map(|m| (m, p.global_epoch));
            p.best_full_path = validation.full_path;
        }
        if stage_done {
            p.stage += 1;
            p.epoch = 0;
        }
        self.save_checkpoints(opt, improved, stage_done)
    }

    /// `best.bpk` when the epoch improved, `last.bpk` (with the optimizer inside a stage) every
    /// `checkpoint_every` epochs and at a stage's end, the numbered copies, `metrics.csv`.
    fn save_checkpoints(
        &self,
        opt: &ModuleOptimizer,
        improved: bool,
        stage_done: bool,
    ) -> Result<()> {
        let out = &self.options.out;
        if improved {
            state::save(
                &out.join(BEST),
                self.model(),
                None,
                self.config,
                &self.progress,
            )?;
        }
        if stage_done
            || self
                .progress
                .epoch
                .is_multiple_of(self.config.checkpoint_every)
        {
            let optimizer = (!stage_done).then_some(opt);
            let last = out.join(LAST);
            state::save(&last, self.model(), optimizer, self.config, &self.progress)?;
            if self.config.keep > 0 {
                keep_numbered(out, &last, self.progress.global_step, self.config.keep)?;
            }
        }
        crate::metrics::write(out, &self.progress.metrics)?;
        Ok(())
    }
}

/// Parameter tensors of `model` holding a NaN or an infinity.
pub fn non_finite_parameters(model: &Model) -> usize {
    struct Check(usize);
    impl ModuleVisitor for Check {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if !param.val().is_finite().all().into_scalar::<bool>() {
                self.0 += 1;
            }
        }
    }
    let mut check = Check(0);
    model.visit(&mut check);
    check.0
}

/// Copies `last` to `checkpoint-<step>.bpk` and deletes all but the newest `keep` of those.
fn keep_numbered(out: &Path, last: &Path, step: usize, keep: usize) -> Result<()> {
    let numbered = out.join(format!("checkpoint-{step:09}.bpk"));
    hope_geom::io::write_atomic(
        &numbered,
        &std::fs::read(last).map_err(TrainError::io(last))?,
    )?;
    let mut all: Vec<PathBuf> = std::fs::read_dir(out)
        .map_err(TrainError::io(out))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("checkpoint-") && n.ends_with(".bpk"))
        })
        .collect();
    all.sort();
    for old in &all[..all.len().saturating_sub(keep)] {
        std::fs::remove_file(old).map_err(TrainError::io(old))?;
    }
    Ok(())
}

fn progress_bar(visible: bool, len: u64, pos: u64, stage: Stage) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    if !visible {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
        return bar;
    }
    if let Ok(style) = indicatif::ProgressStyle::with_template(&format!(
        "{:<10} {{bar:30}} {{pos}}/{{len}} steps {{msg}} ETA {{eta}}",
        stage.name()
    )) {
        bar.set_style(style);
    }
    bar.set_position(pos);
    bar
}

fn print_row(r: &MetricsRow) {
    let opt = |name: &str, v: Option<f64>, unit: &str| {
        v.map(|v| format!("  {name} {v:.3}{unit}"))
            .unwrap_or_default()
    };
    println!(
        "epoch {:>4} ({} {:>4}) step {:>6} lr {:.2e} loss {:.4e}{}{}{} {:.1}s",
        r.epoch,
        r.stage,
        r.stage_epoch,
        r.step,
        r.lr,
        r.loss,
        opt("val init2D", r.val_init2d_px, " px"),
        opt("val 2D", r.val_2d_px, " px"),
        opt("val MPJPE", r.val_mpjpe_mm, " mm"),
        r.seconds
    );
}
