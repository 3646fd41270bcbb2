//! One frame: a background, a hand with its forearm, an optional object, a light; rendered into a
//! [`Canvas`] and encoded as JPEG.

use crate::error::{DataError, Result};
use crate::render::background::Background;
use crate::render::camera::RenderCamera;
use crate::render::mesh::TriMesh;
use crate::render::raster::{Canvas, Shading};
use crate::rng::SynthRng;

/// What a frame shows.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Behind everything.
    pub background: Background,
    /// Meshes (camera frame) with their shading.
    pub meshes: Vec<(TriMesh, Shading)>,
    /// A 3×3 box blur after drawing.
    pub blur: bool,
    /// Standard deviation of per-pixel noise, in 8-bit levels (0 for none).
    pub noise: f32,
    /// Seed of that noise.
    pub noise_seed: u64,
}

impl Scene {
    /// Draws the frame.
    pub fn render(&self, camera: &RenderCamera) -> Canvas {
        let mut canvas = Canvas::new(camera.width, camera.height);
        self.background.paint(&mut canvas);
        for (mesh, shading) in &self.meshes {
            canvas.draw_mesh(camera, &mesh.vertices, &mesh.faces, shading);
        }
        if self.blur {
            box_blur(&mut canvas);
        }
        if self.noise > 0.0 {
            add_noise(&mut canvas, self.noise, self.noise_seed);
        }
        canvas
    }
}

/// 3×3 box blur of the colour (edges clamp): a horizontal then a vertical sum of three, each a
/// pass over whole rows.
fn box_blur(canvas: &mut Canvas) {
    let (w, h) = (canvas.width as usize, canvas.height as usize);
    if w < 2 || h < 2 {
        return;
    }
    let stride = 3 * w;
    let mut sums = vec![0u16; canvas.rgb.len()];
    for (src, dst) in canvas
        .rgb
        .chunks_exact(stride)
        .zip(sums.chunks_exact_mut(stride))
    {
        for c in 0..3 {
            dst[c] = 2 * u16::from(src[c]) + u16::from(src[3 + c]);
            let last = stride - 3 + c;
            dst[last] = 2 * u16::from(src[last]) + u16::from(src[last - 3]);
        }
        let inner = &mut dst[3..stride - 3];
        for (i, d) in inner.iter_mut().enumerate() {
            *d = u16::from(src[i]) + u16::from(src[i + 3]) + u16::from(src[i + 6]);
        }
    }
    for y in 0..h {
        let (up, down) = (y.saturating_sub(1), (y + 1).min(h - 1));
        let (u, m, d) = (
            &sums[up * stride..(up + 1) * stride],
            &sums[y * stride..(y + 1) * stride],
            &sums[down * stride..(down + 1) * stride],
        );
        let out = &mut canvas.rgb[y * stride..(y + 1) * stride];
        for i in 0..stride {
            let total = u32::from(u[i]) + u32::from(m[i]) + u32::from(d[i]);
            out[i] = ((total * 7282 + 32768) >> 16) as u8; // ≈ total / 9, rounded
        }
    }
}

/// Values of approximately N(0, 1) (a sum of four uniforms), scaled by 16, for [`add_noise`].
fn noise_table() -> &'static [i8; 1 << 16] {
    static TABLE: std::sync::OnceLock<Box<[i8; 1 << 16]>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut rng = SynthRng::new(0x006e_6f69_7365, &[]);
        let mut t = Box::new([0i8; 1 << 16]);
        for v in t.iter_mut() {
            let bits = rng.next_u64();
            let s: i32 = (0..4).map(|i| ((bits >> (16 * i)) & 0xffff) as i32).sum();
            // Four uniforms on [0, 65535]: mean 131070, std 37837.
            *v = ((s - 131_070) as f32 / 37_837.0 * 16.0)
                .round()
                .clamp(-127.0, 127.0) as i8;
        }
        t
    })
}

/// Adds approximately Gaussian noise of standard deviation `sigma` (8-bit levels): each row reads
/// a run of a fixed table of normal values from a random offset.
fn add_noise(canvas: &mut Canvas, sigma: f32, seed: u64) {
    let table = noise_table();
    let mut rng = SynthRng::new(seed, &[0x006e_6f69_7365]);
    let k = sigma / 16.0;
    let stride = 3 * canvas.width as usize;
    if stride == 0 {
        return;
    }
    for row in canvas.rgb.chunks_exact_mut(stride) {
        let start = rng.below(table.len());
        for (i, px) in row.iter_mut().enumerate() {
            let n = table[(start + i) & (table.len() - 1)];
            *px = (f32::from(*px) + f32::from(n) * k).clamp(0.0, 255.0) as u8;
        }
    }
}

/// JPEG of a canvas (4:2:0 chroma, as cameras write).
pub fn encode_jpeg(canvas: &Canvas, quality: u8) -> Result<Vec<u8>> {
    let mut out = Vec::with_capacity(canvas.rgb.len() / 8);
    let (w, h) = (canvas.width, canvas.height);
    let (Ok(w16), Ok(h16)) = (u16::try_from(w), u16::try_from(h)) else {
        return Err(DataError::invalid(
            "rendered frame",
            format!("{w}×{h} is larger than JPEG's 65535×65535"),
        ));
    };
    jpeg_encoder::Encoder::new(&mut out, quality)
        .encode(&canvas.rgb, w16, h16, jpeg_encoder::ColorType::Rgb)
        .map_err(|e| DataError::invalid("rendered frame", format!("JPEG encoding: {e}")))?;
    Ok(out)
}
