//! Tests across the parameter sources: precedence of files and `-p`, and every file in
//! `launch_configs/` against the declared parameters (the README's parameters table included).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_norway::Value;

use super::*;

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("launch_configs")
}

#[test]
fn precedence_later_wins_and_p_beats_files() {
    let dir = std::env::temp_dir().join(format!("hsfm-params-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f1 = dir.join("one.yaml");
    let f2 = dir.join("two.yaml");
    std::fs::write(
            &f1,
            "hsfm:\n  ros__parameters:\n    world_frame: one\n    cloud: {stride: 3}\n    mesh: {cell_m: 0.1}\n",
        )
        .unwrap();
    std::fs::write(
            &f2,
            "hsfm:\n  ros__parameters:\n    world_frame: two\n    cloud: {stride: 5}\n/**:\n  ros__parameters:\n    mesh: {cell_m: 0.2}\n",
        )
        .unwrap();
    // -p given before the files still wins over them.
    let a = RosArgs::parse(&[
        "--ros-args",
        "-p",
        "world_frame:=cli",
        "--params-file",
        f1.to_str().unwrap(),
        "--params-file",
        f2.to_str().unwrap(),
        "-p",
        "world_frame:=cli_last",
    ])
    .unwrap();
    let p = a.node_params().unwrap();
    assert_eq!(p.world_frame, "cli_last");
    assert_eq!(p.cloud_stride, 5, "the later file wins");
    assert_eq!(
        p.mesh_cell_m, 0.2,
        "a later file's wildcard beats an earlier file"
    );
    // Within one file the section naming the node beats the wildcard.
    let t = "hsfm:\n  ros__parameters:\n    cloud: {stride: 9}\n/**:\n  ros__parameters:\n    cloud: {stride: 4}\n";
    let p = NodeParams::from_assignments(&parse_params_yaml(t, "t", "/hsfm").unwrap()).unwrap();
    assert_eq!(p.cloud_stride, 9);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn every_parameter_file_in_launch_configs_parses() {
    let mut seen = Vec::new();
    for entry in std::fs::read_dir(dir()).expect("launch_configs/") {
        let path = entry.expect("entry").path();
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("")
            .to_string();
        if !name.ends_with(".yaml") || name.ends_with(".launch.yaml") {
            continue;
        }
        for fqn in ["/hsfm", "/rig_a/hsfm"] {
            let a = load_params_file(&path, fqn).unwrap_or_else(|e| panic!("{e}"));
            // Strict: every name in the file is a parameter of the node.
            let strict: Vec<Assignment> = a
                .into_iter()
                .map(|x| Assignment { strict: true, ..x })
                .collect();
            let p = NodeParams::from_assignments(&strict).unwrap_or_else(|e| panic!("{e}"));
            if fqn == "/hsfm" {
                p.validate_for_node()
                    .unwrap_or_else(|e| panic!("{name}: {e}"));
                assert!(
                    p.cameras
                        .iter()
                        .enumerate()
                        .all(|(i, c)| *c == format!("cam{i}")),
                    "{name}: the simulator's camera ids: {:?}",
                    p.cameras
                );
                seen.push((name.clone(), p.cameras.len()));
            }
        }
    }
    seen.sort();
    assert_eq!(
        seen,
        [
            ("replay.yaml".to_string(), 4),
            ("rig2.yaml".to_string(), 2),
            ("rig4.yaml".to_string(), 4),
            ("rig8.yaml".to_string(), 8)
        ]
    );
}

#[test]
fn the_readme_documents_every_parameter() {
    let readme = std::fs::read_to_string(dir().join("README.md")).expect("README.md");
    for (name, _, _) in parameter_docs() {
        assert!(
            readme.contains(&format!("| `{name}` |")),
            "launch_configs/README.md has no row for `{name}`"
        );
    }
}

#[test]
fn every_launch_file_starts_the_node_with_an_existing_parameter_file() {
    let mut n = 0;
    for entry in std::fs::read_dir(dir()).expect("launch_configs/") {
        let path = entry.expect("entry").path();
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("")
            .to_string();
        if !name.ends_with(".launch.yaml") {
            continue;
        }
        n += 1;
        let text = std::fs::read_to_string(&path).expect("read");
        let doc: Value = serde_norway::from_str(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
        let actions = doc
            .get("launch")
            .and_then(Value::as_sequence)
            .unwrap_or_else(|| panic!("{name}: no `launch:` list"));
        let mut defaults = BTreeMap::new();
        let mut cmds = Vec::new();
        for a in actions {
            if let Some(arg) = a.get("arg") {
                let k = arg.get("name").and_then(Value::as_str).expect("arg name");
                let v = arg.get("default").and_then(Value::as_str).unwrap_or("");
                defaults.insert(k.to_string(), v.to_string());
            }
            if let Some(cmd) = a
                .get("executable")
                .and_then(|e| e.get("cmd"))
                .and_then(Value::as_str)
            {
                cmds.push(cmd.to_string());
            }
        }
        let node_cmd = cmds
            .iter()
            .find(|c| c.starts_with("hsfm node "))
            .unwrap_or_else(|| panic!("{name}: no `hsfm node` executable"));
        let mut cmd = node_cmd.clone();
        for (k, v) in &defaults {
            cmd = cmd.replace(&format!("$(var {k})"), v);
        }
        assert!(
            !cmd.contains("$("),
            "{name}: unresolved substitution in {cmd}"
        );
        let words: Vec<String> = cmd.split_whitespace().map(String::from).collect();
        let args = RosArgs::parse(&words[2..]).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(args.params_files.len(), 1, "{name}");
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join(&args.params_files[0]);
        let resolved = RosArgs {
            params_files: vec![file],
            ..args
        };
        let p = resolved
            .node_params()
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        p.validate_for_node()
            .unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    assert!(n >= 4, "{n} launch files");
}

/// The `launch_configs/README.md` parameters table is [`parameter_table`]'s; with
/// `HSFM_BLESS=1` the test writes it there instead of failing.
#[test]
fn the_readme_parameter_table_is_the_declared_one() {
    let path = dir().join("README.md");
    let readme = std::fs::read_to_string(&path).expect("README.md");
    let want = parameter_table();
    let header = want.lines().next().expect("a header row");
    let start = readme
        .find(&format!("\n{header}\n"))
        .map(|i| i + 1)
        .expect("launch_configs/README.md has no parameters table");
    let end = readme[start..]
        .find("\n\n")
        .map_or(readme.len(), |i| start + i + 1);
    let have = &readme[start..end];
    if have == want {
        return;
    }
    if std::env::var("HSFM_BLESS").is_ok_and(|v| v == "1") {
        let blessed = format!("{}{want}{}", &readme[..start], &readme[end..]);
        std::fs::write(&path, blessed).expect("write README.md");
        return;
    }
    panic!(
        "launch_configs/README.md's parameters table is not the one the declarations in \
         src/node/params/typed.rs give (- README, + declared):\n{}\nRegenerate it with: \
         HSFM_BLESS=1 cargo test --lib the_readme_parameter_table_is_the_declared_one",
        line_diff(have, &want)
    );
}

/// The lines of `a` and `b` that differ, `-` for `a`'s and `+` for `b`'s (a longest common
/// subsequence of lines is kept as is and not shown).
fn line_diff(a: &str, b: &str) -> String {
    let a: Vec<&str> = a.lines().collect();
    let b: Vec<&str> = b.lines().collect();
    // lcs[i][j]: the longest common subsequence of a[i..] and b[j..].
    let mut lcs = vec![vec![0usize; b.len() + 1]; a.len() + 1];
    for i in (0..a.len()).rev() {
        for j in (0..b.len()).rev() {
            lcs[i][j] = if a[i] == b[j] {
                lcs[i + 1][j + 1] + 1
            } else {
                lcs[i + 1][j].max(lcs[i][j + 1])
            };
        }
    }
    let (mut i, mut j, mut out) = (0, 0, String::new());
    while i < a.len() || j < b.len() {
        if i < a.len() && j < b.len() && a[i] == b[j] {
            i += 1;
            j += 1;
        } else if i < a.len() && (j == b.len() || lcs[i + 1][j] >= lcs[i][j + 1]) {
            out += &format!("- {}\n", a[i]);
            i += 1;
        } else {
            out += &format!("+ {}\n", b[j]);
            j += 1;
        }
    }
    out
}

#[test]
fn line_diff_shows_the_lines_that_differ() {
    assert_eq!(line_diff("a\nb\nc\n", "a\nB\nc\nd\n"), "- b\n+ B\n+ d\n");
    assert_eq!(line_diff("x\ny\n", "x\ny\n"), "");
    assert_eq!(line_diff("", "x\n"), "+ x\n");
}
