//! The YAML files of a DexYCB tree: each sequence's `meta.yml`, the colour intrinsics
//! `calibration/intrinsics/<serial>_640x480.yml` and the subject's `calibration/mano_*/mano.yml`.
//! Only the keys the toolkit reads are required; a missing key or a wrong type is an error
//! naming the file and the key.

use std::path::Path;

use yaml_rust2::{Yaml, YamlLoader};

use crate::error::{DataError, Result};

/// Which hand a sequence shows (`mano_sides[0]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Side {
    /// `right`.
    Right,
    /// `left`.
    Left,
}

impl Side {
    /// `right` or `left`, as the metas spell it.
    pub fn name(self) -> &'static str {
        match self {
            Side::Right => "right",
            Side::Left => "left",
        }
    }
}

/// A sequence's `meta.yml`.
#[derive(Debug, Clone, PartialEq)]
pub struct SequenceMeta {
    /// Frames per camera.
    pub num_frames: u32,
    /// The objects in the scene (DexYCB ids 1–21).
    pub ycb_ids: Vec<i64>,
    /// Which of `ycb_ids` is grasped.
    pub ycb_grasp_ind: usize,
    /// The hand (`mano_sides[0]`).
    pub side: Side,
    /// The MANO calibration's name (`mano_calib[0]`): `calibration/mano_<name>/mano.yml`.
    pub mano_calib: String,
}

impl SequenceMeta {
    /// The grasped object's DexYCB id.
    pub fn grasped_id(&self) -> i64 {
        self.ycb_ids[self.ycb_grasp_ind]
    }
}

/// The colour camera's pinhole intrinsics (`color:` of an intrinsics file), px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x.
    pub fx: f64,
    /// Focal length along y.
    pub fy: f64,
    /// Principal point x.
    pub ppx: f64,
    /// Principal point y.
    pub ppy: f64,
}

impl Intrinsics {
    /// `(fx·x/z + ppx, fy·y/z + ppy)` of a camera-frame point (m).
    pub fn project(&self, p: [f64; 3]) -> [f64; 2] {
        [
            self.fx * p[0] / p[2] + self.ppx,
            self.fy * p[1] / p[2] + self.ppy,
        ]
    }
}

/// The one YAML document of `path`.
fn load(path: &Path) -> Result<Yaml> {
    let text = std::fs::read_to_string(path).map_err(DataError::io(path))?;
    let mut docs = YamlLoader::load_from_str(&text)
        .map_err(|e| DataError::invalid(path, format!("not valid YAML: {e}")))?;
    match docs.len() {
        1 => Ok(docs.remove(0)),
        n => Err(DataError::invalid(
            path,
            format!("{n} YAML documents, expected one"),
        )),
    }
}

/// `doc[key]`, or an error naming the file and the key.
fn key<'a>(path: &Path, doc: &'a Yaml, key: &str) -> Result<&'a Yaml> {
    match &doc[key] {
        Yaml::BadValue => Err(DataError::invalid(path, format!("no key '{key}'"))),
        v => Ok(v),
    }
}

fn int(path: &Path, v: &Yaml, what: &str) -> Result<i64> {
    v.as_i64()
        .ok_or_else(|| DataError::invalid(path, format!("'{what}' is {v:?}, expected an integer")))
}

fn real(path: &Path, v: &Yaml, what: &str) -> Result<f64> {
    match v {
        Yaml::Real(_) => v.as_f64(),
        Yaml::Integer(i) => Some(*i as f64),
        _ => None,
    }
    .ok_or_else(|| DataError::invalid(path, format!("'{what}' is {v:?}, expected a number")))
}

fn list<'a>(path: &Path, v: &'a Yaml, what: &str) -> Result<&'a [Yaml]> {
    v.as_vec()
        .map(Vec::as_slice)
        .ok_or_else(|| DataError::invalid(path, format!("'{what}' is {v:?}, expected a list")))
}

/// The first string of the list `what`.
fn first_text(path: &Path, doc: &Yaml, what: &str) -> Result<String> {
    let items = list(path, key(path, doc, what)?, what)?;
    match items.first() {
        Some(Yaml::String(s)) => Ok(s.clone()),
        Some(Yaml::Integer(i)) => Ok(i.to_string()),
        other => Err(DataError::invalid(
            path,
            format!("'{what}[0]' is {other:?}, expected a string"),
        )),
    }
}

/// Reads a sequence's `meta.yml`.
pub fn read_meta(path: &Path) -> Result<SequenceMeta> {
    let doc = load(path)?;
    let num_frames = int(path, key(path, &doc, "num_frames")?, "num_frames")?;
    let num_frames = u32::try_from(num_frames)
        .map_err(|_| DataError::invalid(path, format!("num_frames {num_frames} is negative")))?;
    let ycb_ids = list(path, key(path, &doc, "ycb_ids")?, "ycb_ids")?
        .iter()
        .map(|v| int(path, v, "ycb_ids"))
        .collect::<Result<Vec<i64>>>()?;
    let grasp = int(path, key(path, &doc, "ycb_grasp_ind")?, "ycb_grasp_ind")?;
    let ycb_grasp_ind = usize::try_from(grasp)
        .ok()
        .filter(|&g| g < ycb_ids.len())
        .ok_or_else(|| {
            DataError::invalid(
                path,
                format!(
                    "ycb_grasp_ind {grasp} outside ycb_ids (of {})",
                    ycb_ids.len()
                ),
            )
        })?;
    let side = match first_text(path, &doc, "mano_sides")?.as_str() {
        "right" => Side::Right,
        "left" => Side::Left,
        other => {
            return Err(DataError::invalid(
                path,
                format!("mano_sides[0] is '{other}', expected right or left"),
            ))
        }
    };
    Ok(SequenceMeta {
        num_frames,
        ycb_ids,
        ycb_grasp_ind,
        side,
        mano_calib: first_text(path, &doc, "mano_calib")?,
    })
}

/// Reads the `color:` intrinsics of an intrinsics file.
pub fn read_intrinsics(path: &Path) -> Result<Intrinsics> {
    let doc = load(path)?;
    let color = key(path, &doc, "color")?;
    let get = |k: &str| real(path, key(path, color, k)?, &format!("color.{k}"));
    Ok(Intrinsics {
        fx: get("fx")?,
        fy: get("fy")?,
        ppx: get("ppx")?,
        ppy: get("ppy")?,
    })
}

/// Reads the 10 shape parameters (`betas`) of a `mano.yml`.
pub fn read_betas(path: &Path) -> Result<Vec<f64>> {
    let doc = load(path)?;
    let betas = list(path, key(path, &doc, "betas")?, "betas")?
        .iter()
        .map(|v| real(path, v, "betas"))
        .collect::<Result<Vec<f64>>>()?;
    match betas.len() {
        10 => Ok(betas),
        n => Err(DataError::invalid(path, format!("{n} betas, expected 10"))),
    }
}

/// The text of a `meta.yml` as the release writes it (for synthetic trees).
pub fn meta_yaml(meta: &SequenceMeta, serials: &[&str]) -> String {
    let mut s = String::from("extrinsics: '20200702_151821'\nmano_calib:\n");
    s += &format!("- {}\n", meta.mano_calib);
    s += &format!(
        "mano_sides:\n- {}\nnum_frames: {}\n",
        meta.side.name(),
        meta.num_frames
    );
    s += "serials:\n";
    for serial in serials {
        s += &format!("- '{serial}'\n");
    }
    s += &format!("ycb_grasp_ind: {}\nycb_ids:\n", meta.ycb_grasp_ind);
    for id in &meta.ycb_ids {
        s += &format!("- {id}\n");
    }
    s
}

/// The text of an intrinsics file (colour and depth streams, as the release writes them).
pub fn intrinsics_yaml(k: &Intrinsics) -> String {
    let stream = |name: &str| {
        format!(
            "{name}:\n  fx: {}\n  fy: {}\n  ppx: {}\n  ppy: {}\n",
            k.fx, k.fy, k.ppx, k.ppy
        )
    };
    stream("color") + &stream("depth")
}

/// The text of a `mano.yml`.
pub fn mano_yaml(betas: &[f64]) -> String {
    let values: Vec<String> = betas.iter().map(|b| format!("{b:?}")).collect();
    format!("betas: [{}]\n", values.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn the_files_read_back_and_a_bad_key_is_named() {
        let tmp = tempfile::tempdir().unwrap();
        let meta = SequenceMeta {
            num_frames: 72,
            ycb_ids: vec![10, 11, 4, 18],
            ycb_grasp_ind: 1,
            side: Side::Left,
            mano_calib: "20200709-subject-01".into(),
        };
        let p = write(
            tmp.path(),
            "meta.yml",
            &meta_yaml(&meta, &super::super::SERIALS),
        );
        assert_eq!(read_meta(&p).unwrap(), meta);
        assert_eq!(meta.grasped_id(), 11);
        let k = Intrinsics {
            fx: 615.5,
            fy: 616.25,
            ppx: 320.0,
            ppy: 241.5,
        };
        let p = write(tmp.path(), "k.yml", &intrinsics_yaml(&k));
        assert_eq!(read_intrinsics(&p).unwrap(), k);
        let betas: Vec<f64> = (0..10).map(|i| i as f64 * 0.1 - 0.3).collect();
        let p = write(tmp.path(), "mano.yml", &mano_yaml(&betas));
        assert_eq!(read_betas(&p).unwrap(), betas);

        let p = write(tmp.path(), "bad.yml", "num_frames: 3\nycb_ids: [1]\n");
        let e = read_meta(&p).unwrap_err().to_string();
        assert!(e.contains("bad.yml: no key 'ycb_grasp_ind'"), "{e}");
        let p = write(tmp.path(), "bad2.yml", "num_frames: x\n");
        let e = read_meta(&p).unwrap_err().to_string();
        assert!(
            e.contains("'num_frames' is") && e.contains("expected an integer"),
            "{e}"
        );
        let p = write(
            tmp.path(),
            "bad3.yml",
            "num_frames: 3\nycb_ids: [1]\nycb_grasp_ind: 1\n",
        );
        let e = read_meta(&p).unwrap_err().to_string();
        assert!(e.contains("ycb_grasp_ind 1 outside ycb_ids (of 1)"), "{e}");
        let p = write(
            tmp.path(),
            "k2.yml",
            "color:\n  fx: 600\n  fy: 600\n  ppx: 320\n",
        );
        let e = read_intrinsics(&p).unwrap_err().to_string();
        assert!(e.contains("no key 'ppy'"), "{e}");
    }
}
