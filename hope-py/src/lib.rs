//! `hope_rs`: hope-rs from Python. Every function wraps a library crate (nothing is
//! reimplemented here); arrays go in and out as numpy; long calls release the GIL; errors are
//! Python exceptions, never a crash.
//!
//! - [`pickle`]: `load_pickle`, the safe reader (`UnsafePickleError` for a refused global).
//! - `fpha`, `ho3d`, `obman`, `dexycb`, `h2o`: `prepare`, `check`; `ho3d` / `obman`: `load_meta`.
//! - `geom`: `obb`, `corners`, `project`, `transform`.
//! - `metrics`: `mpjpe`, `pck`, `auc`, `pcp`, `score`.
//! - `model`: `Predictor`.

mod arrays;
mod datasets;
mod geom;
mod metrics;
mod model;
mod pickle;

use pyo3::prelude::*;

/// Adds `sub` to `parent` and to `sys.modules`, so that `import hope_rs.geom` works too.
fn add_submodule(parent: &Bound<'_, PyModule>, sub: &Bound<'_, PyModule>) -> PyResult<()> {
    parent.add_submodule(sub)?;
    let name = format!("hope_rs.{}", sub.name()?);
    parent
        .py()
        .import("sys")?
        .getattr("modules")?
        .set_item(name, sub)?;
    Ok(())
}

#[pymodule]
fn hope_rs(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    pickle::register(m)?;
    for (name, register) in [
        (
            "fpha",
            datasets::register_fpha as fn(&Bound<'_, PyModule>) -> PyResult<()>,
        ),
        ("ho3d", datasets::register_ho3d),
        ("obman", datasets::register_obman),
        ("dexycb", datasets::register_dexycb),
        ("h2o", datasets::register_h2o),
        ("geom", geom::register),
        ("metrics", metrics::register),
        ("model", model::register),
    ] {
        let sub = PyModule::new(py, name)?;
        register(&sub)?;
        add_submodule(m, &sub)?;
    }
    Ok(())
}
