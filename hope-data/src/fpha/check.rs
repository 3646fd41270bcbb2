//! Validation of an FPHA tree without writing anything: what is there, what is absent, what is
//! malformed, and statistics worth a look (bone lengths per subject, joints outside the image).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use hope_geom::camera::FPHA_COLOR_SIZE;
use hope_geom::skeleton::{HAND_BONES, HOPE_JOINT_NAMES};
use hope_geom::Camera;

use crate::error::Result;
use crate::fpha::index::Index;
use crate::fpha::parse::{parse_object_pose, parse_skeleton};

/// Length statistics of one bone over a subject's frames, mm.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BoneStats {
    /// Frames measured.
    pub count: usize,
    /// Mean length.
    pub mean: f64,
    /// Standard deviation.
    pub std: f64,
    /// Shortest.
    pub min: f64,
    /// Longest.
    pub max: f64,
    m2: f64,
}

impl BoneStats {
    fn push(&mut self, x: f64) {
        if self.count == 0 {
            self.min = x;
            self.max = x;
        }
        self.count += 1;
        let d = x - self.mean;
        self.mean += d / self.count as f64;
        self.m2 += d * (x - self.mean);
        self.std = (self.m2 / self.count as f64).sqrt();
        self.min = self.min.min(x);
        self.max = self.max.max(x);
    }
}

/// Counts of one (subject, action).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counts {
    /// Sequences.
    pub sequences: usize,
    /// Skeleton lines.
    pub skeleton_frames: usize,
    /// Colour images.
    pub color_frames: usize,
}

/// What `check` found.
#[derive(Debug, Clone, Default)]
pub struct CheckReport {
    /// The root.
    pub root: PathBuf,
    /// Top-level parts that are absent.
    pub absent: Vec<&'static str>,
    /// Per (subject, action).
    pub counts: BTreeMap<(u32, String), Counts>,
    /// Annotation files without data.
    pub empty_files: Vec<PathBuf>,
    /// Annotation files with CRLF endings.
    pub crlf_files: Vec<PathBuf>,
    /// Malformed files (each message names file and line). These make the check fail.
    pub errors: Vec<String>,
    /// Frames or sequences of posed objects without an object pose.
    pub missing_poses: Vec<String>,
    /// Colour frames without a skeleton line.
    pub missing_skeleton: Vec<String>,
    /// Sequences with annotations but no colour images.
    pub sequences_without_video: usize,
    /// Folders or files that do not fit the layout.
    pub ignored: Vec<PathBuf>,
    /// Bone lengths per subject, in [`HAND_BONES`] order.
    pub bones: BTreeMap<u32, Vec<BoneStats>>,
    /// Skeleton frames projected into the colour image.
    pub frames_projected: usize,
    /// … of which with a joint outside the 1920×1080 image.
    pub frames_outside_image: usize,
}

impl std::fmt::Display for CheckReport {
    /// The report as [`CheckReport::to_text`] writes it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.to_text())
    }
}

impl CheckReport {
    /// Whether any file is malformed.
    pub fn has_errors(&self) -> bool {
        !self.errors.is_empty()
    }

    /// A human-readable report.
    pub fn to_text(&self) -> String {
        let mut s = format!("FPHA tree {}\n", self.root.display());
        if !self.absent.is_empty() {
            let _ = writeln!(s, "absent: {}", self.absent.join(", "));
        }
        let _ = writeln!(
            s,
            "\n{:<10} {:<28} {:>5} {:>9} {:>9}",
            "subject", "action", "seqs", "skeleton", "colour"
        );
        for ((subject, action), c) in &self.counts {
            let _ = writeln!(
                s,
                "Subject_{subject:<2} {action:<28} {:>5} {:>9} {:>9}",
                c.sequences, c.skeleton_frames, c.color_frames
            );
        }
        let list = |s: &mut String, title: &str, items: &[String]| {
            if !items.is_empty() {
                let _ = writeln!(s, "\n{title} ({}):", items.len());
                for i in items.iter().take(20) {
                    let _ = writeln!(s, "  {i}");
                }
                if items.len() > 20 {
                    let _ = writeln!(s, "  … {} more", items.len() - 20);
                }
            }
        };
        let paths = |v: &[PathBuf]| {
            v.iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
        };
        list(&mut s, "errors", &self.errors);
        list(&mut s, "empty files", &paths(&self.empty_files));
        list(&mut s, "CRLF files", &paths(&self.crlf_files));
        list(&mut s, "missing object poses", &self.missing_poses);
        list(
            &mut s,
            "colour frames without a skeleton line",
            &self.missing_skeleton,
        );
        list(&mut s, "ignored", &paths(&self.ignored));
        if self.sequences_without_video > 0 {
            let _ = writeln!(
                s,
                "\nsequences without colour images: {}",
                self.sequences_without_video
            );
        }
        for (subject, bones) in &self.bones {
            let _ = writeln!(
                s,
                "\nSubject_{subject} bone lengths (mm): bone, mean, std, min, max"
            );
            for ([a, b], st) in HAND_BONES.iter().zip(bones) {
                if st.count > 0 {
                    let _ = writeln!(
                        s,
                        "  {:>10}→{:<10} {:8.2} {:6.2} {:8.2} {:8.2}",
                        HOPE_JOINT_NAMES[*a], HOPE_JOINT_NAMES[*b], st.mean, st.std, st.min, st.max
                    );
                }
            }
        }
        if self.frames_projected > 0 {
            let _ = writeln!(
                s,
                "\nframes with a joint outside the colour image: {} of {} ({:.2}%)",
                self.frames_outside_image,
                self.frames_projected,
                100.0 * self.frames_outside_image as f64 / self.frames_projected as f64
            );
        }
        let _ = writeln!(
            s,
            "\n{}",
            if self.has_errors() {
                "FAILED: malformed files above"
            } else {
                "OK"
            }
        );
        s
    }
}

/// Checks a tree (complete or partial).
///
/// Over 100 lines: one pass over the tree's sequences fills every count of the report.
pub fn check(root: &Path) -> Result<CheckReport> {
    let index = Index::build(root)?;
    let camera = Camera::fpha_color();
    let mut r = CheckReport {
        root: root.to_path_buf(),
        absent: index.root.absent(),
        ignored: index.ignored.clone(),
        ..Default::default()
    };
    for (s, seq) in index.sequences.iter().enumerate() {
        let frames = index.frames_of(s);
        let counts = r
            .counts
            .entry((seq.key.subject, seq.key.action.clone()))
            .or_default();
        counts.sequences += 1;
        counts.color_frames += frames.len();
        if seq.color_dir.is_none() {
            r.sequences_without_video += 1;
        }
        let mut skeleton_frames: Vec<u32> = Vec::new();
        if let Some(path) = &seq.skeleton {
            match parse_skeleton(path) {
                Err(e) => r.errors.push(e.to_string()),
                Ok(sk) => {
                    if sk.info.empty {
                        r.empty_files.push(path.clone());
                    }
                    if sk.info.crlf {
                        r.crlf_files.push(path.clone());
                    }
                    counts.skeleton_frames += sk.frames.len();
                    let bones = r
                        .bones
                        .entry(seq.key.subject)
                        .or_insert_with(|| vec![BoneStats::default(); HAND_BONES.len()]);
                    for f in &sk.frames {
                        let j = f.hope_order();
                        for (k, [a, b]) in HAND_BONES.iter().enumerate() {
                            let d: f64 = (0..3)
                                .map(|c| (j[*a][c] - j[*b][c]).powi(2))
                                .sum::<f64>()
                                .sqrt();
                            bones[k].push(d);
                        }
                        let world: Vec<_> = j
                            .iter()
                            .map(|p| hope_geom::nalgebra::Point3::from(*p))
                            .collect();
                        let outside = camera.project_world(&world).map_or(true, |px| {
                            px.iter().any(|p| {
                                !hope_geom::PinholeIntrinsics::in_image(p, FPHA_COLOR_SIZE)
                            })
                        });
                        r.frames_projected += 1;
                        r.frames_outside_image += usize::from(outside);
                    }
                    skeleton_frames = sk.frames.iter().map(|f| f.frame).collect();
                }
            }
        }
        for f in frames {
            if seq.skeleton.is_some() && skeleton_frames.binary_search(&f.frame).is_err() {
                r.missing_skeleton.push(f.color.display().to_string());
            }
        }
        if seq.object.is_some() {
            match &seq.object_pose {
                None => r.missing_poses.push(format!(
                    "{}: no object_pose.txt",
                    seq.key.rel_path().display()
                )),
                Some(path) => match parse_object_pose(path) {
                    Err(e) => r.errors.push(e.to_string()),
                    Ok(p) => {
                        if p.info.empty {
                            r.empty_files.push(path.clone());
                        }
                        if p.info.crlf {
                            r.crlf_files.push(path.clone());
                        }
                        let have: Vec<u32> = p.frames.iter().map(|x| x.frame).collect();
                        let wanted = if frames.is_empty() {
                            skeleton_frames.clone()
                        } else {
                            frames.iter().map(|f| f.frame).collect()
                        };
                        for frame in wanted {
                            if have.binary_search(&frame).is_err() {
                                r.missing_poses.push(format!(
                                    "{}: no pose line for frame {frame}",
                                    path.display()
                                ));
                            }
                        }
                    }
                },
            }
        }
    }
    Ok(r)
}
