//! [`Preset`]: the `official` and `paper` training recipes, value for value, and `demo`, the
//! short recipe `cargo xtask demo` trains HOPE-Net with (its measurements: [`crate::demo`]).
//!
//! Sources cited: the paper (`shared/paper/hope-net.tex`, Section 4) and the official repository
//! `bardiadoosti/HOPE` (`HOPE.py`, `Graph.py`, `run_train.sh`, `utils/options.py`); see
//! `shared/docs/training.md`.

use hope_model::checkpoint::ModelConfig;
use hope_model::resnet::ResNetDepth;

use crate::config::{AdamSettings, LossWeights, StageConfig, TrainingConfig};
use crate::demo;
use crate::schedule::{Anneal, StepLr};
use crate::stage::{Stage, StageSelection};
use crate::Result;

/// The presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// What the released code runs.
    Official,
    /// Section 4 of the paper.
    Paper,
    /// `cargo xtask demo`'s HOPE-Net recipe: the Graph U-Net alone on noisy ground-truth 2D,
    /// then the whole cascade end to end from an untrained encoder at a small image size, on
    /// labels normalised on the training split ([`Preset::normalizes`]).
    Demo,
    /// [`Preset::Demo`] cut to a few hundred steps (`cargo xtask demo --quick`, CI).
    DemoQuick,
}

impl std::str::FromStr for Preset {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                format!("unknown preset '{s}': expected official, paper, demo or demo-quick")
            })
    }
}

impl Preset {
    /// Every preset.
    pub const ALL: [Preset; 4] = [Self::Official, Self::Paper, Self::Demo, Self::DemoQuick];

    /// `official`, `paper`, `demo` or `demo-quick`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Official => "official",
            Self::Paper => "paper",
            Self::Demo => "demo",
            Self::DemoQuick => "demo-quick",
        }
    }

    /// The encoder a HOPE-Net gets when none is named: the official `HopeNet` builds ResNet50
    /// (`models/hopenet.py`; the author confirms it in repo issues #13 and #17), the paper reports
    /// ResNet10, and so does the demo.
    pub fn default_encoder(&self) -> ResNetDepth {
        match self {
            Self::Official => ResNetDepth::ResNet50,
            Self::Paper | Self::Demo | Self::DemoQuick => ResNetDepth::ResNet10,
        }
    }

    /// Whether the preset trains on normalised labels: the demo's do (fitted on the data's
    /// training split when the config is resolved, [`crate::resolve`]); the official code and
    /// the paper regress raw pixels and millimetres.
    pub fn normalizes(&self) -> bool {
        matches!(self, Self::Demo | Self::DemoQuick)
    }

    /// The preset's settings for one stage.
    pub fn stage(&self, stage: Stage) -> StageConfig {
        match self {
            Self::Demo | Self::DemoQuick => self.demo_stage(stage),
            // `run_train.sh`: batch 64, lr 0.001, lr_step 100, gamma 0.9, 5000 epochs;
            // `HOPE.py`: `optim.Adam(model.parameters(), lr=args.learning_rate)` (PyTorch's
            // defaults otherwise), `StepLR` stepped once per epoch, loss
            // `0.01·MSE(init 2D) + 0.01·MSE(2D) + 1·MSE(3D)`; `Graph.py` trains GraphUNet alone on
            // clean ground-truth 2D with MSE. The code has no encoder-only or graph-only stage:
            // those get the same optimizer and schedule and the code's weights for their terms.
            Self::Official => {
                let loss = match stage {
                    Stage::Encoder => LossWeights::new(0.01, 0.0, 0.0),
                    Stage::GraphUNet => LossWeights::new(0.0, 0.0, 1.0),
                    Stage::GraphNet => LossWeights::new(0.0, 0.01, 1.0),
                    Stage::EndToEnd => LossWeights::new(0.01, 0.01, 1.0),
                };
                StageConfig::new(
                    stage,
                    5000,
                    64,
                    AdamSettings::new(1e-3),
                    StepLr::new(100, 0.9),
                    loss,
                )
            }
            // Section 4: α = β = 0.1; the ResNet with lr 0.001 ×0.9 every 100 epochs for 5000
            // epochs; the graph network with lr 0.001 ×0.1 every 4000 epochs for 10,000 epochs,
            // its Graph U-Net on ground-truth 2D + N(0, 10²) px; then 5000 epochs end to end (no
            // rate given: the encoder's). No optimizer or batch size is named: Adam and 64 from the
            // code.
            Self::Paper => {
                let encoder_schedule = StepLr::new(100, 0.9);
                let graph_schedule = StepLr::new(4000, 0.1);
                let (epochs, schedule, loss, noise) = match stage {
                    Stage::Encoder => {
                        (5000, encoder_schedule, LossWeights::new(0.1, 0.0, 0.0), 0.0)
                    }
                    Stage::GraphUNet => (
                        10_000,
                        graph_schedule,
                        LossWeights::new(0.0, 0.0, 1.0),
                        10.0,
                    ),
                    Stage::GraphNet => {
                        (10_000, graph_schedule, LossWeights::new(0.0, 0.1, 1.0), 0.0)
                    }
                    Stage::EndToEnd => {
                        (5000, encoder_schedule, LossWeights::new(0.1, 0.1, 1.0), 0.0)
                    }
                };
                StageConfig::new(stage, epochs, 64, AdamSettings::new(1e-3), schedule, loss)
                    .with_noise_px(noise)
            }
        }
    }

    /// The demo's stages: the paper's, with the loss weights 1, 1, 1 (the labels are
    /// normalised, so the terms are comparable; the paper's α = β = 0.1 weigh raw pixels against
    /// millimetres). The Graph U-Net stage: [`demo::GRAPH_UNET_EPOCHS`] epochs at batch
    /// [`demo::GRAPH_UNET_BATCH`] and [`demo::GRAPH_UNET_LR`], on ground-truth 2D plus
    /// [`demo::GRAPH_UNET_NOISE_PX`], the rate halving every quarter of the stage; every other
    /// stage: a few long epochs whose rate falls along a half cosine, and end to end
    /// [`demo::END_TO_END_EPOCHS`] epochs at batch [`demo::END_TO_END_BATCH`] from
    /// [`demo::END_TO_END_LR`] with the 3D term at [`demo::END_TO_END_3D_WEIGHT`].
    fn demo_stage(&self, stage: Stage) -> StageConfig {
        let quick = *self == Self::DemoQuick;
        let mut s = Self::Paper.stage(stage);
        s.loss = LossWeights::new(1.0, 1.0, 1.0);
        s.noise_px = 0.0;
        match stage {
            Stage::GraphUNet => {
                (s.epochs, s.batch) = if quick {
                    (demo::QUICK_GRAPH_UNET_EPOCHS, demo::QUICK_BATCH)
                } else {
                    (demo::GRAPH_UNET_EPOCHS, demo::GRAPH_UNET_BATCH)
                };
                if !quick {
                    s.optimizer.lr = demo::GRAPH_UNET_LR;
                }
                s.noise_px = demo::GRAPH_UNET_NOISE_PX;
                // Many short epochs: the rate halves every quarter of the stage (the quick
                // demo's few epochs keep one rate).
                s.schedule = StepLr::new(if quick { s.epochs } else { s.epochs / 4 }, 0.5);
                return s;
            }
            Stage::EndToEnd => {
                (s.epochs, s.batch) = if quick {
                    (demo::QUICK_END_TO_END_EPOCHS, demo::QUICK_BATCH)
                } else {
                    (demo::END_TO_END_EPOCHS, demo::END_TO_END_BATCH)
                };
                s.optimizer.lr = demo::END_TO_END_LR;
                s.loss = LossWeights::new(1.0, 1.0, demo::END_TO_END_3D_WEIGHT);
            }
            Stage::Encoder | Stage::GraphNet => {}
        }
        // A few long epochs: the rate falls along a half cosine from the stage's first step to
        // its last (the StepLR factor 1 keeps it out of the way).
        s.schedule = StepLr::new(1, 1.0);
        s.anneal = Some(Anneal::Cosine);
        s
    }

    /// The preset's stage sequence for `model` (`--stage all`).
    pub fn stages(&self, model: &ModelConfig) -> Vec<Stage> {
        match (self, model) {
            (_, ModelConfig::Lifter(_)) => vec![Stage::GraphUNet],
            (Self::Official, ModelConfig::HopeNet(_)) => vec![Stage::EndToEnd],
            (Self::Paper, ModelConfig::HopeNet(_)) => Stage::ALL.to_vec(),
            (Self::Demo | Self::DemoQuick, ModelConfig::HopeNet(_)) => {
                vec![Stage::GraphUNet, Stage::EndToEnd]
            }
        }
    }

    /// The preset's full config for `model` and the stages selected.
    pub fn config(&self, model: ModelConfig, selection: StageSelection) -> Result<TrainingConfig> {
        let stages = match selection {
            StageSelection::All => self.stages(&model),
            StageSelection::One(stage) => vec![stage],
        };
        let mut config = TrainingConfig::new(
            self.name().into(),
            model,
            stages.into_iter().map(|s| self.stage(s)).collect(),
        );
        match self {
            Self::Demo => {
                config.preset = demo::PRESET_DESCRIPTION.into();
                config.image_size = demo::IMAGE_SIZE;
            }
            Self::DemoQuick => {
                config.preset = demo::PRESET_DESCRIPTION.into();
                config.image_size = demo::QUICK_IMAGE_SIZE;
            }
            Self::Official | Self::Paper => {}
        }
        config.validate()?;
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{ModelKind, DEFAULT_IMAGE_SIZE};

    #[test]
    fn presets_hold_the_cited_values() {
        let official = Preset::Official
            .config(
                ModelKind::HopeNet.config(Preset::Official.default_encoder()),
                StageSelection::All,
            )
            .unwrap();
        assert_eq!(official.stages.len(), 1);
        let s = &official.stages[0];
        assert_eq!(s.stage, Stage::EndToEnd);
        assert_eq!((s.epochs, s.batch), (5000, 64));
        assert_eq!(s.optimizer, AdamSettings::new(1e-3));
        assert_eq!(
            (s.optimizer.beta_1, s.optimizer.beta_2, s.optimizer.epsilon),
            (0.9, 0.999, 1e-8)
        );
        assert_eq!(s.schedule, StepLr::new(100, 0.9));
        assert_eq!(s.loss, LossWeights::new(0.01, 0.01, 1.0));
        assert_eq!(s.noise_px, 0.0);
        assert_eq!(official.image_size, DEFAULT_IMAGE_SIZE);
        assert_eq!(official.model.describe(), "hopenet (resnet50)");

        let paper = Preset::Paper
            .config(
                ModelKind::HopeNet.config(Preset::Paper.default_encoder()),
                StageSelection::All,
            )
            .unwrap();
        let kinds: Vec<Stage> = paper.stages.iter().map(|s| s.stage).collect();
        assert_eq!(kinds, Stage::ALL.to_vec());
        assert_eq!(paper.stages[0].loss.init2d, 0.1);
        assert_eq!(paper.stages[1].noise_px, 10.0);
        assert_eq!(paper.stages[1].schedule, StepLr::new(4000, 0.1));
        assert_eq!(paper.stages[1].epochs, 10_000);
        assert_eq!(paper.stages[3].loss, LossWeights::new(0.1, 0.1, 1.0));
        assert_eq!(paper.model.describe(), "hopenet (resnet10)");
    }
}
