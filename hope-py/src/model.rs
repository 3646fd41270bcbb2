//! `hope_rs.model.Predictor`: a checkpoint run on the CPU inference engine (hope-train's
//! `Runner`, as `cargo xtask predict`).

use std::path::PathBuf;

use hope_train::config::{parse_encoder, ModelKind};
use hope_train::device::DeviceKind;
use hope_train::predict::{Predictions, Runner};
use numpy::{PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{floats, to_numpy, value_err};

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Predictor>()
}

/// Predictor(checkpoint, model="hopenet", encoder="resnet50", batch=16, image_size=None)
///
/// A checkpoint — an official PyTorch state_dict (`model`, `encoder` say which network it is)
/// or a hope-rs Burnpack file (which carries its own config) — loaded for CPU inference; the
/// file is checked against the network before any tensor is read. `image_size` overrides the
/// side images are resized to (default: the training run's, else 224).
#[pyclass(module = "hope_rs.model", frozen)]
struct Predictor {
    runner: Runner,
}

#[pymethods]
impl Predictor {
    #[new]
    #[pyo3(signature = (checkpoint, model = "hopenet", encoder = "resnet50", batch = 16, image_size = None))]
    fn new(
        py: Python<'_>,
        checkpoint: PathBuf,
        model: &str,
        encoder: &str,
        batch: usize,
        image_size: Option<u32>,
    ) -> PyResult<Self> {
        let kind: ModelKind = model.parse().map_err(PyValueError::new_err)?;
        let encoder = parse_encoder(encoder).map_err(PyValueError::new_err)?;
        let config = kind.config(encoder);
        let runner = py
            .detach(|| Runner::load(&checkpoint, &config, batch, DeviceKind::Cpu))
            .map_err(value_err)?;
        Ok(Self {
            runner: match image_size {
                Some(s) => runner.with_image_size(s),
                None => runner,
            },
        })
    }

    /// The network, e.g. "hopenet (resnet10)" or "graphunet".
    #[getter]
    fn model(&self) -> String {
        self.runner.config.describe()
    }

    /// The side (pixels) images are resized to.
    #[getter]
    fn image_size(&self) -> u32 {
        self.runner.image_size()
    }

    /// predict_points2d(x) -> (N, 29, 3)
    ///
    /// 2D → 3D: N×29×2 keypoints (pixels, HOPE order: 21 joints then 8 corners) through the
    /// lifter (or HOPE-Net's Graph U-Net stage); 3D in the training data's units (mm for FPHA).
    fn predict_points2d<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, numpy::PyArrayDyn<f64>>> {
        let (v, d) = floats(x, "x", &[None, Some(29), Some(2)])?;
        let out = py.detach(|| self.runner.lift(&v)).map_err(value_err)?;
        to_numpy(
            py,
            out.iter().map(|&v| f64::from(v)).collect(),
            &[d[0], 29, 3],
        )
    }

    /// predict_images(images) -> dict
    ///
    /// HOPE-Net on N RGB images (uint8, N×H×W×3), resized as image files are (Pillow's
    /// bilinear, to `image_size`). Returns {"points2d_init", "points2d"} (N×29×2, pixels of the
    /// training labels) and {"points3d"} (N×29×3).
    fn predict_images<'py>(
        &self,
        py: Python<'py>,
        images: PyReadonlyArrayDyn<'py, u8>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let dims = images.shape().to_vec();
        if dims.len() != 4 || dims[3] != 3 || dims[1] == 0 || dims[2] == 0 {
            return Err(PyValueError::new_err(format!(
                "images: expected uint8 (N, H, W, 3) with H, W > 0, got {dims:?}"
            )));
        }
        let rgb: Vec<u8> = match images.as_slice() {
            Ok(s) => s.to_vec(),
            Err(_) => images.as_array().iter().copied().collect(),
        };
        let p: Predictions = py
            .detach(|| self.runner.rgb_images(&rgb, dims[0], dims[1], dims[2]))
            .map_err(value_err)?;
        let n = p.frames;
        let f = |v: Vec<f32>| v.into_iter().map(f64::from).collect::<Vec<f64>>();
        let d = PyDict::new(py);
        d.set_item(
            "points2d_init",
            to_numpy(py, f(p.points2d_init), &[n, 29, 2])?,
        )?;
        d.set_item("points2d", to_numpy(py, f(p.points2d), &[n, 29, 2])?)?;
        d.set_item("points3d", to_numpy(py, f(p.points3d), &[n, 29, 3])?)?;
        Ok(d)
    }
}
