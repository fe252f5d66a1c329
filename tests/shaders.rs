//! Every WGSL kernel compiles (naga front end and validator) in both precisions, without a
//! GPU; and no kernel calls a function that naga translates wrongly in f64 (wgpu issue 6087:
//! exp, log, pow, sin, cos, tan, tanh and relatives).

use std::path::PathBuf;
use swimnet::backend::gpu::Precision;

fn shaders() -> Vec<(String, String)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut v: Vec<(String, String)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "wgsl"))
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read_to_string(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn every_kernel_compiles_in_f32_and_f64() {
    let all = shaders();
    assert!(all.len() >= 2);
    for (name, src) in &all {
        assert!(
            !src.contains("alias real"),
            "{name}: the precision alias belongs to the shared prelude"
        );
        for p in [Precision::F32, Precision::F64] {
            let text = p.shader(src);
            assert!(
                text.contains(&format!("alias real = {};", p.name())),
                "{name}: the prelude's precision alias is missing"
            );
            let module = naga::front::wgsl::parse_str(&text)
                .unwrap_or_else(|e| panic!("{name} ({}): {}", p.name(), e.emit_to_string(&text)));
            let mut v = naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::FLOAT64,
            );
            v.validate(&module)
                .unwrap_or_else(|e| panic!("{name} ({}): {e:?}", p.name()));
        }
    }
}

#[test]
fn no_kernel_uses_functions_that_are_wrong_in_f64() {
    let banned = [
        "exp", "exp2", "log", "log2", "pow", "sin", "cos", "tan", "tanh", "sinh", "cosh", "asin",
        "acos", "atan", "atan2",
    ];
    let mut all = shaders();
    all.push((
        "common/stokeslet.wgsl (the prelude)".into(),
        swimnet::backend::gpu::PRELUDE.into(),
    ));
    for (name, src) in all {
        for (ln, line) in src.lines().enumerate() {
            let code = line.split("//").next().unwrap();
            let bytes = code.as_bytes();
            for f in banned {
                let mut from = 0;
                while let Some(pos) = code[from..].find(f) {
                    let at = from + pos;
                    let before_ok = at == 0
                        || !(bytes[at - 1].is_ascii_alphanumeric() || bytes[at - 1] == b'_');
                    let after = code[at + f.len()..].trim_start();
                    if before_ok && after.starts_with('(') {
                        panic!(
                            "{name}, line {}: `{f}(` is translated wrongly for f64 by naga",
                            ln + 1
                        );
                    }
                    from = at + f.len();
                }
            }
        }
    }
}
