//! Builds the two-function shim `csrc/hope_jpeg.c` against the libjpeg that mozjpeg-sys builds
//! (its headers come from mozjpeg-sys's `include` metadata, `DEP_JPEG_INCLUDE`).

fn main() {
    let include = std::env::var_os("DEP_JPEG_INCLUDE")
        .expect("mozjpeg-sys (links = \"jpeg\") gives its include directories");
    let mut build = cc::Build::new();
    build.file("csrc/hope_jpeg.c");
    for dir in std::env::split_paths(&include) {
        build.include(dir);
    }
    build.compile("hope_jpeg");
    println!("cargo:rerun-if-changed=csrc");
}
