//! Project checks that run as tests (`cargo test --workspace`), rust-analyzer style.

#[cfg(test)]
mod imports;

#[cfg(test)]
mod tests {
    use std::path::{Path, PathBuf};

    /// The library crates of the workspace.
    const LIBRARY_CRATES: [&str; 7] = [
        "hope-geom",
        "hope-pickle",
        "hope-data",
        "hope-eval",
        "hope-kernels",
        "hope-model",
        "hope-train",
    ];

    fn root() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .parent()
            .expect("workspace root")
            .to_path_buf()
    }

    fn read(rel: &str) -> String {
        std::fs::read_to_string(root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
    }

    /// Dependency names of a `[dependencies]` table (not dev-dependencies).
    fn dependencies(manifest: &str) -> Vec<String> {
        let mut in_deps = false;
        let mut out = Vec::new();
        for line in manifest.lines().map(str::trim) {
            if line.starts_with('[') {
                in_deps = line == "[dependencies]";
            } else if in_deps && !line.is_empty() && !line.starts_with('#') {
                out.push(line.split(['=', ' ', '.']).next().unwrap_or("").to_string());
            }
        }
        out
    }

    #[test]
    fn hope_geom_stays_small_and_burn_free() {
        let allowed = ["nalgebra", "thiserror", "ply-rs-bw"];
        // The real qhull, for trimesh's hull order: a feature (on by default), so that a build
        // without a C compiler can leave it out.
        let optional = ["hope-qhull"];
        let manifest = read("hope-geom/Cargo.toml");
        for dep in dependencies(&manifest) {
            assert!(
                allowed.contains(&dep.as_str()) || optional.contains(&dep.as_str()),
                "hope-geom must not depend on {dep}"
            );
        }
        for line in manifest
            .lines()
            .filter(|l| optional.iter().any(|o| l.starts_with(&format!("{o} = {{"))))
        {
            assert!(line.contains("optional = true"), "{line}: must be optional");
        }
    }

    /// Burn (and so the model) stays out of the geometry, data and evaluation crates.
    #[test]
    fn only_the_model_side_depends_on_burn() {
        for krate in ["hope-geom", "hope-data", "hope-eval"] {
            let deps = dependencies(&read(&format!("{krate}/Cargo.toml")));
            assert!(
                !deps
                    .iter()
                    .any(|d| d.starts_with("burn") || d == "hope-model"),
                "{krate} must not depend on Burn or hope-model: {deps:?}"
            );
        }
        // hope-model stands alone but for the safe pickle reader it shares with hope-data and
        // its kernels.
        let model = dependencies(&read("hope-model/Cargo.toml"));
        assert!(
            !model
                .iter()
                .any(|d| d.starts_with("hope-") && d != "hope-pickle" && d != "hope-kernels"),
            "hope-model stands alone: {model:?}"
        );
    }

    /// The kernels are plain slices and threads: no Burn, no other hope crate.
    #[test]
    fn hope_kernels_has_no_burn() {
        for dep in dependencies(&read("hope-kernels/Cargo.toml")) {
            assert!(
                ["rayon", "gemm", "libc"].contains(&dep.as_str()),
                "hope-kernels must not depend on {dep}"
            );
        }
    }

    /// hope-model keeps its own copy of the skeleton (it does not depend on hope-geom).
    #[test]
    fn model_skeleton_equals_the_geometry_skeleton() {
        assert_eq!(
            hope_model::adjacency::HAND_EDGES,
            hope_geom::skeleton::HAND_BONES
        );
        assert_eq!(
            hope_model::adjacency::BOX_EDGES,
            hope_geom::obb::BOX_EDGES_BINARY
        );
        assert_eq!(
            hope_model::adjacency::NUM_NODES,
            hope_geom::skeleton::NUM_NODES
        );
    }

    /// The pickle reader is read by every untrusted-file path: it stays tiny.
    #[test]
    fn hope_pickle_stays_small() {
        for dep in dependencies(&read("hope-pickle/Cargo.toml")) {
            assert!(
                ["thiserror", "zip"].contains(&dep.as_str()),
                "hope-pickle must not depend on {dep}"
            );
        }
    }

    #[test]
    fn hope_data_has_no_deep_learning_dependency() {
        let allowed = [
            "hope-geom",
            "hope-pickle",
            "nalgebra",
            "thiserror",
            "image",
            "jpeg-encoder",
            // libjpeg-turbo's decoder (Pillow's), behind the default `libjpeg-turbo` feature
            "hope-jpeg",
            // summary.json
            "serde_json",
            // run-time dispatch to AVX2 for the Pillow-exact resize (a SIMD crate, no
            // numerics; already in the tree through gemm)
            "pulp",
            // prepare on all cores
            "rayon",
            // DexYCB's metas and calibrations
            "yaml-rust2",
        ];
        for dep in dependencies(&read("hope-data/Cargo.toml")) {
            assert!(
                allowed.contains(&dep.as_str()),
                "hope-data must not depend on {dep}"
            );
        }
    }

    #[test]
    fn hope_eval_depends_on_geometry_only() {
        let required = ["hope-geom", "nalgebra", "thiserror"];
        let optional = ["serde_json", "plotters", "dejavu", "image"];
        let manifest = read("hope-eval/Cargo.toml");
        for dep in dependencies(&manifest) {
            assert!(
                required.contains(&dep.as_str()) || optional.contains(&dep.as_str()),
                "hope-eval must not depend on {dep}"
            );
        }
        let deps_table = manifest.split("\n[dependencies]\n").nth(1).unwrap_or("");
        let deps_table = deps_table.split("\n[").next().unwrap_or("");
        for line in deps_table
            .lines()
            .filter(|l| optional.iter().any(|o| l.starts_with(o)))
        {
            assert!(line.contains("optional = true"), "{line}: must be optional");
        }
    }

    #[test]
    fn readme_opens_with_the_two_commands_and_ci_runs_them() {
        let readme = read("README.md");
        let block: Vec<&str> = readme
            .split("```sh\n")
            .nth(1)
            .and_then(|rest| rest.split("```").next())
            .expect("README starts with a sh block")
            .lines()
            .collect();
        assert_eq!(block.len(), 2, "exactly two set-up commands: {block:?}");
        assert!(block[0].starts_with("cargo xtask demo"));
        let test_cmd = block[1].split('#').next().unwrap().trim();
        assert_eq!(test_cmd, "cargo test --workspace");
        let ci = read(".ci/run");
        assert!(
            ci.lines().any(|l| l.trim() == test_cmd),
            ".ci/run must run `{test_cmd}`"
        );
        assert!(ci.contains("cargo xtask demo --quick"));
    }

    /// hope-train is where data and model meet: no other library crate depends on both.
    #[test]
    fn only_hope_train_depends_on_both_data_and_model() {
        for krate in LIBRARY_CRATES {
            let deps = dependencies(&read(&format!("{krate}/Cargo.toml")));
            let both =
                deps.iter().any(|d| d == "hope-data") && deps.iter().any(|d| d == "hope-model");
            assert_eq!(both, krate == "hope-train", "{krate}: {deps:?}");
        }
        let train = dependencies(&read("hope-train/Cargo.toml"));
        assert!(
            !train.iter().any(|d| d == "anyhow"),
            "library crates return typed errors"
        );
    }

    /// Each package of `cargo tree` with its enabled features (`name vX.Y.Z` → features).
    fn tree_features(args: &[&str]) -> std::collections::BTreeMap<String, String> {
        let out = std::process::Command::new(env!("CARGO"))
            .current_dir(root())
            .args(["tree", "--offline", "--prefix", "none", "-f", "{p}|{f}"])
            .args(args)
            .output()
            .expect("cargo tree runs");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter_map(|l| l.split_once('|'))
            .map(|(p, f)| {
                (
                    p.trim_end_matches(" (*)").to_string(),
                    f.trim_end_matches(" (*)").to_string(),
                )
            })
            .collect()
    }

    /// The packages whose features differ between `cargo build -p package` and
    /// `cargo test --workspace`, as lines for an assertion's message.
    fn features_apart_from_the_test_build(package: &str) -> Vec<String> {
        let alone = tree_features(&["-p", package, "-e", "normal,build"]);
        let ws = tree_features(&["--workspace", "-e", "normal,build,dev"]);
        alone
            .iter()
            .filter(|(p, f)| ws.get(*p).is_some_and(|w| w != *f))
            .map(|(p, f)| format!("{p}: {package} [{f}], workspace [{}]", ws[p]))
            .collect()
    }

    /// `pip install ./hope-py` (maturin: `cargo build -p hope-py`) and `cargo xtask demo` (which
    /// builds xtask alone) build on the artifacts of `cargo test --workspace` only if every
    /// shared dependency has the same features in both; one differing feature deep in Burn's
    /// tree rebuilds Burn (~8 min on 2 cores, in CI too), and the README's two commands would
    /// build it twice. hope-py/Cargo.toml and xtask/Cargo.toml pin what differs.
    #[test]
    fn hope_py_and_xtask_build_on_the_test_build() {
        for package in ["hope-py", "xtask"] {
            let differ = features_apart_from_the_test_build(package);
            assert!(
                differ.is_empty(),
                "pin these in {package}/Cargo.toml:\n{}",
                differ.join("\n")
            );
        }
    }

    /// xtask is a thin command-line layer: `main.rs` only dispatches.
    #[test]
    fn xtask_main_stays_small() {
        let lines = read("xtask/src/main.rs").lines().count();
        assert!(lines <= 100, "xtask/src/main.rs has {lines} lines");
    }

    #[test]
    fn library_crates_have_a_readme() {
        for krate in LIBRARY_CRATES {
            let readme = read(&format!("{krate}/README.md"));
            assert!(
                readme.contains("```rust"),
                "{krate}/README.md needs a usage example"
            );
        }
    }

    /// Non-test functions longer than this many lines need a reason in their doc comment.
    const LONG_FUNCTION_LINES: usize = 100;
    /// The phrase a long function's doc comment starts its reason with.
    const LONG_REASON: &str = "Over 100 lines:";

    fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
            let p = entry.unwrap().path();
            if p.is_dir() {
                rust_files(&p, out);
            } else if p.extension().is_some_and(|e| e == "rs") {
                out.push(p);
            }
        }
    }

    /// `(name, first line, lines, doc comment)` of every function before the file's
    /// `#[cfg(test)]` module (tests sit at the end of a file here).
    fn functions(text: &str) -> Vec<(String, usize, usize, String)> {
        let lines: Vec<&str> = text.lines().collect();
        let mut out = Vec::new();
        let mut i = 0;
        while i < lines.len() {
            let l = lines[i];
            if l.trim_start().starts_with("#[cfg(test)]") {
                break;
            }
            let t = l.trim_start();
            let sig = t
                .trim_start_matches("pub(crate) ")
                .trim_start_matches("pub(super) ")
                .trim_start_matches("pub ")
                .trim_start_matches("const ")
                .trim_start_matches("unsafe ");
            let Some(rest) = sig.strip_prefix("fn ") else {
                i += 1;
                continue;
            };
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            let indent = &l[..l.len() - t.len()];
            let mut open = i;
            while open < lines.len() && !lines[open].trim_end().ends_with('{') {
                if lines[open].trim_end().ends_with(';') {
                    break;
                }
                open += 1;
            }
            if open == lines.len() || lines[open].trim_end().ends_with(';') {
                i = open + 1;
                continue;
            }
            let close = (open + 1..lines.len())
                .find(|&k| lines[k] == format!("{indent}}}"))
                .unwrap_or(lines.len() - 1);
            let doc: Vec<&str> = lines[..i]
                .iter()
                .rev()
                .map(|l| l.trim())
                .take_while(|l| l.starts_with("///") || l.starts_with("#[") || l.starts_with("//"))
                .collect();
            out.push((name, i + 1, close - i + 1, doc.join("\n")));
            i = close + 1;
        }
        out
    }

    /// Non-test functions over [`LONG_FUNCTION_LINES`] in the library crates, hope-py and
    /// xtask: `path:line name (lines)` and whether the doc comment says why.
    fn long_functions() -> Vec<(String, bool)> {
        let mut files = Vec::new();
        for krate in LIBRARY_CRATES.iter().chain(&["hope-py", "xtask"]) {
            rust_files(&root().join(krate).join("src"), &mut files);
        }
        let mut long = Vec::new();
        for f in &files {
            let text = std::fs::read_to_string(f).unwrap();
            for (name, line, len, doc) in functions(&text) {
                if len > LONG_FUNCTION_LINES {
                    let rel = f.strip_prefix(root()).unwrap_or(f).display().to_string();
                    long.push((
                        format!("{rel}:{line} {name} ({len} lines)"),
                        doc.contains(LONG_REASON),
                    ));
                }
            }
        }
        long
    }

    #[test]
    fn long_functions_say_why_they_are_long() {
        let unexplained: Vec<String> = long_functions()
            .into_iter()
            .filter(|(_, why)| !why)
            .map(|(f, _)| f)
            .collect();
        assert!(
            unexplained.is_empty(),
            "functions over {LONG_FUNCTION_LINES} lines without '{LONG_REASON} …' in their doc \
             comment (split them, or say why not):\n{}",
            unexplained.join("\n")
        );
    }

    /// The most functions over [`LONG_FUNCTION_LINES`] there may be: lower it when one is split,
    /// never raise it (15 before the redesign of issue #44).
    const MAX_LONG_FUNCTIONS: usize = 9;

    /// The count of long functions can only fall.
    #[test]
    fn long_functions_only_fall() {
        let long = long_functions();
        assert!(
            long.len() <= MAX_LONG_FUNCTIONS,
            "{} functions over {LONG_FUNCTION_LINES} lines, at most {MAX_LONG_FUNCTIONS} allowed \
             (split the new ones):\n{}",
            long.len(),
            long.iter()
                .map(|(f, _)| f.as_str())
                .collect::<Vec<_>>()
                .join("\n")
        );
        assert!(
            long.len() == MAX_LONG_FUNCTIONS,
            "{} long functions now: lower MAX_LONG_FUNCTIONS to {} so that it can only fall",
            long.len(),
            long.len()
        );
    }

    #[test]
    fn the_function_scanner_measures_bodies() {
        let text = "/// Short.\nfn a() {\n    1;\n}\n\n/// Over 100 lines: a table.\npub fn b(\n    x: u8,\n) -> u8 {\n    x\n}\n#[cfg(test)]\nfn c() {}\n";
        let f = functions(text);
        assert_eq!(f.len(), 2);
        assert_eq!((f[0].0.as_str(), f[0].1, f[0].2), ("a", 2, 3));
        assert_eq!((f[1].0.as_str(), f[1].2), ("b", 5));
        assert!(f[1].3.contains(LONG_REASON));
    }

    /// The crates whose files are checked for circles.
    const ALL_CRATES: [&str; 9] = [
        "hope-geom",
        "hope-pickle",
        "hope-data",
        "hope-eval",
        "hope-kernels",
        "hope-model",
        "hope-train",
        "hope-py",
        "xtask",
    ];

    /// No circle of files inside any crate: a file's imports (followed through re-exports to the
    /// file that defines the item) never lead back to it.
    #[test]
    fn no_circle_of_files_inside_a_crate() {
        let mut found = Vec::new();
        for krate in ALL_CRATES {
            let g = super::imports::graph(&root().join(krate).join("src"));
            for cycle in super::imports::cycles(&g) {
                let names: Vec<String> = cycle.iter().map(super::imports::show).collect();
                found.push(format!("{krate}: {}", names.join(" ↔ ")));
            }
        }
        assert!(found.is_empty(), "circles of files:\n{}", found.join("\n"));
    }

    /// Inside hope-model and hope-train no file uses what one of its ancestors defines: a floor
    /// never reaches back up to the floor that contains it.
    #[test]
    fn no_arrow_back_up_inside_the_model_and_training() {
        let mut found = Vec::new();
        for krate in ["hope-model", "hope-train"] {
            let g = super::imports::graph(&root().join(krate).join("src"));
            for (from, to) in super::imports::upward(&g) {
                found.push(format!(
                    "{krate}: {} → {}",
                    super::imports::show(&from),
                    super::imports::show(&to)
                ));
            }
        }
        assert!(found.is_empty(), "arrows back up:\n{}", found.join("\n"));
    }
}
