//! The training stages of the paper (Section 4) and which part of the network each trains.

use hope_model::burn::prelude::*;

/// Name of the training split in a HOPE `.npy` folder.
pub const TRAIN_SPLIT: &str = "train";
/// Name of the validation split.
pub const VAL_SPLIT: &str = "val";

/// One stage of a run. A stage trains one part of the network on its own loss; the rest is
/// frozen (evaluated without gradients, BatchNorm on its running statistics).
#[derive(Config, Debug, Copy, PartialEq, Eq)]
pub enum Stage {
    /// HOPE-Net's image encoder with its 2D head, on the initial-2D term (paper stage 1).
    Encoder,
    /// The 2D → 3D network alone on ground-truth 2D (plus the stage's Gaussian noise), on the 3D
    /// term: HOPE-Net's Graph U-Net, or the whole network of a lifter model (every ablation
    /// variant). What the official `Graph.py` trains.
    GraphUNet,
    /// HOPE-Net's graph part, GraphNet followed by the Graph U-Net, on the frozen encoder's
    /// output, on the refined-2D and 3D terms (paper stage 2).
    GraphNet,
    /// The whole cascade on the three-part loss (paper stage 3; all that the official `HOPE.py`
    /// runs).
    EndToEnd,
}

impl Stage {
    /// Every stage, in the paper's order.
    pub const ALL: [Stage; 4] = [
        Stage::Encoder,
        Stage::GraphUNet,
        Stage::GraphNet,
        Stage::EndToEnd,
    ];

    /// Command-line name (`encoder`, `graphunet`, `graphnet`, `end-to-end`).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Encoder => "encoder",
            Self::GraphUNet => "graphunet",
            Self::GraphNet => "graphnet",
            Self::EndToEnd => "end-to-end",
        }
    }

    /// Parses a command-line name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Whether the stage's batches need the images (everything but the Graph U-Net stage).
    pub fn needs_images(&self) -> bool {
        *self != Self::GraphUNet
    }
}

/// `--stage`: one stage, or every stage of the preset in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StageSelection {
    /// The preset's sequence (`all`).
    All,
    /// A single stage with the preset's settings for it.
    One(Stage),
}

impl std::str::FromStr for StageSelection {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        if s == "all" {
            return Ok(Self::All);
        }
        Stage::from_name(s).map(Self::One).ok_or_else(|| {
            format!("unknown stage '{s}': expected all, encoder, graphunet, graphnet or end-to-end")
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_are_refused() {
        for s in Stage::ALL {
            assert_eq!(Stage::from_name(s.name()), Some(s));
            assert_eq!(
                s.name().parse::<StageSelection>(),
                Ok(StageSelection::One(s))
            );
        }
        assert_eq!("all".parse::<StageSelection>(), Ok(StageSelection::All));
        let err = "decoder".parse::<StageSelection>().unwrap_err();
        assert!(
            err.contains("decoder") && err.contains("end-to-end"),
            "{err}"
        );
    }
}
