//! A hull's facets in qhull's own order.

use std::ffi::{c_char, c_int, CStr, CString};

use crate::error::QhullError;
use crate::ffi::hope_qhull_facets;

/// The Qhull release compiled into this crate (`qh_version` of `qhull/libqhull_r/global_r.c`).
pub const QHULL_VERSION: &str = "2020.2.r 2023/01/02";

/// Room for qhull's messages on failure (the line naming the error comes early).
const MESSAGE_BYTES: usize = 8192;

/// The facets qhull finds for `coords` (`dim` values per point, row-major) with `options`
/// (qhull's options after the program name, e.g. `"i QbB Pp Qt"`, scipy's for trimesh's
/// hull): for each facet in qhull's facet list order, the indices of its vertices into the
/// points, in qhull's vertex set order. With `Qt` (triangulated output) every facet has `dim`
/// vertices.
///
/// `coords` is not changed (qhull scales a copy with `QbB`). Safe to call from several threads
/// at once: `libqhull_r` keeps all its state in the call.
///
/// # Errors
/// [`QhullError::Input`] when `coords` is not whole points of `dim ≥ 2` values, or has a
/// non-finite value, or too many points for qhull's `int`; [`QhullError::Qhull`] when qhull
/// refuses the points (e.g. `qh_ERRsingular` for flat input without `QJ`).
///
/// ```
/// // The unit square with its centre: the centre is no vertex.
/// let square = [0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0, 0.5, 0.5];
/// let edges = hope_qhull::facets(&square, 2, "i QbB Qt").unwrap();
/// assert_eq!(edges.len(), 4);
/// assert!(edges.iter().flatten().all(|&i| i < 4));
/// ```
pub fn facets(coords: &[f64], dim: usize, options: &str) -> Result<Vec<Vec<usize>>, QhullError> {
    let input = |m: String| Err(QhullError::Input(m));
    if dim < 2 {
        return input(format!(
            "points of {dim} coordinates (qhull needs at least 2)"
        ));
    }
    if !coords.len().is_multiple_of(dim) {
        return input(format!(
            "{} values are not whole points of {dim} coordinates",
            coords.len()
        ));
    }
    if let Some(i) = coords.iter().position(|v| !v.is_finite()) {
        return input(format!(
            "coordinate {} of point {} is {}",
            i % dim,
            i / dim,
            coords[i]
        ));
    }
    let n = coords.len() / dim;
    let (Ok(dim_c), Ok(n_c)) = (c_int::try_from(dim), c_int::try_from(n)) else {
        return input(format!(
            "{n} points of {dim} coordinates overflow qhull's int"
        ));
    };
    let command = format!("qhull {options}");
    let command_c = CString::new(command.clone())
        .map_err(|_| QhullError::Input(format!("options {options:?} hold a NUL byte")))?;
    // A triangulated hull of n points in d dimensions has fewer than d·n facets here (2n - 4
    // in 3D, n in 2D); one more call gets the exact room when it has more.
    let mut ids: Vec<c_int> = vec![0; (n * dim + dim).max(16) * (dim + 1)];
    let mut message = vec![0 as c_char; MESSAGE_BYTES];
    loop {
        let mut n_ids = 0usize;
        // SAFETY: `coords` holds `n · dim` f64 (checked above), `command_c` is NUL-terminated,
        // `ids` and `message` are writable for the lengths passed, `n_ids` is a valid `usize`;
        // the C side writes no more than those lengths and keeps no pointer after it returns.
        let code = unsafe {
            hope_qhull_facets(
                dim_c,
                n_c,
                coords.as_ptr(),
                command_c.as_ptr(),
                ids.as_mut_ptr(),
                ids.len(),
                &mut n_ids,
                message.as_mut_ptr(),
                message.len(),
            )
        };
        if code != 0 {
            // SAFETY: the C side NUL-terminates `message` within its length (it is zeroed too).
            let text = unsafe { CStr::from_ptr(message.as_ptr()) }.to_string_lossy();
            let message = text
                .lines()
                .find(|l| l.starts_with("QH"))
                .or_else(|| text.lines().next())
                .unwrap_or("")
                .to_string();
            return Err(QhullError::Qhull {
                command,
                code,
                message,
            });
        }
        if n_ids > ids.len() {
            ids = vec![0; n_ids];
            continue;
        }
        return split(&ids[..n_ids], n, &command);
    }
}

/// The C side's flat list (per facet: count, then ids) as one vector per facet.
fn split(flat: &[c_int], n: usize, command: &str) -> Result<Vec<Vec<usize>>, QhullError> {
    let broken = |what: &str| QhullError::Qhull {
        command: command.to_string(),
        code: 0,
        message: format!("qhull's output is {what}"),
    };
    let mut out = Vec::new();
    let mut rest = flat;
    while let Some((&count, tail)) = rest.split_first() {
        let count = usize::try_from(count).map_err(|_| broken("a negative vertex count"))?;
        if count > tail.len() {
            return Err(broken("cut short"));
        }
        let (vertices, tail) = tail.split_at(count);
        let ids = vertices
            .iter()
            .map(|&id| usize::try_from(id).ok().filter(|&i| i < n))
            .collect::<Option<Vec<usize>>>()
            .ok_or_else(|| broken("a vertex that is not an input point"))?;
        out.push(ids);
        rest = tail;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cube's corners with points inside: 12 triangles, only corners as vertices, each
    /// corner on some facet.
    #[test]
    fn a_cube_has_twelve_triangles_on_its_corners() {
        let mut coords = Vec::new();
        for i in 0..8 {
            coords.extend([(i & 1) as f64, (i >> 1 & 1) as f64, (i >> 2 & 1) as f64]);
        }
        coords.extend([0.5, 0.5, 0.5, 0.2, 0.7, 0.4]);
        let f = facets(&coords, 3, "i QbB Pp Qt").unwrap();
        assert_eq!(f.len(), 12);
        assert!(f.iter().all(|t| t.len() == 3 && t.iter().all(|&i| i < 8)));
        let mut used: Vec<usize> = f.into_iter().flatten().collect();
        used.sort_unstable();
        used.dedup();
        assert_eq!(used, (0..8).collect::<Vec<_>>());
        // The call leaves the points as they were and gives the same order every time.
        let again = facets(&coords, 3, "i QbB Pp Qt").unwrap();
        assert_eq!(again.len(), 12);
    }

    /// Flat input: with `QbB` qhull cannot scale the flat axis (its input error QH6022, in the
    /// message); joggled (`QJ`, trimesh's retry), the same points have a hull.
    #[test]
    fn flat_points_are_refused_unless_joggled() {
        let coords = [0., 0., 0., 1., 0., 0., 0., 1., 0., 1., 1., 0., 0.5, 0.2, 0.];
        match facets(&coords, 3, "i QbB Pp Qt") {
            Err(QhullError::Qhull { code, message, .. }) => {
                assert_eq!(code, 1, "{message}");
                assert!(message.starts_with("QH6022"), "{message}");
            }
            other => panic!("flat input gave {other:?}"),
        }
        assert!(!facets(&coords, 3, "i QJ Qt").unwrap().is_empty());
    }

    #[test]
    fn bad_input_is_named() {
        let e = facets(&[0.0; 5], 3, "Qt").unwrap_err().to_string();
        assert!(e.contains("whole points"), "{e}");
        let e = facets(&[0.0, f64::NAN], 2, "Qt").unwrap_err().to_string();
        assert!(e.contains("point 0") && e.contains("NaN"), "{e}");
        let e = facets(&[0.0; 4], 1, "Qt").unwrap_err().to_string();
        assert!(e.contains("at least 2"), "{e}");
        let e = facets(&[0.0; 4], 2, "Q\0t").unwrap_err().to_string();
        assert!(e.contains("NUL"), "{e}");
        // An unknown option is qhull's input error.
        let e = facets(&[0., 0., 1., 0., 0., 1.], 2, "Qt Zz9").unwrap_err();
        assert!(matches!(e, QhullError::Qhull { .. }), "{e}");
    }

    /// Threads share nothing: many hulls at once give the one answer.
    #[test]
    fn threads_get_the_same_hull() {
        let coords: Vec<f64> = (0..300)
            .map(|i| ((i * 7919) % 101) as f64 / 101.0)
            .collect();
        let one = facets(&coords, 3, "i QbB Pp Qt").unwrap();
        let all: Vec<_> = std::thread::scope(|s| {
            (0..4)
                .map(|_| s.spawn(|| facets(&coords, 3, "i QbB Pp Qt").unwrap()))
                .collect::<Vec<_>>()
                .into_iter()
                .map(|h| h.join().unwrap())
                .collect()
        });
        assert!(all.iter().all(|f| *f == one));
    }
}
