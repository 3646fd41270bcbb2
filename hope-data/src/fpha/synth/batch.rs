//! Rendering a tree's frames in batches: consecutive sequences of one subject gathered, then
//! rendered and written as JPEGs on every core.

use std::path::PathBuf;

use hope_geom::skeleton::NUM_HAND_JOINTS;
use hope_geom::{Mesh, RigidTransform};

use super::{write, RENDER_JPEG_QUALITY};
use crate::error::{DataError, Result};
use crate::render::{
    encode_jpeg, frame_scene, PosedObject, RenderCamera, SequenceLook, SubjectLook,
};

/// A rendered frame to write: its file, the hand in the colour camera, the object (model mm →
/// colour camera) if one is drawn.
pub(super) struct RenderJob {
    pub path: PathBuf,
    pub joints: [[f64; 3]; NUM_HAND_JOINTS],
    pub object: Option<RigidTransform>,
    pub noise_seed: u64,
}

/// A sequence's frames to render: its look, its object (model, albedo) if one is drawn, and
/// its frames.
pub(super) struct RenderSequence {
    pub look: SequenceLook,
    pub object: Option<(Mesh, [f32; 3])>,
    pub jobs: Vec<RenderJob>,
}

/// Frames gathered from consecutive sequences before they are rendered together: rendered
/// sequence by sequence (6 frames), the two cores were busy ~1.15 of the time, waiting on each
/// other at every sequence's end.
pub(super) const RENDER_BATCH_FRAMES: usize = 240;

/// Renders and writes the frames of `sequences` (of one subject) on every core.
pub(super) fn render_frames(
    sequences: &[RenderSequence],
    subject: &SubjectLook,
    camera: &RenderCamera,
) -> Result<()> {
    let jobs: Vec<(&RenderSequence, &RenderJob)> = sequences
        .iter()
        .flat_map(|s| s.jobs.iter().map(move |j| (s, j)))
        .collect();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(jobs.len().max(1));
    std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| -> Result<()> {
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some(&(sequence, job)) = jobs.get(i) else {
                            return Ok(());
                        };
                        let posed = match (&sequence.object, &job.object) {
                            (Some((model_m, color)), Some(to_camera)) => Some(PosedObject {
                                model_m,
                                to_camera,
                                color: *color,
                            }),
                            _ => None,
                        };
                        let scene = frame_scene(
                            subject,
                            &sequence.look,
                            &job.joints,
                            posed,
                            job.noise_seed,
                        );
                        let jpeg = encode_jpeg(&scene.render(camera), RENDER_JPEG_QUALITY)
                            .map_err(|e| DataError::invalid(&job.path, e.to_string()))?;
                        write(&job.path, &jpeg)?;
                    }
                })
            })
            .collect();
        workers
            .into_iter()
            .map(|w| w.join().expect("a render worker panicked"))
            .collect::<Result<Vec<()>>>()
    })?;
    Ok(())
}
