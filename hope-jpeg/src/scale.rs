//! DCT-domain downscaling: libjpeg decodes at 1/2, 1/4 or 1/8 of the size from fewer DCT
//! coefficients, which is much cheaper than decoding in full and resizing. What Pillow's
//! `Image.draft("RGB", size)` asks for ([`Scale::draft`]); not what the official HOPE-Net
//! preprocessing does (torchvision's `Resize` decodes in full), so its pixels differ.

/// The scale a JPEG is decoded at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Scale {
    /// Full size (what Pillow decodes without `draft`).
    #[default]
    Full,
    /// 1/2 of each side, rounded up.
    Half,
    /// 1/4 of each side, rounded up.
    Quarter,
    /// 1/8 of each side, rounded up.
    Eighth,
}

impl Scale {
    /// All scales, largest first.
    pub const ALL: [Scale; 4] = [Scale::Full, Scale::Half, Scale::Quarter, Scale::Eighth];

    /// The denominator: each side is divided by it (rounded up).
    pub fn denominator(self) -> u32 {
        match self {
            Scale::Full => 1,
            Scale::Half => 2,
            Scale::Quarter => 4,
            Scale::Eighth => 8,
        }
    }

    /// Pillow's `draft` choice for an image of `size` read for `target` (both `(width,
    /// height)`): the smallest scale whose output is still at least `target` on both sides
    /// (`JpegImagePlugin.draft`: the largest of 8, 4, 2, 1 not above
    /// `min(w // tw, h // th)`).
    pub fn draft(size: (u32, u32), target: (u32, u32)) -> Scale {
        let ratio = (size.0 / target.0.max(1)).min(size.1 / target.1.max(1));
        Scale::ALL
            .into_iter()
            .rev()
            .find(|s| ratio >= s.denominator())
            .unwrap_or(Scale::Full)
    }

    /// The output size of an image of `size` at this scale (each side rounded up, as libjpeg).
    pub fn apply(self, size: (u32, u32)) -> (u32, u32) {
        let d = self.denominator();
        (size.0.div_ceil(d), size.1.div_ceil(d))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draft_keeps_at_least_the_target() {
        assert_eq!(Scale::draft((1920, 1080), (224, 224)), Scale::Quarter);
        assert_eq!(Scale::draft((1920, 1080), (128, 128)), Scale::Eighth);
        assert_eq!(Scale::draft((1920, 1080), (600, 600)), Scale::Full);
        assert_eq!(Scale::draft((640, 480), (224, 224)), Scale::Half);
        assert_eq!(Scale::Quarter.apply((1920, 1080)), (480, 270));
        assert_eq!(Scale::Eighth.apply((1921, 1081)), (241, 136));
        for size in [(1920, 1080), (640, 480), (333, 227)] {
            let out = Scale::draft(size, (224, 224)).apply(size);
            assert!(
                out.0 >= 224 && out.1 >= 224 || size.1 < 448,
                "{size:?} → {out:?}"
            );
        }
    }
}
