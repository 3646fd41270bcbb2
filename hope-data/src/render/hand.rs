//! The hand as a mesh: capsules along the 20 bones (radii tapering towards the tips), a palm
//! slab between the wrist and the finger MCPs, and a forearm leaving the image behind the wrist.

use hope_geom::skeleton::HAND_BONES;

use crate::render::grasp::HandJoints;
use crate::render::mesh::{add, cross, normalize, sub, TriMesh};

/// Bone radius (mm) at the base of each finger's first phalanx, thumb … little.
pub const FINGER_RADIUS_MM: [f32; 5] = [10.5, 9.0, 9.0, 8.5, 7.5];
/// Radius at the tip, as a fraction of the base radius.
const TIP_TAPER: f32 = 0.75;
/// Palm thickness (mm).
pub const PALM_THICKNESS_MM: f32 = 22.0;
/// Forearm length drawn behind the wrist (mm) and its radii at the wrist and at the far end.
pub const FOREARM_MM: (f32, f32, f32) = (260.0, 25.0, 34.0);

fn f32v(p: [f64; 3]) -> [f32; 3] {
    p.map(|v| v as f32)
}

/// The hand (fingers and palm) and the forearm of `joints` (camera frame, mm), `scale` times the
/// default thickness.
pub fn hand_meshes(joints: &HandJoints, scale: f32) -> (TriMesh, TriMesh) {
    let j: Vec<[f32; 3]> = joints.iter().map(|&p| f32v(p)).collect();
    let mut hand = TriMesh::default();
    for (k, [parent, child]) in HAND_BONES.iter().enumerate() {
        let (finger, bone) = (k / 4, k % 4);
        let base = FINGER_RADIUS_MM[finger] * scale;
        let radius = |b: usize| base * (1.0 - (1.0 - TIP_TAPER) * b.saturating_sub(1) as f32 / 3.0);
        if bone == 0 && finger > 0 {
            continue; // wrist→MCP lies inside the palm
        }
        hand.add_capsule(j[*parent], j[*child], radius(bone), radius(bone + 1));
    }
    // Palm: wrist corners, then index … little MCPs.
    let radial = normalize(sub(j[5], j[17]));
    let d = sub(j[5], j[17]);
    let half_width = 0.4 * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let distal = normalize(sub(j[9], j[0]));
    let normal = normalize(cross(radial, distal));
    let polygon = [
        add(j[0], radial, half_width),
        j[5],
        j[9],
        j[13],
        j[17],
        add(j[0], radial, -half_width),
    ];
    hand.add_slab(&polygon, normal, PALM_THICKNESS_MM * scale);
    let mut forearm = TriMesh::default();
    let (length, r_wrist, r_far) = FOREARM_MM;
    let far = add(j[0], distal, -length);
    forearm.add_frustum(j[0], far, r_wrist * scale, r_far * scale);
    forearm.add_sphere(j[0], r_wrist * scale);
    (hand, forearm)
}
