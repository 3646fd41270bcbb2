//! The printed label on one side of a rendered object, so that its pose can be seen.
//!
//! The synthetic models are elliptical bottles ([`crate::fpha::synth::bottle`]), held at a
//! random roll about their long axis. Evenly coloured, a bottle looks the same after half a
//! turn about that axis, which swaps its box corners in pairs: the 8-corner annotation is then
//! not a function of the image, and a network trained on it with MSE learns the average of the
//! two assignments (measured on a seed-77 tree: its corners were as far from the true ones as
//! from the half-turned ones, 74.7 against 74.8 mm). Real FPHA objects carry printed labels that
//! break the symmetry; here the faces on one side of the model's body get a second colour.
//!
//! The label is defined in the model frame: faces whose centroid lies on the `+x` side of the
//! model's bounding-box centre and within [`LABEL_BAND`] of its `z` extent.

use hope_geom::Mesh;

/// The label's band along the model's `z` axis, as fractions of its extent from the bottom
/// (below a bottle's neck, which starts at 0.65 of its height).
pub const LABEL_BAND: (f64, f64) = (0.15, 0.6);

/// The label's albedo: the body's complement, so that the two differ by at least 0.1 on some
/// channel; a body whose channels are all within 0.05 of mid-grey (its complement too close)
/// gets a quarter of its own albedo instead.
pub fn label_color(body: [f32; 3]) -> [f32; 3] {
    let complement = body.map(|c| 1.0 - c);
    let apart = body
        .iter()
        .zip(&complement)
        .any(|(a, b)| (a - b).abs() >= 0.1);
    if apart {
        complement
    } else {
        body.map(|c| 0.25 * c)
    }
}

/// The model's faces split into (body, label), each in the model's order.
pub fn split_label_faces(model: &Mesh) -> (Vec<[u32; 3]>, Vec<[u32; 3]>) {
    let (lo, hi) = model.bounds();
    let centre_x = 0.5 * (lo[0] + hi[0]);
    let z_range = (
        lo[2] + LABEL_BAND.0 * (hi[2] - lo[2]),
        lo[2] + LABEL_BAND.1 * (hi[2] - lo[2]),
    );
    model.faces.iter().partition(|face| {
        let centroid = |k: usize| {
            face.iter()
                .map(|&i| model.vertices[i as usize][k])
                .sum::<f64>()
                / 3.0
        };
        let (x, z) = (centroid(0), centroid(2));
        !(x > centre_x && z >= z_range.0 && z <= z_range.1)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fpha::synth::object_model;

    #[test]
    fn the_label_covers_one_side_of_each_bottles_body() {
        for object in ["juice_bottle", "milk", "liquid_soap", "salt"] {
            let (model, _) = object_model(object);
            let (body, label) = split_label_faces(&model);
            assert_eq!(body.len() + label.len(), model.faces.len(), "{object}");
            assert!(
                label.len() >= model.faces.len() / 8,
                "{object}: {}",
                label.len()
            );
            // All on the +x side, so half a turn about z puts the label where the body was.
            for face in &label {
                let x: f64 = face.iter().map(|&i| model.vertices[i as usize].x).sum();
                assert!(x > 0.0, "{object}: a label face on the -x side");
            }
        }
    }

    /// Before the label, the two renders were equal up to the tessellation's edges.
    #[test]
    fn half_a_turn_about_the_bottles_axis_changes_its_image() {
        use crate::render::{
            frame_scene, hand_joints, object_color, GraspPose, PosedObject, RenderCamera,
            SequenceLook, SubjectLook,
        };
        use crate::rng::SynthRng;
        use hope_geom::camera::FPHA_COLOR_INTRINSICS;
        use hope_geom::nalgebra::{Matrix3, Rotation3, Vector3};
        use hope_geom::RigidTransform;

        let size = (256, 144);
        let camera = RenderCamera::scaled(&FPHA_COLOR_INTRINSICS, (1920, 1080), size);
        let mut rng = SynthRng::new(3, &[]);
        let pose = GraspPose::sample(&mut rng);
        let joints = hand_joints(&pose, &crate::render::bone_lengths(1, &mut rng));
        let (model, _) = object_model("juice_bottle");
        // Upright 400 mm in front of the camera (model z up the image), its +x side, where the
        // label is, facing the camera.
        let upright = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, -1.0, -1.0, 0.0, 0.0);
        let to_camera = RigidTransform::from_rotation(
            Rotation3::from_matrix_unchecked(upright),
            Vector3::new(0.0, 0.0, 400.0),
        );
        let half_turn = RigidTransform::from_rotation(
            Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI),
            Vector3::zeros(),
        );
        let look = SequenceLook {
            blur: false,
            noise: 0.0,
            ..SequenceLook::sample(&mut rng, size)
        };
        let render = |to_camera: &RigidTransform| {
            let object = PosedObject {
                model_m: &model,
                to_camera,
                color: object_color("juice_bottle"),
            };
            let scene = frame_scene(
                &SubjectLook::of_subject(1, 3),
                &look,
                &joints,
                Some(object),
                0,
            );
            scene.render(&camera).rgb
        };
        let (a, b) = (render(&to_camera), render(&to_camera.compose(&half_turn)));
        let changed = a
            .chunks(3)
            .zip(b.chunks(3))
            .filter(|(p, q)| p.iter().zip(q.iter()).any(|(x, y)| x.abs_diff(*y) > 40))
            .count();
        assert!(changed > 200, "{changed} pixels changed");
    }

    #[test]
    fn the_label_colour_differs_from_the_body() {
        for body in [
            [0.95, 0.55, 0.1],
            [0.92, 0.92, 0.95],
            [0.5, 0.5, 0.5],
            [0.0; 3],
        ] {
            let label = label_color(body);
            let apart = (0..3).any(|k| (label[k] - body[k]).abs() >= 0.1);
            assert!(apart, "{body:?} → {label:?}");
        }
    }
}
