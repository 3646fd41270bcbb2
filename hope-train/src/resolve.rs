//! From what a user names (`cargo xtask train --config … --stage … --model …`) to a
//! [`TrainingConfig`]: a preset shaped by the stage, model and encoder flags, or a JSON file;
//! overrides on top; labels normalised when asked or when the preset does; a resumed run's own
//! config when nothing else is named.

use std::path::{Path, PathBuf};

use hope_model::resnet::ResNetDepth;

use crate::config::{ModelKind, Overrides, TrainingConfig};
use crate::normalization::Normalization;
use crate::preset::Preset;
use crate::stage::StageSelection;
use crate::state::{CONFIG_FILE, LAST};
use crate::{Result, TrainError};

/// The preset name a request means when it names none.
pub const DEFAULT_CONFIG: &str = "official";

/// What a run's config is made of.
#[derive(Debug, Clone, Default)]
pub struct ConfigRequest {
    /// A preset's name ([`Preset`]: `official`, `paper`, `demo`, `demo-quick`) or a JSON file
    /// holding a whole [`TrainingConfig`] (e.g. a run's `config.json`); empty:
    /// [`DEFAULT_CONFIG`].
    pub config: String,
    /// The stages of a preset (default: all of its sequence).
    pub stage: Option<StageSelection>,
    /// The network of a preset (default: HOPE-Net).
    pub model: Option<ModelKind>,
    /// HOPE-Net's encoder (default: the preset's).
    pub encoder: Option<ResNetDepth>,
    /// Values set over the preset's or the file's.
    pub overrides: Overrides,
    /// Normalise the labels with the training split's statistics of [`Self::data`].
    pub normalize: bool,
    /// The HOPE `.npy` folder the run trains on (where normalisation is fitted).
    pub data: PathBuf,
    /// A run folder to resume: with nothing else named, its own `config.json`.
    pub resume: Option<PathBuf>,
}

impl ConfigRequest {
    /// The config the request describes.
    pub fn resolve(&self) -> Result<TrainingConfig> {
        let name = if self.config.is_empty() {
            DEFAULT_CONFIG
        } else {
            &self.config
        };
        let shape_flags = self.stage.is_some() || self.model.is_some() || self.encoder.is_some();
        if let Some(run) = &self.resume {
            if self.overrides.is_empty()
                && !shape_flags
                && !self.normalize
                && name == DEFAULT_CONFIG
            {
                if !run.join(LAST).is_file() {
                    return Err(TrainError::NothingToResume(run.clone()));
                }
                return TrainingConfig::from_file(&run.join(CONFIG_FILE));
            }
        }
        let (config, preset) = match name.parse::<Preset>() {
            Ok(preset) => {
                let model = self
                    .model
                    .unwrap_or(ModelKind::HopeNet)
                    .config(self.encoder.unwrap_or(preset.default_encoder()));
                let selection = self.stage.unwrap_or(StageSelection::All);
                (preset.config(model, selection)?, Some(preset))
            }
            Err(_) => {
                let path = Path::new(name);
                if !path.is_file() {
                    return Err(TrainError::Config(format!(
                        "--config {name}: neither a preset ({}) nor a JSON file",
                        Preset::ALL.map(|p| p.name()).join(", ")
                    )));
                }
                if shape_flags {
                    return Err(TrainError::Config(format!(
                        "--stage, --model and --encoder shape a preset; {name} sets them itself"
                    )));
                }
                (TrainingConfig::from_file(path)?, None)
            }
        };
        let mut config = config.with_overrides(&self.overrides)?;
        if self.normalize || preset.is_some_and(|p| p.normalizes()) {
            config.normalization = Some(Normalization::fit_dir(&self.data)?);
        }
        config.validate()?;
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stage::Stage;

    /// The demo's recipe, value for value, and its normalisation fitted on the folder's train
    /// split; a name that is neither a preset nor a file is an error naming both.
    #[test]
    fn presets_files_and_errors() {
        let dir = tempfile::tempdir().unwrap();
        let err = ConfigRequest {
            config: "nonsense".into(),
            ..Default::default()
        }
        .resolve()
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("demo-quick") && err.contains("nonsense"),
            "{err}"
        );
        // The demo normalises: it needs the data's train split.
        let err = ConfigRequest {
            config: "demo".into(),
            data: dir.path().to_path_buf(),
            ..Default::default()
        }
        .resolve()
        .unwrap_err();
        assert!(matches!(err, TrainError::MissingSplit { .. }), "{err}");
        let paper = ConfigRequest {
            config: "paper".into(),
            stage: Some(StageSelection::One(Stage::GraphUNet)),
            ..Default::default()
        }
        .resolve()
        .unwrap();
        assert!(paper.normalization.is_none());
        let file = dir.path().join("c.json");
        std::fs::write(&file, paper.to_json()).unwrap();
        let again = ConfigRequest {
            config: file.display().to_string(),
            ..Default::default()
        }
        .resolve()
        .unwrap();
        assert_eq!(again.to_json(), paper.to_json());
        let shaped = ConfigRequest {
            config: file.display().to_string(),
            model: Some(ModelKind::GraphUNet),
            ..Default::default()
        }
        .resolve()
        .unwrap_err()
        .to_string();
        assert!(shaped.contains("sets them itself"), "{shaped}");
    }
}
