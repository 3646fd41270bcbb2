//! The renderer against the rest of the toolkit: its projection is hope-geom's, depth order is
//! real, a seed gives the same tree, and a rendered tree reads, checks and prepares like any FPHA
//! tree.

use std::path::{Path, PathBuf};

use hope_data::fpha::index::COLOR_SIZE;
use hope_data::fpha::synth::{object_model, write_tree, SynthConfig, SynthImages};
use hope_data::fpha::{check, prepare, Index, Part, PrepareOptions};
use hope_data::render::background::Background;
use hope_data::render::mesh::TriMesh;
use hope_data::render::{
    bone_lengths, frame_scene, hand_joints, Canvas, GraspPose, PosedObject, RenderCamera,
    SequenceLook, Shading, SubjectLook,
};
use hope_data::rng::SynthRng;
use hope_data::Export;
use hope_geom::camera::FPHA_COLOR_INTRINSICS;
use hope_geom::nalgebra::{Point3, Vector3};
use hope_geom::{PinholeIntrinsics, RigidTransform};

/// `name` in a temporary folder that is removed with the guard.
fn temp(name: &str) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join(name);
    (tmp, dir)
}

/// hope-geom's projection of `p` into an image of `size` (the native pixel scaled about pixel
/// centres, as `RenderCamera::scaled` documents).
fn geom_pixel(p: [f64; 3], size: (u32, u32)) -> (f64, f64) {
    let uv = FPHA_COLOR_INTRINSICS
        .project(&Point3::from(p))
        .expect("in front");
    let [u, v] = hope_geom::camera::rescale_pixel([uv.x, uv.y], COLOR_SIZE, size);
    (u, v)
}

#[test]
fn a_rendered_joint_lands_where_hope_geom_projects_it() {
    let mut rng = SynthRng::new(21, &[]);
    for size in [COLOR_SIZE, (480, 270)] {
        let camera = RenderCamera::scaled(&FPHA_COLOR_INTRINSICS, COLOR_SIZE, size);
        for _ in 0..5 {
            let pose = GraspPose::sample(&mut rng);
            let joints = hand_joints(&pose, &bone_lengths(2, &mut rng));
            for &j in &[0usize, 4, 8, 12, 20] {
                let p = joints[j];
                let (u, v) = geom_pixel(p, size);
                if !PinholeIntrinsics::in_image(&hope_geom::nalgebra::Point2::new(u, v), size) {
                    continue;
                }
                // A small sphere at the joint: its covered pixels centre on the projection.
                let mut mesh = TriMesh::default();
                mesh.add_sphere(p.map(|x| x as f32), 2.0 * p[2] as f32 / camera.fx);
                let mut canvas = Canvas::new(size.0, size.1);
                canvas.draw_mesh(
                    &camera,
                    &mesh.vertices,
                    &mesh.faces,
                    &Shading {
                        color: [1.0; 3],
                        light: [0.0, 0.0, -1.0],
                        ambient: 1.0,
                    },
                );
                let (mut n, mut su, mut sv) = (0.0, 0.0, 0.0);
                for (i, &z) in canvas.inv_depth.iter().enumerate() {
                    if z > 0.0 {
                        n += 1.0;
                        su += (i % size.0 as usize) as f64;
                        sv += (i / size.0 as usize) as f64;
                    }
                }
                assert!(n > 0.0, "joint {j} drew nothing at {size:?}");
                let (cu, cv) = (su / n, sv / n);
                assert!(
                    (cu - u).abs() <= 1.0 && (cv - v).abs() <= 1.0,
                    "joint {j} at {size:?}: rendered ({cu:.2}, {cv:.2}), projected ({u:.2}, {v:.2})"
                );
            }
        }
    }
}

/// Unlit colours, so a pixel tells which surface is in front.
fn flat_look() -> SequenceLook {
    SequenceLook {
        background: Background::Gradient {
            colors: [[0.0; 3], [0.0; 3]],
            dir: [1.0, 0.0],
        },
        light: [0.0, 0.0, -1.0],
        ambient: 1.0,
        blur: false,
        noise: 0.0,
    }
}

#[test]
fn a_finger_in_front_of_the_object_hides_it_and_behind_it_is_hidden() {
    let size = (480, 270);
    let camera = RenderCamera::scaled(&FPHA_COLOR_INTRINSICS, COLOR_SIZE, size);
    let mut rng = SynthRng::new(5, &[]);
    let joints = loop {
        let pose = GraspPose::sample(&mut rng);
        let j = hand_joints(&pose, &bone_lengths(1, &mut rng));
        let (u, v) = geom_pixel(j[10], size);
        if u > 20.0 && v > 20.0 && u < 460.0 && v < 250.0 {
            break j;
        }
    };
    let subject = SubjectLook {
        skin: [1.0, 0.0, 0.0],
        sleeve: [0.0, 0.0, 1.0],
        thickness: 1.0,
    };
    let model = object_model("milk").0;
    let object_color = [0.0, 1.0, 0.0];
    let target = Vector3::from(joints[10]); // the index PIP
    let (u, v) = geom_pixel(joints[10], size);
    let pixel = 3 * (v.round() as usize * size.0 as usize + u.round() as usize);
    for (offset_mm, expected) in [(60.0, [255, 0, 0]), (-60.0, [0, 255, 0])] {
        // The model's centre on the ray through the joint, `offset_mm` farther than the joint.
        let centre = target * (1.0 + offset_mm / target.norm());
        let to_camera = RigidTransform::from_translation(centre);
        let scene = frame_scene(
            &subject,
            &flat_look(),
            &joints,
            Some(PosedObject {
                model_m: &model,
                to_camera: &to_camera,
                color: object_color,
            }),
            0,
        );
        let canvas = scene.render(&camera);
        assert_eq!(
            &canvas.rgb[pixel..pixel + 3],
            &expected,
            "object {offset_mm} mm behind the finger"
        );
    }
}

fn tree_config(seed: u64) -> SynthConfig {
    SynthConfig {
        subjects: vec![1, 2],
        actions: vec!["put_salt".into(), "charge_cell_phone".into()],
        sequences: 3,
        frames: 4,
        images: SynthImages::Render,
        size: (96, 54),
        quirks: false,
        seed,
    }
}

fn files(root: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((
                    p.strip_prefix(root).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn a_seed_gives_the_same_tree_and_another_seed_another() {
    let ((_ta, a), (_tb, b), (_tc, c)) = (temp("det-a"), temp("det-b"), temp("det-c"));
    write_tree(&a, &tree_config(9)).unwrap();
    write_tree(&b, &tree_config(9)).unwrap();
    write_tree(&c, &tree_config(10)).unwrap();
    let (fa, fb, fc) = (files(&a), files(&b), files(&c));
    assert_eq!(fa.len(), fb.len());
    assert!(fa == fb, "two trees of one seed differ");
    let image = |f: &[(PathBuf, Vec<u8>)]| {
        f.iter()
            .find(|(p, _)| p.ends_with("Subject_1/put_salt/2/color/color_0001.jpeg"))
            .unwrap()
            .1
            .clone()
    };
    assert_ne!(image(&fa), image(&fc));
}

#[test]
fn a_rendered_tree_reads_checks_and_prepares_like_any_fpha_tree() {
    let (_tmp, root) = temp("tree");
    let config = tree_config(3);
    let report = write_tree(&root, &config).unwrap();
    assert_eq!(report.frames, 2 * 2 * 3 * 4);
    let checked = check(&root).unwrap();
    assert!(!checked.has_errors(), "{checked:?}");
    let index = Index::build(&root).unwrap();
    let prepared = prepare(&index, &PrepareOptions::default(), |_| {}).unwrap();
    assert!(prepared.skipped.is_empty(), "{:?}", prepared.skipped);
    // put_salt has poses (2 subjects × 3 sequences × 4 frames); charge_cell_phone is hand-only.
    assert_eq!(prepared.frames(), 2 * 3 * 4);
    let test = &prepared.parts[&Part::Test];
    let img = image::open(&test.images[0]).unwrap();
    assert_eq!((img.width(), img.height()), config.size);
    // The image carries a signal: the hand is not the background.
    let rgb = img.to_rgb8();
    let distinct: std::collections::HashSet<[u8; 3]> = rgb.pixels().map(|p| p.0).collect();
    assert!(distinct.len() > 50);
    let _ = std::fs::remove_dir_all(root);
}

#[test]
fn a_rendered_ho3d_tree_shows_its_annotated_hand_where_prepare_projects_it() {
    use hope_data::ho3d::prepare::prepare as prepare_ho3d;
    use hope_data::ho3d::synth::{write_tree as write_ho3d, SynthConfig, HO3D_IMAGE_SIZE};
    let (_tmp, root) = temp("ho3d");
    write_ho3d(
        &root,
        &SynthConfig {
            quirks: false,
            render: true,
            ..SynthConfig::tiny()
        },
    )
    .unwrap();
    let index = hope_data::ho3d::Index::build(&root).unwrap();
    let prepared = prepare_ho3d(&index, &Default::default(), |_| {}).unwrap();
    let train = &prepared.parts[&Part::Train];
    let mut on_the_hand = 0;
    for (f, image) in train.images.iter().enumerate() {
        let img = image::open(image).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), HO3D_IMAGE_SIZE);
        // The middle finger's PIP (HOPE node 10), as prepare projects it, is drawn in skin
        // (red channel above blue: every skin tone) unless the box hides it.
        let (u, v) = (
            train.points2d[(f * 29 + 10) * 2],
            train.points2d[(f * 29 + 10) * 2 + 1],
        );
        if u >= 0.0 && v >= 0.0 && u < 640.0 && v < 480.0 {
            let p = img.get_pixel(u.round() as u32, v.round() as u32).0;
            on_the_hand += usize::from(p[0] > p[2] + 5);
        }
    }
    assert!(
        on_the_hand * 2 > train.images.len(),
        "{on_the_hand} of {}",
        train.images.len()
    );
    let _ = std::fs::remove_dir_all(root);
}

#[test]
fn a_rendered_obman_tree_has_a_frame_for_every_meta() {
    let ((_tr, root), (_ts, shapenet)) = (temp("obman"), temp("shapenet"));
    let config = hope_data::obman::SynthConfig {
        frames: 3,
        render: true,
        ..hope_data::obman::SynthConfig::tiny(&shapenet)
    };
    let n = hope_data::obman::write_tree(&root, &config).unwrap().frames;
    let frames = hope_data::obman::Index::build(&root).unwrap().frames;
    assert_eq!(frames.len(), n);
    for f in &frames {
        let img = image::open(&f.rgb).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), hope_data::obman::OBMAN_IMAGE_SIZE);
        let distinct: std::collections::HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
        assert!(distinct.len() > 20, "{}", f.rgb.display());
    }
    let _ = std::fs::remove_dir_all(root);
    let _ = std::fs::remove_dir_all(shapenet);
}
