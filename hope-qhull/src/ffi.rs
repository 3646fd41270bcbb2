//! The one C function of `csrc/hope_qhull.c`, declared as that file defines it.

use std::ffi::{c_char, c_int};

unsafe extern "C" {
    /// See `csrc/hope_qhull.c`: runs `command` on `n` points of `dim` coordinates at `coords`,
    /// writes at most `ids_cap` values (per facet: its vertex count, then its vertices' point
    /// ids) to `ids`, the number needed to `*n_ids`, and on failure qhull's messages to
    /// `message` (NUL-terminated, at most `message_cap` bytes). Returns qhull's exit code.
    pub(crate) fn hope_qhull_facets(
        dim: c_int,
        n: c_int,
        coords: *const f64,
        command: *const c_char,
        ids: *mut c_int,
        ids_cap: usize,
        n_ids: *mut usize,
        message: *mut c_char,
        message_cap: usize,
    ) -> c_int;
}
