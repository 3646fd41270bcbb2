//! [`TrainingConfig`]: everything a run depends on, with the `official` and `paper` presets
//! ([`Preset`](crate::Preset), in `preset.rs`).

use std::path::Path;

use hope_data::frame::JpegDecode;
use hope_model::burn::optim::decay::WeightDecayConfig;
use hope_model::burn::optim::{AdamConfig, ModuleOptimizer};
use hope_model::burn::prelude::*;
use hope_model::checkpoint::ModelConfig;
use hope_model::graph_unet::GraphUNetConfig;
use hope_model::hopenet::HopeNetConfig;
use hope_model::lifter::LifterConfig;
use hope_model::mlp::FullyConnectedConfig;
use hope_model::resnet::ResNetDepth;

use crate::fused_adam::FusedAdam;
use crate::normalization::Normalization;
use crate::schedule::{Anneal, StepLr};
use crate::stage::Stage;
use crate::{Result, TrainError};

/// The image side HOPE-Net is trained at by the official code and the paper (`Resize((224, 224))`).
pub const DEFAULT_IMAGE_SIZE: usize = 224;

/// Adam's hyper-parameters (PyTorch's names and meaning).
#[derive(Config, Debug, PartialEq)]
pub struct AdamSettings {
    /// Initial learning rate.
    pub lr: f64,
    /// First-moment decay.
    #[config(default = 0.9)]
    pub beta_1: f32,
    /// Second-moment decay.
    #[config(default = 0.999)]
    pub beta_2: f32,
    /// Added to the denominator. PyTorch's default, 1e-8 (Burn's own default is 1e-5).
    #[config(default = 1e-8)]
    pub epsilon: f32,
    /// L2 penalty added to the gradient (PyTorch's `Adam(weight_decay=…)`), 0 for none.
    #[config(default = 0.0)]
    pub weight_decay: f32,
}

impl AdamSettings {
    /// The optimizer hope-train runs: Burn's Adam with these settings, fused
    /// ([`FusedAdam`]: the same values bit for bit, one pass per parameter, large ones split
    /// over the threads).
    pub fn init(&self) -> ModuleOptimizer {
        FusedAdam::new(self.beta_1, self.beta_2, self.epsilon, self.weight_decay).init()
    }

    /// Burn's Adam with these settings.
    pub fn adam(&self) -> AdamConfig {
        let config = AdamConfig::new()
            .with_beta_1(self.beta_1)
            .with_beta_2(self.beta_2)
            .with_epsilon(self.epsilon);
        if self.weight_decay > 0.0 {
            config.with_weight_decay(Some(WeightDecayConfig::new(self.weight_decay)))
        } else {
            config
        }
    }
}

/// Weights of the three loss terms (each an MSE): `init2d · L_init2D + refined2d · L_2D +
/// points3d · L_3D`.
#[derive(Config, Debug, PartialEq)]
pub struct LossWeights {
    /// The encoder's initial 2D (the paper's α).
    pub init2d: f64,
    /// GraphNet's refined 2D (the paper's β).
    pub refined2d: f64,
    /// The 3D output.
    pub points3d: f64,
}

/// One stage of a run.
#[derive(Config, Debug, PartialEq)]
pub struct StageConfig {
    /// What it trains.
    pub stage: Stage,
    /// Epochs (passes over the training split).
    pub epochs: usize,
    /// Frames per step (the last batch of an epoch may be smaller, as PyTorch's `DataLoader`).
    pub batch: usize,
    /// The optimizer (a fresh Adam at the start of each stage).
    pub optimizer: AdamSettings,
    /// The learning-rate schedule, stepped once per epoch.
    pub schedule: StepLr,
    /// A per-step factor on the scheduled rate through the stage (`None`: the rate is constant
    /// within an epoch, as PyTorch's `StepLR` per epoch).
    #[config(default = "None")]
    pub anneal: Option<Anneal>,
    /// Loss weights (terms the stage does not produce are ignored).
    pub loss: LossWeights,
    /// σ of the Gaussian noise added to the 2D the stage lifts, in pixels per coordinate (0 for
    /// none): the ground-truth 2D in the Graph U-Net stage, the frozen encoder's 2D in the graph
    /// part stage. The encoder and end-to-end stages take images only and refuse it.
    #[config(default = 0.0)]
    pub noise_px: f64,
}

/// Everything a run depends on. Printed at start and written as `RUN/config.json`; a resumed run
/// must have the same.
#[derive(Config, Debug)]
pub struct TrainingConfig {
    /// Where the values come from: `official`, `paper`, or a file name.
    pub preset: String,
    /// The network.
    pub model: ModelConfig,
    /// The stages, run in order.
    pub stages: Vec<StageConfig>,
    /// Side of the square network input in pixels (ResNet's adaptive pooling accepts any).
    #[config(default = 224)]
    pub image_size: usize,
    /// JPEG frames decoded downscaled in the DCT domain first (1/2, 1/4 or 1/8 of each side,
    /// the smallest still at least `image_size`: Pillow's `draft`), then resized as usual:
    /// faster on large frames, but **not** the official preprocessing (its pixels differ).
    #[config(default = false)]
    pub jpeg_draft: bool,
    /// Seeds the initial weights, the data order and the noise.
    #[config(default = 2020)]
    pub seed: u64,
    /// Validate every this many epochs (and after each stage's last epoch); 0 for never.
    #[config(default = 1)]
    pub val_every: usize,
    /// Write `last.bpk` every this many epochs (and after each stage's last epoch).
    #[config(default = 1)]
    pub checkpoint_every: usize,
    /// Numbered checkpoints (`checkpoint-<step>.bpk`) kept beside `last.bpk`; 0 for none.
    #[config(default = 0)]
    pub keep: usize,
    /// Millimetres per unit of the 3D labels, for validation MPJPE in mm (1 for FPHA, 1000 for
    /// HO-3D and ObMan, whose labels are metres).
    #[config(default = 1.0)]
    pub mm_per_unit: f64,
    /// Labels normalised with these training-split statistics (see [`crate::normalization`]);
    /// `None` (both presets): raw pixels and label units, as the official code.
    #[config(default = "None")]
    pub normalization: Option<Normalization>,
}

/// `--model`: which network.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelKind {
    /// The full cascade (images in).
    HopeNet,
    /// The Adaptive Graph U-Net (2D in).
    GraphUNet,
    /// The stand-alone GraphNet, 2D → 3D (Table 1's adaptive graph convolution).
    GraphNet,
    /// Three fully connected layers (Table 1's baseline).
    FullyConnected,
}

impl std::str::FromStr for ModelKind {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "hopenet" => Ok(Self::HopeNet),
            "graphunet" => Ok(Self::GraphUNet),
            "graphnet" => Ok(Self::GraphNet),
            "fully-connected" => Ok(Self::FullyConnected),
            _ => Err(format!(
                "unknown model '{s}': expected hopenet, graphunet, graphnet or fully-connected"
            )),
        }
    }
}

impl ModelKind {
    /// The network's config (`encoder` matters for HOPE-Net only).
    pub fn config(&self, encoder: ResNetDepth) -> ModelConfig {
        match self {
            Self::HopeNet => ModelConfig::HopeNet(HopeNetConfig::with_depth(encoder)),
            Self::GraphUNet => ModelConfig::Lifter(LifterConfig::GraphUNet(GraphUNetConfig::new())),
            Self::GraphNet => ModelConfig::graph_net(),
            Self::FullyConnected => {
                ModelConfig::Lifter(LifterConfig::FullyConnected(FullyConnectedConfig::new()))
            }
        }
    }
}

/// Parses `resnet10`, `resnet18` or `resnet50`.
pub fn parse_encoder(s: &str) -> std::result::Result<ResNetDepth, String> {
    [
        ResNetDepth::ResNet10,
        ResNetDepth::ResNet18,
        ResNetDepth::ResNet50,
    ]
    .into_iter()
    .find(|d| d.name() == s)
    .ok_or_else(|| format!("unknown encoder '{s}': expected resnet10, resnet18 or resnet50"))
}

/// Command-line changes to a config (`None` keeps the config's value).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// Epochs of every stage.
    pub epochs: Option<usize>,
    /// Batch of every stage.
    pub batch: Option<usize>,
    /// Initial learning rate of every stage.
    pub lr: Option<f64>,
    /// Image side.
    pub image_size: Option<usize>,
    /// DCT-domain downscaled JPEG decoding.
    pub jpeg_draft: Option<bool>,
    /// Seed.
    pub seed: Option<u64>,
    /// Validation cadence (epochs).
    pub val_every: Option<usize>,
    /// Checkpoint cadence (epochs).
    pub checkpoint_every: Option<usize>,
    /// Numbered checkpoints kept.
    pub keep: Option<usize>,
    /// Millimetres per label unit.
    pub mm_per_unit: Option<f64>,
}

impl Overrides {
    /// Whether nothing is overridden.
    pub fn is_empty(&self) -> bool {
        self == &Self::default()
    }
}

impl TrainingConfig {
    /// Reads a config from JSON (`--config FILE.json`).
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(TrainError::io(path))?;
        let config: Self = serde_json::from_str(&text)
            .map_err(|e| TrainError::Config(format!("{}: {e}", path.display())))?;
        config.validate()?;
        Ok(config)
    }

    /// The config as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a config serialises")
    }

    /// How the run decodes JPEG frames ([`Self::jpeg_draft`]).
    pub fn jpeg_decode(&self) -> JpegDecode {
        if self.jpeg_draft {
            JpegDecode::Draft
        } else {
            JpegDecode::Exact
        }
    }

    /// Applies command-line overrides.
    pub fn with_overrides(mut self, o: &Overrides) -> Result<Self> {
        for s in &mut self.stages {
            if let Some(e) = o.epochs {
                s.epochs = e;
            }
            if let Some(b) = o.batch {
                s.batch = b;
            }
            if let Some(lr) = o.lr {
                s.optimizer.lr = lr;
            }
        }
        macro_rules! set {
            ($($field:ident),*) => { $(if let Some(v) = o.$field { self.$field = v; })* };
        }
        set!(
            image_size,
            jpeg_draft,
            seed,
            val_every,
            checkpoint_every,
            keep,
            mm_per_unit
        );
        self.validate()?;
        Ok(self)
    }

    /// Checks that the config can run: at least one stage, non-zero batches and sizes, and
    /// stages that exist for the model.
    pub fn validate(&self) -> Result<()> {
        let fail = |m: String| Err(TrainError::Config(m));
        if self.stages.is_empty() {
            return fail("no stage".into());
        }
        if self.image_size < 16 {
            return fail(format!(
                "image_size {} is too small (≥ 16 px)",
                self.image_size
            ));
        }
        if self.checkpoint_every == 0 {
            return fail("checkpoint_every must be ≥ 1".into());
        }
        if !(self.mm_per_unit > 0.0) {
            return fail(format!("mm_per_unit must be > 0, got {}", self.mm_per_unit));
        }
        for (i, s) in self.stages.iter().enumerate() {
            if s.batch == 0 {
                return fail(format!("stage {i} ({}): batch 0", s.stage.name()));
            }
            if !(s.optimizer.lr > 0.0) || s.schedule.step_size == 0 {
                return fail(format!(
                    "stage {i} ({}): learning rate {} and step size {} must be > 0",
                    s.stage.name(),
                    s.optimizer.lr,
                    s.schedule.step_size
                ));
            }
            if !(s.noise_px >= 0.0 && s.noise_px.is_finite()) {
                return fail(format!(
                    "stage {i} ({}): noise_px must be a finite σ ≥ 0, got {}",
                    s.stage.name(),
                    s.noise_px
                ));
            }
            if s.noise_px != 0.0 && !matches!(s.stage, Stage::GraphUNet | Stage::GraphNet) {
                return fail(format!(
                    "stage {i} ({}): noise_px {} is noise on the 2D that a graphunet or graphnet stage lifts; this stage takes images only (set it to 0)",
                    s.stage.name(),
                    s.noise_px
                ));
            }
            if matches!(self.model, ModelConfig::Lifter(_)) && s.stage != Stage::GraphUNet {
                return fail(format!(
                    "stage {i} ({}): a {} takes 2D keypoints; its only stage is graphunet (2D → 3D on ground-truth 2D)",
                    s.stage.name(),
                    self.model.describe()
                ));
            }
        }
        Ok(())
    }

    /// Whether any stage needs images.
    pub fn needs_images(&self) -> bool {
        self.stages.iter().any(|s| s.stage.needs_images())
    }

    /// Fields that differ from `other`, one line each (`path: self → other`).
    pub fn differences(&self, other: &TrainingConfig) -> Vec<String> {
        let a = serde_json::to_value(self).expect("serialises");
        let b = serde_json::to_value(other).expect("serialises");
        let mut out = Vec::new();
        diff_json("", &a, &b, &mut out);
        out
    }
}

fn diff_json(path: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<String>) {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            for k in keys {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                diff_json(
                    &p,
                    x.get(k).unwrap_or(&Value::Null),
                    y.get(k).unwrap_or(&Value::Null),
                    out,
                );
            }
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
            for (i, (u, v)) in x.iter().zip(y).enumerate() {
                diff_json(&format!("{path}[{i}]"), u, v, out);
            }
        }
        _ if a != b => out.push(format!("  {path}: {a} → {b}")),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preset::Preset;
    use crate::stage::StageSelection;

    #[test]
    fn config_json_round_trips_and_differences_are_listed() {
        let config = Preset::Paper
            .config(
                ModelKind::HopeNet.config(ResNetDepth::ResNet10),
                StageSelection::All,
            )
            .unwrap();
        let back: TrainingConfig = serde_json::from_str(&config.to_json()).unwrap();
        assert_eq!(back.to_json(), config.to_json());
        assert!(config.differences(&back).is_empty());

        let changed = back
            .with_overrides(&Overrides {
                batch: Some(8),
                seed: Some(7),
                ..Default::default()
            })
            .unwrap();
        let diff = config.differences(&changed);
        assert!(
            diff.iter().any(|l| l.contains("stages[0].batch: 64 → 8")),
            "{diff:?}"
        );
        assert!(
            diff.iter().any(|l| l.contains("seed: 2020 → 7")),
            "{diff:?}"
        );
        assert_eq!(diff.len(), 5, "{diff:?}");
    }

    #[test]
    fn lifters_train_only_the_graph_unet_stage() {
        let err = Preset::Official
            .config(
                ModelKind::GraphUNet.config(ResNetDepth::ResNet10),
                StageSelection::One(Stage::Encoder),
            )
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("graphunet") && err.contains("encoder"),
            "{err}"
        );
        let lift = Preset::Paper
            .config(
                ModelKind::FullyConnected.config(ResNetDepth::ResNet10),
                StageSelection::All,
            )
            .unwrap();
        assert_eq!(lift.stages[0].stage, Stage::GraphUNet);
        assert_eq!(lift.stages[0].noise_px, 10.0);
        let zero = Overrides {
            batch: Some(0),
            ..Default::default()
        };
        assert!(lift.with_overrides(&zero).is_err());
    }

    #[test]
    fn noise_is_refused_where_no_2d_is_lifted() {
        let mut config = Preset::Paper
            .config(
                ModelKind::HopeNet.config(ResNetDepth::ResNet10),
                StageSelection::All,
            )
            .unwrap();
        let graphnet = config
            .stages
            .iter()
            .position(|s| s.stage == Stage::GraphNet)
            .unwrap();
        config.stages[graphnet].noise_px = 30.0;
        config.validate().unwrap();
        for (stage, sigma) in [(Stage::Encoder, 5.0), (Stage::EndToEnd, 5.0)] {
            let mut bad = config.clone();
            let i = bad.stages.iter().position(|s| s.stage == stage).unwrap();
            bad.stages[i].noise_px = sigma;
            let err = bad.validate().unwrap_err().to_string();
            assert!(
                err.contains(stage.name()) && err.contains("noise_px 5"),
                "{err}"
            );
        }
        for sigma in [-1.0, f64::NAN] {
            let mut bad = config.clone();
            bad.stages[graphnet].noise_px = sigma;
            let err = bad.validate().unwrap_err().to_string();
            assert!(err.contains("finite σ ≥ 0"), "{err}");
        }
    }
}
