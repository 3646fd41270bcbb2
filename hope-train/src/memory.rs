//! The training process's allocator setting: call [`reuse_freed_memory`] at the start of `main`,
//! before any thread starts (`cargo xtask` and the benches do).
//!
//! A choice for a whole training process, so it is made here and by the binaries, not by the
//! model; the one `unsafe` call behind it (glibc's `mallopt`) lives in hope-kernels with the
//! kernels whose speed it decides.

pub use hope_kernels::alloc::{reuse_freed_memory, MMAP_THRESHOLD};
