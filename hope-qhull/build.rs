//! Builds qhull's reentrant library (`qhull/libqhull_r`, Qhull 2020.2) and the one-function shim
//! `csrc/hope_qhull.c` with the C compiler `cc` finds; nothing else is needed at build time.

fn main() {
    const LIB: &str = "qhull/libqhull_r";
    let mut sources: Vec<_> = std::fs::read_dir(LIB)
        .expect("qhull's sources are part of the crate")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "c"))
        .collect();
    // A fixed order: the same object order, so the same library, on every build.
    sources.sort();
    let mut build = cc::Build::new();
    build
        .files(&sources)
        .file("csrc/hope_qhull.c")
        .include("qhull")
        .include(LIB)
        // qhull's own code, warnings and all: they are not ours to fix.
        .warnings(false)
        // Floating point as qhull's reference build (and scipy's) computes it: no contraction
        // of a*b+c into fused multiply-adds, which changes the last bits of its tests.
        .flag_if_supported("-ffp-contract=off");
    build.compile("hope_qhull");
    println!("cargo:rerun-if-changed=csrc");
    println!("cargo:rerun-if-changed=qhull");
}
