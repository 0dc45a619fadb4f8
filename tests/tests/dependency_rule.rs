//! The layout's dependency rule, from `cargo metadata`: no crate under `services/` depends on
//! another crate under `services/` (the `mb2c` launcher aside, which starts them all), and no
//! library under `shared/` depends on a service. Every kind of dependency counts (normal, dev,
//! build): a test that needs two services lives in this package (`tests/`).

use std::path::{Path, PathBuf};
use std::process::Command;

/// The launcher: the one service-level crate allowed to depend on the others.
const LAUNCHER: &str = "mb2c";

struct Crate {
    name: String,
    dir: PathBuf,
    /// (dependency name, its directory, kind) of every path dependency.
    path_deps: Vec<(String, PathBuf, String)>,
}

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ has a parent").to_path_buf()
}

fn workspace_crates() -> Vec<Crate> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let root = workspace_root();
    let out = Command::new(cargo)
        .args(["metadata", "--no-deps", "--format-version", "1", "--offline"])
        .current_dir(&root)
        .output()
        .expect("cargo metadata runs");
    assert!(out.status.success(), "cargo metadata failed: {}", String::from_utf8_lossy(&out.stderr));
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).expect("cargo metadata prints JSON");
    let packages = meta["packages"].as_array().expect("packages");
    packages
        .iter()
        .map(|p| {
            let manifest = PathBuf::from(p["manifest_path"].as_str().expect("manifest_path"));
            let path_deps = p["dependencies"]
                .as_array()
                .expect("dependencies")
                .iter()
                .filter_map(|d| {
                    let path = d["path"].as_str()?;
                    let kind = d["kind"].as_str().unwrap_or("normal").to_string();
                    Some((d["name"].as_str().expect("name").to_string(), PathBuf::from(path), kind))
                })
                .collect();
            Crate {
                name: p["name"].as_str().expect("name").to_string(),
                dir: manifest.parent().expect("a manifest's directory").to_path_buf(),
                path_deps,
            }
        })
        .collect()
}

fn under(dir: &Path, folder: &str) -> bool {
    dir.starts_with(workspace_root().join(folder))
}

#[test]
fn no_service_crate_depends_on_another_and_no_library_on_a_service() {
    let crates = workspace_crates();
    let services: Vec<&Crate> = crates.iter().filter(|c| under(&c.dir, "services")).collect();
    // The rule must see the real layout, not an empty list.
    for expected in ["mb2c-simulator", "mb2c-planner", "mb2c-predictor", "mb2c-trainer", "mb2c-recorder", LAUNCHER] {
        assert!(services.iter().any(|c| c.name == expected), "{expected} not found under services/");
    }
    assert!(crates.iter().any(|c| c.name == "mb2c-building" && under(&c.dir, "shared")));

    let mut broken = Vec::new();
    for c in crates.iter().filter(|c| c.name != LAUNCHER && (under(&c.dir, "services") || under(&c.dir, "shared"))) {
        for (dep, dir, kind) in &c.path_deps {
            if under(dir, "services") {
                broken.push(format!("{} ({}) depends on the service {dep} ({kind})", c.name, c.dir.display()));
            }
        }
    }
    assert!(broken.is_empty(), "the dependency rule is broken:\n{}", broken.join("\n"));
}

#[test]
fn the_workspace_dependency_table_offers_no_service_crate() {
    // A `mb2c-<service>.workspace = true` would make depending on a service one line away.
    let text = std::fs::read_to_string(workspace_root().join("Cargo.toml")).expect("the workspace manifest");
    let offered: Vec<&str> = text.lines().filter(|l| l.contains("path = \"services/")).collect();
    assert!(offered.is_empty(), "the workspace dependency table offers services: {offered:?}");
}
