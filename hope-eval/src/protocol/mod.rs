//! The datasets' own evaluation protocols: what each official evaluator reads, and the numbers
//! it prints, computed with this crate's metrics.
//!
//! - [`dexycb`]: DexYCB's HPE evaluator (`hpe_eval.py` of NVlabs/dex-ycb-toolkit): its results
//!   file, its frames, absolute / root-relative / Procrustes MPJPE and AUC.

pub mod dexycb;
