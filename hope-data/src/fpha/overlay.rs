//! What an overlay of one FPHA colour frame shows: its 29 annotated points, or — for a frame
//! without an object box (a hand-only action, a missing `object_pose.txt` or pose line, no
//! model) — its 21 hand joints and the reason there is no box, naming the file looked for.

use std::path::{Path, PathBuf};

use hope_geom::ObbMethod;

use super::annotate::{annotate_frame, annotate_hand, object_corners_mm, Arithmetic};
use super::index::{model_candidates, Index, MODELS_DIR, OBJECT_ANNOTATION_DIRS, POSED_OBJECTS};
use crate::error::{DataError, Result};

/// One frame's points for an overlay.
#[derive(Debug, Clone, PartialEq)]
pub struct FramePoints {
    /// The colour image.
    pub color: PathBuf,
    /// 29 points (joints then corners), or the 21 joints alone; px in the 1920×1080 colour
    /// camera (a tree may store its frames smaller).
    pub points2d: Vec<[f64; 2]>,
    /// Why there is no object box, if there is none.
    pub no_box: Option<String>,
}

/// The points of `frame` (`Subject_N/<action>/<seq>/<frame number>`) in the tree at `root`,
/// the box computed with `obb`. An error names what is missing: the sequence, the colour frame,
/// or its skeleton line (without a hand there is nothing to draw).
pub fn frame_points(root: &Path, frame: &str, obb: ObbMethod) -> Result<FramePoints> {
    let parts: Vec<&str> = frame.split('/').collect();
    let [subject, action, seq, n] = parts[..] else {
        return Err(DataError::invalid(
            root,
            format!("frame: expected Subject_N/<action>/<seq>/<frame>, got '{frame}'"),
        ));
    };
    let index = Index::build(root)?;
    let (s, seq_data) = index
        .sequences
        .iter()
        .enumerate()
        .find(|(_, q)| {
            q.key.subject_name() == subject
                && q.key.action == action
                && q.key.seq.to_string() == seq
        })
        .ok_or_else(|| DataError::invalid(root, format!("no sequence {subject}/{action}/{seq}")))?;
    let n: u32 = n
        .parse()
        .map_err(|_| DataError::invalid(root, format!("frame '{n}' is not a number")))?;
    let rel = seq_data.key.rel_path();
    let color = index
        .frames_of(s)
        .iter()
        .find(|f| f.frame == n)
        .map(|f| f.color.clone())
        .ok_or_else(|| {
            DataError::invalid(root, format!("no colour frame {n} in {}", rel.display()))
        })?;
    let data = index.load(s)?;
    let skeleton = data
        .skeleton
        .as_ref()
        .and_then(|k| k.frames.iter().find(|x| x.frame == n))
        .ok_or_else(|| {
            let file = seq_data
                .skeleton
                .clone()
                .unwrap_or_else(|| rel.join("skeleton.txt"));
            DataError::invalid(file, format!("no skeleton line for frame {n}"))
        })?;
    // The box, or why there is none.
    let pose_file = seq_data.object_pose.clone().unwrap_or_else(|| {
        index
            .root
            .object
            .clone()
            .unwrap_or_else(|| index.root.root.join(OBJECT_ANNOTATION_DIRS[0]))
            .join(&rel)
            .join("object_pose.txt")
    });
    let boxed = (|| -> std::result::Result<Vec<[f64; 2]>, String> {
        let object = seq_data.object.as_deref().ok_or_else(|| {
            format!(
                "action '{action}' has no posed object (FPHA poses only {})",
                POSED_OBJECTS.join(", ")
            )
        })?;
        let pose = match &data.object_pose {
            None => return Err(format!("{} does not exist", pose_file.display())),
            Some(p) => p
                .frames
                .iter()
                .find(|x| x.frame == n)
                .ok_or_else(|| format!("{} has no line for frame {n}", pose_file.display()))?,
        };
        let models = index
            .root
            .models
            .as_ref()
            .ok_or_else(|| format!("no {MODELS_DIR} folder in {}", root.display()))?;
        let model = model_candidates(models, object)
            .into_iter()
            .find(|p| p.is_file())
            .ok_or_else(|| format!("no model of {object} in {}", models.display()))?;
        let corners = object_corners_mm(&model, obb).map_err(|e| e.to_string())?;
        let a = annotate_frame(skeleton, pose, &corners, Arithmetic::Official);
        Ok(a.points2d.to_vec())
    })();
    Ok(match boxed {
        Ok(points2d) => FramePoints {
            color,
            points2d,
            no_box: None,
        },
        Err(why) => FramePoints {
            color,
            points2d: annotate_hand(skeleton, Arithmetic::Official).1.to_vec(),
            no_box: Some(why),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fpha::synth::{write_tree, SynthConfig};

    #[test]
    fn boxed_hand_only_and_missing_frames() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().join("hope-fpha-overlay");
        write_tree(&root, &SynthConfig::tiny()).unwrap();
        let boxed = frame_points(&root, "Subject_1/open_juice_bottle/2/0", ObbMethod::Pca).unwrap();
        assert_eq!((boxed.points2d.len(), boxed.no_box), (29, None));
        let hand = frame_points(&root, "Subject_1/charge_cell_phone/1/0", ObbMethod::Pca).unwrap();
        assert_eq!(hand.points2d.len(), 21);
        assert!(hand.no_box.unwrap().contains("no posed object"));
        for (frame, want) in [
            ("Subject_1/put_salt", "expected Subject_N"),
            ("Subject_9/put_salt/1/0", "no sequence Subject_9/put_salt/1"),
            ("Subject_1/put_salt/1/x", "'x' is not a number"),
            ("Subject_1/put_salt/1/999", "no colour frame 999"),
        ] {
            let e = frame_points(&root, frame, ObbMethod::Pca)
                .unwrap_err()
                .to_string();
            assert!(e.contains(want), "{frame}: {e}");
        }
        let _ = std::fs::remove_dir_all(root);
    }
}
