//! Nothing to build: xtask has a build script only so that its `[build-dependencies]` (which pin
//! the features the workspace's proc macros are built with) take part in `cargo xtask`'s build;
//! see `Cargo.toml`.

fn main() {}
