//! `--device cpu|cuda|wgpu`.

use hope_model::burn::prelude::*;

use crate::{Result, TrainError};

/// Where the networks run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DeviceKind {
    /// Burn's pure-Rust `flex` backend (and, for inference, hope-model's plain-Rust engines).
    #[default]
    Cpu,
    /// CUDA GPU 0 (feature `cuda`).
    Cuda,
    /// The default wgpu adapter (feature `wgpu`).
    Wgpu,
}

impl std::str::FromStr for DeviceKind {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "cpu" => Ok(Self::Cpu),
            "cuda" => Ok(Self::Cuda),
            "wgpu" => Ok(Self::Wgpu),
            _ => Err(format!("unknown device '{s}': expected cpu, cuda or wgpu")),
        }
    }
}

impl DeviceKind {
    /// The device (without autodiff).
    pub fn device(&self) -> Result<Device> {
        let missing = |feature: &str| {
            TrainError::Device(format!(
                "this build has no {feature} backend: rebuild with the `{feature}` feature, e.g. `cargo run --release -p xtask --features {feature} -- …` (or `hope-train = {{ features = [\"{feature}\"] }}`)"
            ))
        };
        match self {
            Self::Cpu => Ok(Device::flex()),
            #[cfg(feature = "cuda")]
            Self::Cuda => Ok(Device::cuda(0)),
            #[cfg(not(feature = "cuda"))]
            Self::Cuda => Err(missing("cuda")),
            #[cfg(feature = "wgpu")]
            Self::Wgpu => Ok(Device::wgpu(Default::default())),
            #[cfg(not(feature = "wgpu"))]
            Self::Wgpu => Err(missing("wgpu")),
        }
    }

    /// Whether this is the CPU.
    pub fn is_cpu(&self) -> bool {
        *self == Self::Cpu
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_always_and_gpus_name_their_feature() {
        assert!(DeviceKind::Cpu.device().is_ok());
        #[cfg(not(feature = "cuda"))]
        {
            let err = DeviceKind::Cuda.device().unwrap_err().to_string();
            assert!(err.contains("--features cuda"), "{err}");
        }
        assert!("tpu".parse::<DeviceKind>().is_err());
    }
}
