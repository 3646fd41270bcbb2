//! Protocol 2's bytes: numpy writes an array's data as `_codecs.encode(text, 'latin1')`, where
//! `text` is stored as UTF-8 whose code points are all ≤ 0xFF. Decoding turns each code point
//! back into one byte: ASCII as is, `C2 xx` / `C3 xx` into one byte ≥ 0x80.
//!
//! Array data is about half bytes above 0x7F, so branching on the data would mispredict at every
//! other byte: both decoders here use masks. The portable one works on eight bytes at a time in
//! a `u64`; on x86-64 CPUs with SSSE3 (all but the first generations) sixteen at a time in SSE
//! registers, with a table lookup and one byte shuffle to drop the continuation bytes. Both
//! validate as they go and give the same bytes; a test checks them against each other.

/// Decodes `raw` (UTF-8 text whose code points are all ≤ 0xFF) and appends one byte per code
/// point to `out`. `false`, with `out` unchanged, when `raw` is not such text.
pub(super) fn latin1_from_utf8(raw: &[u8], out: &mut Vec<u8>) -> bool {
    #[cfg(target_arch = "x86_64")]
    if raw.len() >= x86::MIN_LEN && std::arch::is_x86_feature_detected!("ssse3") {
        // SAFETY: the CPU has SSSE3 (checked on the line above).
        return unsafe { x86::latin1_from_utf8(raw, out) };
    }
    portable(raw, out)
}

/// [`latin1_from_utf8`] without SIMD.
fn portable(raw: &[u8], out: &mut Vec<u8>) -> bool {
    if !ends_valid(raw) || !pairs_valid(raw) {
        return false;
    }
    let base = out.len();
    out.resize(base + raw.len() + 8, 0);
    let kept = decode_swar(raw, &mut out[base..]);
    out.truncate(base + kept);
    true
}

fn is_cont(b: u8) -> bool {
    b & 0xC0 == 0x80
}

/// The text neither starts with a continuation byte nor ends with a lead byte.
fn ends_valid(raw: &[u8]) -> bool {
    match (raw.first(), raw.last()) {
        (Some(&first), Some(&last)) => !is_cont(first) && last < 0xC0,
        _ => true,
    }
}

/// Every pair of neighbours is valid: a continuation byte exactly after each lead byte, and only
/// the lead bytes C2 and C3 (U+0080..U+00FF). Without branches, so that it vectorises.
fn pairs_valid(raw: &[u8]) -> bool {
    let pairs = raw.iter().zip(raw.get(1..).unwrap_or_default());
    !pairs.fold(false, |bad, (&a, &b)| {
        bad | ((a >= 0xC0) != is_cont(b)) | ((a >= 0xC0) & (a & 0xFE != 0xC2))
    })
}

/// Decodes validated text into `dst` (at least `raw.len() + 8` bytes) and returns the bytes
/// written. A continuation byte at the start of `raw` (whose lead came before) is skipped.
fn decode_swar(raw: &[u8], dst: &mut [u8]) -> usize {
    // Every byte that is not a continuation yields one output byte: ASCII as is, a lead byte
    // with its continuation. Eight bytes at a time, with bit masks.
    const HIGH: u64 = 0x8080_8080_8080_8080;
    let mut o = 0;
    let mut chunks = raw.chunks_exact(8);
    let mut offset = 0;
    for chunk in &mut chunks {
        let w = u64::from_le_bytes(chunk.try_into().expect("8 bytes"));
        let after = raw.get(offset + 8).copied().unwrap_or(0);
        offset += 8;
        // Byte k of `next` is byte k + 1 of the input.
        let next = (w >> 8) | (u64::from(after) << 56);
        // Bit 7 of byte k: byte k is 11xx_xxxx (lead) / 10xx_xxxx (continuation).
        let lead = w & (w << 1) & HIGH;
        let cont = w & !(w << 1) & HIGH;
        let lead_bytes = (lead >> 7) * 0xFF;
        let decoded = ((w & 0x0303_0303_0303_0303) << 6) | (next & 0x3F3F_3F3F_3F3F_3F3F);
        let value = ((decoded & lead_bytes) | (w & !lead_bytes)).to_le_bytes();
        if cont == 0 {
            dst[o..o + 8].copy_from_slice(&value);
            o += 8;
            continue;
        }
        // Compaction: byte k goes to j = the bytes kept before it (≤ k ≤ 7, so `j & 7` = j and
        // needs no bounds check).
        let out = &mut dst[o..o + 8];
        let mut j = 0;
        for (k, &v) in value.iter().enumerate() {
            out[j & 7] = v;
            j += usize::from(cont >> (8 * k + 7) & 1 == 0);
        }
        o += j;
    }
    let rest = chunks.remainder();
    for (k, &a) in rest.iter().enumerate() {
        let b = rest.get(k + 1).copied().unwrap_or(0);
        dst[o] = if a >= 0xC0 {
            ((a & 0x03) << 6) | (b & 0x3F)
        } else {
            a
        };
        o += usize::from(!is_cont(a));
    }
    o
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    /// Shorter texts go to the portable decoder (a block needs 17 bytes: its 16 and the next).
    pub(super) const MIN_LEN: usize = 32;

    /// For each 8-bit mask of continuation bytes: the positions of the bytes kept, in order
    /// (then 0x80, which the shuffle turns into zeros).
    static KEEP: [[u8; 8]; 256] = keep_table();
    /// For each mask: how many bytes are kept.
    static KEPT: [u8; 256] = kept_table();

    const fn keep_table() -> [[u8; 8]; 256] {
        let mut table = [[0x80; 8]; 256];
        let mut mask = 0;
        while mask < 256 {
            let (mut j, mut k) = (0, 0);
            while k < 8 {
                if mask >> k & 1 == 0 {
                    table[mask][j] = k as u8;
                    j += 1;
                }
                k += 1;
            }
            mask += 1;
        }
        table
    }

    const fn kept_table() -> [u8; 256] {
        let mut table = [0; 256];
        let mut mask = 0;
        while mask < 256 {
            table[mask] = 8 - (mask as u8).count_ones() as u8;
            mask += 1;
        }
        table
    }

    /// [`super::latin1_from_utf8`], sixteen bytes at a time.
    ///
    /// # Safety
    /// The CPU must support SSSE3. Every load and store goes through a bounds-checked
    /// `&[u8; 16]` / `&mut [u8; 16]`.
    #[target_feature(enable = "ssse3")]
    pub(super) unsafe fn latin1_from_utf8(raw: &[u8], out: &mut Vec<u8>) -> bool {
        let base = out.len();
        // Each block stores 16 bytes at `o ≤ i` and at most `o + 8`: 16 bytes of room past the
        // input's length suffice.
        out.resize(base + raw.len() + 16, 0);
        let dst = &mut out[base..];
        let splat = |b: u8| _mm_set1_epi8(b as i8);
        let (c0, c80, fe, c2, x3f) = (
            splat(0xC0),
            splat(0x80),
            splat(0xFE),
            splat(0xC2),
            splat(0x3F),
        );
        let high_half = _mm_set_epi64x(0x0808_0808_0808_0808, 0);
        let mut bad = _mm_setzero_si128();
        let (mut i, mut o) = (0, 0);
        while i + 17 <= raw.len() {
            let w: &[u8; 16] = raw[i..i + 16].try_into().expect("16 bytes");
            let n: &[u8; 16] = raw[i + 1..i + 17].try_into().expect("16 bytes");
            // SAFETY: 16-byte reads of 16-byte arrays (unaligned loads).
            let (w, n) = unsafe {
                (
                    _mm_loadu_si128(w.as_ptr().cast()),
                    _mm_loadu_si128(n.as_ptr().cast()),
                )
            };
            // Byte k of `n` is byte k + 1 of the input.
            let lead = _mm_cmpeq_epi8(_mm_max_epu8(w, c0), w); // ≥ 0xC0
            let cont = _mm_cmpeq_epi8(_mm_and_si128(w, c0), c80); // 10xx_xxxx
            let next_cont = _mm_cmpeq_epi8(_mm_and_si128(n, c0), c80);
            // A continuation exactly after each lead byte (this checks the pairs (i + k,
            // i + k + 1) for k < 16), and only the lead bytes C2 and C3.
            let not_c2_c3 = _mm_andnot_si128(_mm_cmpeq_epi8(_mm_and_si128(w, fe), c2), lead);
            bad = _mm_or_si128(bad, _mm_or_si128(_mm_xor_si128(lead, next_cont), not_c2_c3));
            // A lead byte decodes to (lead & 3) << 6 | next & 0x3F. The 16-bit shift moves each
            // byte's low bits to its top; the mask drops what crossed from the byte below.
            let top = _mm_and_si128(_mm_slli_epi16(w, 6), c0);
            let decoded = _mm_or_si128(top, _mm_and_si128(n, x3f));
            let value = _mm_or_si128(_mm_and_si128(lead, decoded), _mm_andnot_si128(lead, w));
            // Drop the continuation bytes: each half through its row of KEEP.
            let mask = _mm_movemask_epi8(cont) as u32;
            let (lo, hi) = ((mask & 0xFF) as usize, (mask >> 8) as usize);
            let rows = _mm_set_epi64x(i64::from_le_bytes(KEEP[hi]), i64::from_le_bytes(KEEP[lo]));
            let packed = _mm_shuffle_epi8(value, _mm_add_epi8(rows, high_half));
            let at: &mut [u8; 16] = (&mut dst[o..o + 16]).try_into().expect("16 bytes");
            // SAFETY: a 16-byte write to a 16-byte array.
            unsafe { _mm_storeu_si128(at.as_mut_ptr().cast(), packed) };
            o += usize::from(KEPT[lo]);
            let at: &mut [u8; 16] = (&mut dst[o..o + 16]).try_into().expect("16 bytes");
            // SAFETY: as above.
            unsafe { _mm_storeu_si128(at.as_mut_ptr().cast(), _mm_unpackhi_epi64(packed, packed)) };
            o += usize::from(KEPT[hi]);
            i += 16;
        }
        // The blocks checked every pair up to (i - 1, i); the rest checks its own pairs.
        let rest = &raw[i..];
        if _mm_movemask_epi8(bad) != 0 || !super::ends_valid(raw) || !super::pairs_valid(rest) {
            out.truncate(base);
            return false;
        }
        o += super::decode_swar(rest, &mut dst[o..]);
        out.truncate(base + o);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs `decode` after a prefix and checks that it appends (or leaves `out` alone).
    fn run(decode: fn(&[u8], &mut Vec<u8>) -> bool, raw: &[u8]) -> Option<Vec<u8>> {
        let mut out = b"kept".to_vec();
        let ok = decode(raw, &mut out);
        assert!(out.starts_with(b"kept"));
        if !ok {
            assert_eq!(out, b"kept", "nothing appended on failure");
        }
        ok.then(|| out[4..].to_vec())
    }

    fn latin1(raw: &[u8]) -> Option<Vec<u8>> {
        let fast = run(latin1_from_utf8, raw);
        assert_eq!(
            fast,
            run(portable, raw),
            "the decoders disagree on {raw:x?}"
        );
        fast
    }

    #[test]
    fn every_code_point_at_every_offset() {
        // Two-byte sequences across each position of the 8- and 16-byte blocks.
        for skip in 0..17 {
            let all: Vec<u8> = (0..skip)
                .map(|_| b'a')
                .chain(0..=255u8)
                .chain((0..=255u8).rev())
                .chain([0xE9, 0x41, 0xFF])
                .collect();
            let text: String = all.iter().map(|&b| b as char).collect();
            assert_eq!(latin1(text.as_bytes()), Some(all));
        }
        assert_eq!(latin1(b""), Some(vec![]));
    }

    #[test]
    fn invalid_text_is_refused() {
        for bad in [
            &[0xC2][..],         // lead byte at the end
            &[0x80],             // continuation without a lead
            &[0x41, 0xC3],       // truncated after ASCII
            &[0xC2, 0x41],       // lead byte followed by ASCII
            &[0xC2, 0x80, 0x80], // two continuations
            &[0xC4, 0x80],       // U+0100 is not latin-1
            &[0xE2, 0x82, 0xAC], // a three-byte sequence (€)
        ] {
            assert_eq!(latin1(bad), None, "{bad:x?}");
            // The same fault inside long valid text, at every offset of a block.
            for at in 0..40 {
                let mut raw: Vec<u8> = "aé".repeat(30).into_bytes();
                let at = at.min(raw.len());
                // Split no sequence: insert at a code point boundary.
                let at = (at..raw.len())
                    .find(|&k| !is_cont(raw[k]))
                    .unwrap_or(raw.len());
                raw.splice(at..at, bad.iter().copied());
                assert_eq!(latin1(&raw), None, "{bad:x?} at {at}");
            }
        }
    }

    #[test]
    fn random_text_and_random_bytes_agree() {
        // A small xorshift: arbitrary lengths, code points and (mostly invalid) raw bytes.
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for _ in 0..2000 {
            let len = (next() % 120) as usize;
            let text: String = (0..len).map(|_| (next() as u8) as char).collect();
            let decoded = latin1(text.as_bytes()).expect("valid latin-1 text");
            assert_eq!(decoded.len(), len);
            // The same text with one byte changed: mostly invalid, sometimes not.
            if len > 0 {
                let mut raw = text.into_bytes();
                let k = (next() as usize) % raw.len();
                raw[k] = next() as u8;
                latin1(&raw);
            }
        }
    }
}
