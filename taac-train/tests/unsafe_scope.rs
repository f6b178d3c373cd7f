//! `unsafe` in the trainer stays in `nn/amx.rs` (the AMX tiles need `asm!` and a system
//! call). The crate's lint level is `deny`, not the workspace's `forbid`, so that this
//! one module can allow it; this test keeps any other file from doing the same.

use std::path::Path;

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn unsafe_stays_in_amx() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for dir in ["src", "tests", "benches", "examples"] {
        if root.join(dir).is_dir() {
            rust_files(&root.join(dir), &mut files);
        }
    }
    assert!(files.len() > 20, "found only {} files", files.len());
    let amx = root.join("src/nn/amx.rs");
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        if *file == amx || file.ends_with("tests/unsafe_scope.rs") {
            continue;
        }
        for (n, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            assert!(
                !code.contains("unsafe"),
                "{}:{}: `unsafe` outside nn/amx.rs: {line}",
                file.display(),
                n + 1
            );
        }
    }
    let amx_text = std::fs::read_to_string(&amx).unwrap();
    assert!(amx_text.contains("#![allow(unsafe_code)]"));
    // every unsafe block or function there says why it is sound
    let lines: Vec<&str> = amx_text.lines().collect();
    for (n, line) in lines.iter().enumerate() {
        if line.contains("unsafe {") || line.trim_start().starts_with("unsafe fn") {
            let above = &lines[n.saturating_sub(12)..n];
            assert!(
                above
                    .iter()
                    .any(|l| l.contains("SAFETY:") || l.contains("# Safety")),
                "nn/amx.rs:{}: an unsafe block without a SAFETY comment above it",
                n + 1
            );
        }
    }
}
