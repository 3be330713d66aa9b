//! The README's structural claims, checked on the source: only the trainer starts the other
//! binaries (the sim-server and the policy-runtime start only themselves: the benchmark's echo
//! peer, a run under valgrind), and the `quadsim-ipc` crate's `names` module is the only code
//! that spells the shared-memory file prefix.

use std::path::{Path, PathBuf};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Every `.rs` file under `dir`, sorted.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display())) {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push(path);
            }
        }
    }
    out.sort();
    out
}

/// The code lines of a file: comments and `#[cfg(test)]` modules (which end the file in this
/// workspace) left out.
fn code_lines(path: &Path) -> Vec<(usize, String)> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .enumerate()
        .take_while(|(_, l)| l.trim() != "#[cfg(test)]")
        .filter(|(_, l)| !l.trim_start().starts_with("//"))
        .map(|(i, l)| (i + 1, l.to_string()))
        .collect()
}

#[test]
fn only_the_trainer_starts_other_binaries() {
    let mut offenders = Vec::new();
    for krate in ["shared-types", "ipc", "sim-server", "policy-runtime"] {
        for file in rust_files(&workspace().join(krate).join("src")) {
            let lines = code_lines(&file);
            for (n, line) in &lines {
                if line.contains("sibling_binary") {
                    offenders.push(format!("{}:{n}: {line}", file.display()));
                }
                if line.contains("Command::new(") {
                    // Allowed: the process itself (`Command::new(exe)` with `exe` from
                    // `current_exe` a few lines up), and valgrind (a tool, not a quadsim
                    // binary; what it runs is checked below).
                    let window: String = lines
                        .iter()
                        .filter(|(m, _)| m + 4 >= *n && m <= n)
                        .map(|(_, l)| l.as_str())
                        .collect();
                    let itself =
                        line.contains("Command::new(exe)") && window.contains("current_exe()");
                    let tool = line.contains("Command::new(\"valgrind\")");
                    if !(itself || tool) {
                        offenders.push(format!("{}:{n}: {line}", file.display()));
                    }
                }
            }
        }
    }
    assert!(
        offenders.is_empty(),
        "a binary other than the trainer starts another process:\n{}",
        offenders.join("\n")
    );
    // valgrind runs the sim-server itself: every `callgrind::per_step` call passes `exe`,
    // and the sim-server's `exe` is its `current_exe`.
    let main = std::fs::read_to_string(workspace().join("sim-server/src/main.rs")).unwrap();
    assert!(main.contains("let exe = std::env::current_exe()"));
    for (n, line) in main.lines().enumerate() {
        if line.contains("callgrind::per_step(") {
            assert!(
                line.contains("per_step(&exe,"),
                "sim-server/src/main.rs:{}: {line}",
                n + 1
            );
        }
    }
}

#[test]
fn only_ipc_names_spells_the_file_prefix() {
    let owner = workspace().join("ipc/src/names.rs");
    let mut spelled = Vec::new();
    for krate in [
        "shared-types",
        "ipc",
        "sim-server",
        "policy-runtime",
        "trainer",
        "tests",
    ] {
        for file in rust_files(&workspace().join(krate)) {
            if file.components().any(|c| c.as_os_str() == "target") {
                continue;
            }
            for (n, line) in code_lines(&file) {
                if line.contains(concat!('"', "qs", "_")) {
                    spelled.push((file.clone(), n, line));
                }
            }
        }
    }
    let others: Vec<String> = spelled
        .iter()
        .filter(|(f, _, _)| f.canonicalize().ok() != owner.canonicalize().ok())
        .map(|(f, n, l)| format!("{}:{n}: {l}", f.display()))
        .collect();
    assert!(
        others.is_empty(),
        "the `qs_` prefix is spelled outside ipc/src/names.rs:\n{}",
        others.join("\n")
    );
    assert!(
        spelled
            .iter()
            .any(|(f, _, l)| f.ends_with("ipc/src/names.rs") && l.contains("FILE_PREFIX")),
        "ipc/src/names.rs no longer defines FILE_PREFIX: this test looks in the wrong place"
    );
}
