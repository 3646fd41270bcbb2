//! Hands holding objects, sampled from the real FPHA statistics ([`crate::render::hand_stats`]).
//!
//! A hand is posed in its own frame — origin at the wrist, x radial (towards the thumb), y distal
//! (towards the middle finger), z palmar (the side the fingers flex to); for a right hand this is
//! right-handed — and placed in the camera (OpenCV axes, mm) by a rigid transform. Joint
//! positions follow from per-subject bone lengths and per-joint bend angles drawn from the real
//! data's percentiles; the object is held across the palm, its longest axis along x, its surface
//! a little off the palm on the palmar side.

use hope_geom::nalgebra::{Point3, Rotation3, Unit, UnitQuaternion, Vector3};
use hope_geom::skeleton::NUM_HAND_JOINTS;
use hope_geom::{Mesh, RigidTransform};

use crate::render::hand_stats::{
    BEND_DEG, BONE_MM, BONE_STD_MAX_MM, HAND_DEPTH_P1_P99_MM, PERCENTILES, SPREAD_DEG,
    WRIST_MEAN_MM, WRIST_STD_MM,
};
use crate::rng::SynthRng;

/// Joints of the hand in HOPE order: wrist, then thumb … little, each MCP, PIP, DIP, TIP.
pub type HandJoints = [[f64; 3]; NUM_HAND_JOINTS];

/// Everything that moves in a grasp; two of them interpolate ([`GraspPose::lerp`]) into a
/// smooth sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspPose {
    /// Wrist in the camera (mm).
    pub wrist: Vector3<f64>,
    /// Hand frame → camera rotation.
    pub rotation: UnitQuaternion<f64>,
    /// Bend (deg) at MCP, PIP, DIP per finger (the thumb's MCP bend is implied by its
    /// opposition, see [`hand_joints`]).
    pub bends: [[f64; 3]; 5],
    /// Angles (deg) between neighbouring proximal phalanges: thumb–index … ring–little.
    pub spread: [f64; 4],
    /// Thumb opposition (deg): how far the thumb's metacarpal turns towards the palm.
    pub opposition: f64,
}

/// The value at quantile `u` ∈ [0, 1] of a quantity known by its values at [`PERCENTILES`]:
/// linear between them, the p1 and p99 values below and above (an inverse CDF, so a uniform `u`
/// reproduces the real distribution between p1 and p99).
fn at_quantile(values: &[f64; 5], u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    if u <= PERCENTILES[0] {
        return values[0];
    }
    for k in 1..PERCENTILES.len() {
        if u <= PERCENTILES[k] {
            let (p0, p1) = (PERCENTILES[k - 1], PERCENTILES[k]);
            return values[k - 1] + (values[k] - values[k - 1]) * (u - p0) / (p1 - p0);
        }
    }
    values[4]
}

/// The hand frame → camera rotation of an egocentric right hand, before the random part: fingers
/// up the image and away from the camera, palm facing left.
fn base_rotation() -> Rotation3<f64> {
    let y = Vector3::new(0.15, -0.55, 0.82).normalize();
    let z0 = Vector3::new(-0.9, -0.1, -0.2);
    let z = (z0 - y * y.dot(&z0)).normalize();
    let x = y.cross(&z);
    Rotation3::from_matrix_unchecked(hope_geom::nalgebra::Matrix3::from_columns(&[x, y, z]))
}

impl GraspPose {
    /// A random grasp: the wrist drawn around the real mean (clamped to the real depth range),
    /// the hand turned randomly around the egocentric base orientation, bends and spreads drawn
    /// from the real percentiles, one shared "grip" quantile correlating the fingers.
    pub fn sample(rng: &mut SynthRng) -> Self {
        let mut wrist = Vector3::from_fn(|i, _| WRIST_MEAN_MM[i] + WRIST_STD_MM[i] * rng.normal());
        wrist.z = wrist.z.clamp(
            HAND_DEPTH_P1_P99_MM[0] + 30.0,
            HAND_DEPTH_P1_P99_MM[1] - 30.0,
        );
        // Turns in the hand frame: radial/ulnar deviation, pronation (about y), flexion.
        let turn = Vector3::new(0.45 * rng.normal(), 0.7 * rng.normal(), 0.4 * rng.normal());
        let rotation = UnitQuaternion::from_rotation_matrix(&base_rotation())
            * UnitQuaternion::from_scaled_axis(turn);
        let grip = rng.uniform();
        let mut bends = [[0.0; 3]; 5];
        for (f, finger) in bends.iter_mut().enumerate() {
            for (j, b) in finger.iter_mut().enumerate() {
                let u = 0.6 * grip + 0.4 * rng.uniform();
                *b = at_quantile(&BEND_DEG[f][j], u);
            }
        }
        let spread = [0, 1, 2, 3].map(|k| at_quantile(&SPREAD_DEG[k], rng.uniform()));
        GraspPose {
            wrist,
            rotation,
            bends,
            spread,
            opposition: rng.range(0.0, 60.0),
        }
    }

    /// The pose a fraction `t` ∈ [0, 1] of the way from `self` to `other` (rotation by slerp).
    pub fn lerp(&self, other: &GraspPose, t: f64) -> GraspPose {
        let mix = |a: f64, b: f64| a + (b - a) * t;
        GraspPose {
            wrist: self.wrist.lerp(&other.wrist, t),
            rotation: self.rotation.slerp(&other.rotation, t),
            bends: std::array::from_fn(|f| {
                std::array::from_fn(|j| mix(self.bends[f][j], other.bends[f][j]))
            }),
            spread: std::array::from_fn(|k| mix(self.spread[k], other.spread[k])),
            opposition: mix(self.opposition, other.opposition),
        }
    }

    /// Hand frame → camera.
    pub fn hand_to_camera(&self) -> RigidTransform {
        RigidTransform::from_rotation(self.rotation.to_rotation_matrix(), self.wrist)
    }
}

/// Bone lengths (mm) of a subject (1-based; subjects past 6 reuse the six real ones), children
/// 1..20 of the HOPE order, with the frame-to-frame variation of the release: the wrist→MCP and
/// DIP→TIP bones are the subject's constants, the others vary by up to half the subject's
/// measured spread.
pub fn bone_lengths(subject: u32, rng: &mut SynthRng) -> [f64; 20] {
    let s = (subject.max(1) as usize - 1) % BONE_MM.len();
    let mut bones = BONE_MM[s];
    let sigma = 0.5 * BONE_STD_MAX_MM[s];
    for (k, b) in bones.iter_mut().enumerate() {
        if k % 4 == 1 || k % 4 == 2 {
            *b += (sigma * rng.normal()).clamp(-2.0 * sigma, 2.0 * sigma);
        }
    }
    bones
}

fn rotate(axis: &Vector3<f64>, deg: f64, v: &Vector3<f64>) -> Vector3<f64> {
    Rotation3::from_axis_angle(&Unit::new_normalize(*axis), deg.to_radians()) * v
}

/// The 21 joints (HOPE order) of `pose` with `bones` (from [`bone_lengths`]), camera frame, mm.
pub fn hand_joints(pose: &GraspPose, bones: &[f64; 20]) -> HandJoints {
    let z = Vector3::z();
    let mut local = [Vector3::zeros(); NUM_HAND_JOINTS];
    // Thumb: the short wrist→TMCP bone points radially; the metacarpal turns from radial-distal
    // towards the palm by the opposition angle, away from the index by the thumb–index spread.
    let t0 = Vector3::new(0.95, -0.1, 0.3).normalize();
    local[1] = t0 * bones[0];
    let base = Vector3::new(0.55, 0.8, 0.25).normalize();
    let opposed = rotate(&Vector3::y(), -pose.opposition, &base);
    let meta = rotate(&z, pose.spread[0] - SPREAD_DEG[0][2], &opposed);
    let thumb_flex = Vector3::new(-0.5, 0.0, 0.85).normalize();
    let k = meta.cross(&thumb_flex);
    let mut dir = meta;
    let mut p = local[1];
    for b in 1..4 {
        if b > 1 {
            dir = rotate(&k, pose.bends[0][b - 1], &dir);
        }
        p += dir * bones[b];
        local[1 + b] = p;
    }
    // Fingers: MCPs fan out in the palm; the proximal phalanx is abducted about z by the spreads,
    // then each bone bends towards the palm about the finger's own flexion axis.
    const MCP_FAN_DEG: [f64; 4] = [9.0, 0.0, -9.0, -19.0];
    let abduction = [
        pose.spread[1],
        0.0,
        -pose.spread[2],
        -pose.spread[2] - pose.spread[3],
    ];
    for f in 1..5 {
        let m = rotate(&z, MCP_FAN_DEG[f - 1], &Vector3::y());
        let mcp = m * bones[4 * f];
        local[1 + 4 * f] = mcp;
        let prox = rotate(&z, abduction[f - 1], &Vector3::y());
        let k = prox.cross(&z);
        let mut angle = 0.0;
        let mut p = mcp;
        for b in 1..4 {
            angle += pose.bends[f][b - 1];
            p += rotate(&k, angle, &prox) * bones[4 * f + b];
            local[1 + 4 * f + b] = p;
        }
    }
    let to_camera = pose.hand_to_camera();
    local.map(|v| to_camera.apply(&Point3::from(v)).coords.into())
}

/// Model (mm) → hand frame of an object held in the grasp: its longest axis along the hand's x,
/// turned about it by a random roll and tilted a little, its centre across the proximal
/// phalanges, its surface ~12 mm off the palm.
pub fn object_in_hand(model_m: &Mesh, rng: &mut SynthRng) -> RigidTransform {
    let (lo_m, hi_m) = model_m.bounds();
    let (lo, hi) = (lo_m.map(|v| v * 1000.0), hi_m.map(|v| v * 1000.0));
    let extent: [f64; 3] = std::array::from_fn(|i| hi[i] - lo[i]);
    let centre = Vector3::from_fn(|i, _| 0.5 * (lo[i] + hi[i]));
    let mut axes = [0usize, 1, 2];
    axes.sort_by(|&a, &b| extent[b].total_cmp(&extent[a]));
    // Model axes (longest, middle, shortest) → hand (x, y, z), kept a rotation.
    let mut m = hope_geom::nalgebra::Matrix3::zeros();
    for (row, &axis) in axes.iter().enumerate() {
        m[(row, axis)] = 1.0;
    }
    if m.determinant() < 0.0 {
        m[(2, axes[2])] = -1.0;
    }
    let align = Rotation3::from_matrix_unchecked(m);
    let roll =
        Rotation3::from_axis_angle(&Vector3::x_axis(), rng.range(0.0, std::f64::consts::TAU));
    let tilt = Rotation3::from_axis_angle(&Vector3::z_axis(), rng.range(-0.25, 0.25));
    let rotation = tilt * roll * align;
    let radius = 0.5 * extent[axes[1]];
    let target = Vector3::new(rng.range(-20.0, 0.0), rng.range(60.0, 80.0), radius + 12.0);
    RigidTransform::from_rotation(rotation, target - rotation * centre)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bones_keep_the_subjects_lengths_and_bends_stay_within_the_real_range() {
        let mut rng = SynthRng::new(11, &[]);
        for subject in 1..=6u32 {
            let bones = bone_lengths(subject, &mut rng);
            let pose = GraspPose::sample(&mut rng);
            let j = hand_joints(&pose, &bones);
            let d = |a: usize, b: usize| {
                let (p, q) = (Vector3::from(j[a]), Vector3::from(j[b]));
                (p - q).norm()
            };
            for (k, [parent, child]) in hope_geom::skeleton::HAND_BONES.iter().enumerate() {
                assert!((d(*parent, *child) - bones[k]).abs() < 1e-9, "bone {k}");
                if k % 4 == 0 || k % 4 == 3 {
                    let real = BONE_MM[subject as usize - 1][k];
                    assert!((bones[k] - real).abs() < 1e-12, "constant bone {k}");
                }
            }
            for (bends, tables) in pose.bends.iter().zip(&BEND_DEG) {
                for (bend, table) in bends.iter().zip(tables) {
                    assert!(*bend >= table[0] && *bend <= table[4]);
                }
            }
            assert!(
                pose.wrist.z >= HAND_DEPTH_P1_P99_MM[0] && pose.wrist.z <= HAND_DEPTH_P1_P99_MM[1]
            );
        }
    }

    #[test]
    fn a_finger_bent_at_its_pip_by_the_stated_angle_bends_by_it() {
        let mut rng = SynthRng::new(2, &[]);
        let mut pose = GraspPose::sample(&mut rng);
        pose.bends[2] = [0.0, 40.0, 0.0];
        let bones = bone_lengths(1, &mut rng);
        let j = hand_joints(&pose, &bones);
        let v = |a: usize, b: usize| Vector3::from(j[b]) - Vector3::from(j[a]);
        let (prox, mid) = (v(9, 10), v(10, 11));
        let angle = prox.angle(&mid).to_degrees();
        assert!((angle - 40.0).abs() < 1e-6, "{angle}");
    }

    #[test]
    fn the_object_sits_on_the_palmar_side_across_the_palm() {
        let mut rng = SynthRng::new(4, &[]);
        let model = crate::fpha::synth::object_model("juice_bottle").0;
        let pose = object_in_hand(&model, &mut rng);
        let centre = model
            .vertices
            .iter()
            .fold(Vector3::zeros(), |acc, v| acc + v.coords * 1000.0)
            / model.vertices.len() as f64;
        let c = pose.apply(&Point3::from(centre));
        assert!(c.z > 20.0 && c.y > 40.0 && c.y < 100.0, "{c}");
        // The bottle's long axis (model z) lies along the hand's x.
        let axis = pose.apply_vector(&Vector3::z());
        assert!(axis.x.abs() > 0.9, "{axis}");
    }
}
