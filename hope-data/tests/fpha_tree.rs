//! End to end on a tiny FPHA-format tree written by the tests themselves.

use std::path::PathBuf;

use hope_data::fpha::synth::{write_tree, SynthConfig};
use hope_data::fpha::{check, prepare, Index, Part, PrepareOptions, SplitKind};
use hope_data::Export;
use hope_data::HopeSplit;
use hope_geom::ObbMethod;

/// A tiny tree in a temporary folder, removed with the guard.
fn tree(
    name: &str,
) -> (
    tempfile::TempDir,
    PathBuf,
    hope_data::fpha::synth::SynthReport,
) {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join(name);
    let report = write_tree(&root, &SynthConfig::tiny()).unwrap();
    (tmp, root, report)
}

#[test]
fn index_is_sorted_and_complete() {
    let (_tmp, root, report) = tree("index");
    let index = Index::build(&root).unwrap();
    assert_eq!(index.frames.len(), report.frames);
    // 2 subjects × 3 actions × 3 sequences.
    assert_eq!(index.sequences.len(), 18);
    let keys: Vec<_> = index.sequences.iter().map(|s| s.key.clone()).collect();
    let mut sorted = keys.clone();
    sorted.sort();
    assert_eq!(keys, sorted);
    assert!(index
        .sequences
        .iter()
        .filter(|s| s.object.is_some())
        .all(|s| s.object_pose.is_some()));
    assert!(index.ignored.is_empty(), "{:?}", index.ignored);
}

#[test]
fn prepare_skips_and_reports_missing_annotations() {
    let (_tmp, root, report) = tree("prepare");
    let index = Index::build(&root).unwrap();
    let prepared = prepare(&index, &PrepareOptions::default(), |_| {}).unwrap();
    assert_eq!(
        prepared.frames() + prepared.skipped.len(),
        report.object_frames
    );
    assert_eq!(prepared.skipped.len(), report.frames_missing_annotation);
    assert!(
        prepared
            .skipped
            .iter()
            .any(|s| s.reason.contains("object_pose.txt")),
        "{:?}",
        prepared.skipped
    );
    assert!(prepared.skipped.iter().all(|s| s.image.exists()));
    // HOPE split: sequence 1 = val, 3 = test, 2 = train; 2 objects × 2 subjects × 6 frames each.
    let n = |p: Part| prepared.parts[&p].images.len();
    assert_eq!(
        n(Part::Train) + n(Part::Val) + n(Part::Test),
        prepared.frames()
    );
    assert!(n(Part::Train) > 0 && n(Part::Val) > 0 && n(Part::Test) > 0);
    assert_eq!(prepared.models.len(), 2);

    // Strict mode turns the first skipped frame into an error naming the image.
    let strict = PrepareOptions {
        strict: true,
        ..Default::default()
    };
    let err = prepare(&index, &strict, |_| {}).unwrap_err().to_string();
    assert!(err.contains("color_") && err.contains("--strict"), "{err}");

    // Written files read back identically.
    let out = root.join("out");
    let files = prepared.write_npy(&out).unwrap();
    assert_eq!(files.len(), 9);
    for part in Part::ALL {
        let split = HopeSplit::load(&out, part.name()).unwrap();
        assert_eq!(split.images, prepared.parts[&part].images);
        assert_eq!(split.points3d, prepared.parts[&part].points3d);
        assert_eq!(split.points2d, prepared.parts[&part].points2d);
        assert!(split.images.iter().all(|p| p.contains("Video_files")));
    }
}

#[test]
fn corners_keep_their_meaning_in_every_frame() {
    // The distance between corners 0 and 7 (a body diagonal) is the same in every frame of an
    // object, for every box method.
    let (_tmp, root, _) = tree("corners");
    let index = Index::build(&root).unwrap();
    for obb in ObbMethod::ALL {
        let prepared = prepare(
            &index,
            &PrepareOptions {
                obb,
                ..Default::default()
            },
            |_| {},
        )
        .unwrap();
        let train = &prepared.parts[&Part::Train];
        let diag = |f: usize| {
            let p = |k: usize| &train.points3d[(f * 29 + k) * 3..(f * 29 + k) * 3 + 3];
            (0..3)
                .map(|c| (p(21)[c] - p(28)[c]).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let by_object: Vec<f64> = (0..train.images.len())
            .filter(|&f| train.images[f].contains("salt"))
            .map(diag)
            .collect();
        assert!(!by_object.is_empty());
        for d in &by_object {
            assert!(
                (d - by_object[0]).abs() < 1e-3,
                "{obb}: {d} vs {}",
                by_object[0]
            );
        }
    }
}

#[test]
fn splits() {
    let (_tmp, root, report) = tree("splits");
    let index = Index::build(&root).unwrap();
    for split in [SplitKind::Action, SplitKind::CrossSubject] {
        let p = prepare(
            &index,
            &PrepareOptions {
                split,
                ..Default::default()
            },
            |_| {},
        )
        .unwrap();
        assert!(p.parts[&Part::Val].images.is_empty());
        assert_eq!(
            p.frames() + p.skipped.len() + p.frames_not_in_split,
            report.object_frames,
            "{split}"
        );
    }
}

#[test]
fn check_reports_quirks_and_fails_on_malformed_files() {
    let (_tmp, root, _) = tree("check");
    let report = check(&root).unwrap();
    assert!(!report.has_errors(), "{:?}", report.errors);
    assert_eq!(report.empty_files.len(), 1);
    assert_eq!(report.crlf_files.len(), 1);
    assert_eq!(report.missing_poses.len(), 1);
    assert_eq!(report.missing_skeleton.len(), 6 + 2);
    assert_eq!(report.bones.len(), 2);
    // Fixed bones have zero spread in the synthetic data, like the real data's fixed bones.
    assert!(report.bones[&1][0].std < 1e-3, "{:?}", report.bones[&1][0]);
    let text = report.to_text();
    assert!(
        text.contains("CRLF files (1)") && text.ends_with("OK\n"),
        "{text}"
    );

    // Break a skeleton line: the check fails, naming file and line.
    let bad = root.join("Hand_pose_annotation_v1/Subject_2/put_salt/2/skeleton.txt");
    let text = std::fs::read_to_string(&bad)
        .unwrap()
        .replacen(" ", " x", 1);
    std::fs::write(&bad, text).unwrap();
    let report = check(&root).unwrap();
    assert!(report.has_errors());
    assert!(
        report.errors[0].contains("put_salt/2/skeleton.txt:1:"),
        "{}",
        report.errors[0]
    );
}

#[test]
fn partial_trees_are_checked() {
    let (_tmp, root, _) = tree("partial");
    std::fs::remove_dir_all(root.join("Video_files")).unwrap();
    std::fs::remove_dir_all(root.join("Object_6D_pose_annotation_v1_1")).unwrap();
    let report = check(&root).unwrap();
    assert!(
        report.absent.contains(&"Video_files")
            && report.absent.contains(&"Object_6D_pose_annotation_v1_1")
    );
    assert_eq!(report.sequences_without_video, 18);
    assert!(!report.has_errors());
    assert!(check(&root.join("nope")).is_err());
}

/// `prepare` on several threads writes the files a one-thread pass writes, byte for byte, with
/// the same skips in the same order (quirks on, more sequences than one parallel round).
#[test]
fn prepare_on_many_threads_equals_one_thread() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("threads");
    let config = SynthConfig {
        subjects: vec![1, 2, 3, 4],
        frames: 4,
        ..SynthConfig::tiny()
    };
    write_tree(&root, &config).unwrap();
    let index = Index::build(&root).unwrap();
    assert!(index.sequences.len() > 32, "{}", index.sequences.len());
    let options = PrepareOptions {
        obb: ObbMethod::MinVolume,
        ..Default::default()
    };
    let run = |threads: usize, out: &str| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let prepared = pool.install(|| prepare(&index, &options, |_| {}).unwrap());
        let dir = tmp.path().join(out);
        prepared.write(&dir).unwrap();
        (prepared, dir)
    };
    let (one, one_dir) = run(1, "one");
    let (many, many_dir) = run(4, "many");
    assert!(!one.skipped.is_empty());
    assert_eq!(one.skipped, many.skipped);
    assert_eq!(one.models, many.models);
    let mut files: Vec<_> = std::fs::read_dir(&one_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    files.sort();
    assert!(files.len() >= 9, "{files:?}");
    for f in files {
        let a = std::fs::read(one_dir.join(&f)).unwrap();
        let b = std::fs::read(many_dir.join(&f)).unwrap();
        assert!(a == b, "{f:?} differs between 1 and 4 threads");
    }
}
