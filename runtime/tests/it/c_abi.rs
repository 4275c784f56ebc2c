//! Compiles `tests/c/driver.c` against the checked-in header and the crate's staticlib with
//! the system C compiler, runs it, and checks what it prints against the Rust API.

use std::path::{Path, PathBuf};
use std::process::Command;

use metasl_runtime::spectrum;
use metasl_runtime::{
    FilterMode, MslColor, Sampler, Texture, TextureKind, TextureStore, WrapMode, bsdf,
};

/// `target/<profile>`: the test binary lives in `target/<profile>/deps`.
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    exe.parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps/<test>")
        .to_path_buf()
}

/// The staticlib cargo built for this test run. Cargo builds every `crate-type` of the
/// library when a test needs the library, so plain `cargo test` provides it, as
/// `deps/libmetasl_runtime-<hash>.a` (`cargo build` also copies it to
/// `target/<profile>/libmetasl_runtime.a`). Building it from here instead would contend for
/// the build lock. Of several candidates the newest is the one cargo just built or checked.
fn staticlib() -> PathBuf {
    let profile = profile_dir();
    let mut candidates = vec![profile.join("libmetasl_runtime.a")];
    if let Ok(entries) = std::fs::read_dir(profile.join("deps")) {
        for entry in entries.flatten() {
            let name = entry.file_name();
            let name = name.to_string_lossy();
            if name.starts_with("libmetasl_runtime-") && name.ends_with(".a") {
                candidates.push(entry.path());
            }
        }
    }
    candidates
        .into_iter()
        .filter_map(|p| Some((std::fs::metadata(&p).ok()?.modified().ok()?, p)))
        .max()
        .map(|(_, p)| p)
        .unwrap_or_else(|| {
            panic!(
                "no libmetasl_runtime.a under {}: build it with `cargo build -p metasl-runtime` \
                 (same target dir and profile)",
                profile.display()
            )
        })
}

fn parse(line: &str, tag: &str) -> Vec<f32> {
    let rest = line
        .strip_prefix(tag)
        .unwrap_or_else(|| panic!("expected `{tag}`, got `{line}`"));
    rest.split_whitespace()
        .map(|w| w.parse().unwrap_or_else(|_| panic!("`{w}` in `{line}`")))
        .collect()
}

#[test]
fn c_driver_uses_the_runtime_through_the_header() {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out_dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let exe = out_dir.join(format!("metasl-runtime-c-driver-{}", std::process::id()));
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".to_owned());
    let status = Command::new(&cc)
        .args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-o"])
        .arg(&exe)
        .arg("-I")
        .arg(crate_dir.join("include"))
        .arg(crate_dir.join("tests/c/driver.c"))
        .arg(staticlib())
        .args(["-lm", "-lpthread", "-ldl"])
        .status()
        .unwrap_or_else(|e| panic!("cannot run the C compiler `{cc}`: {e}"));
    assert!(status.success(), "compiling driver.c failed");

    let output = Command::new(&exe).output().expect("run the C driver");
    let _ = std::fs::remove_file(&exe);
    assert!(output.status.success(), "driver failed: {:?}", output);
    let stdout = String::from_utf8(output.stdout).unwrap();
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 13, "{stdout}");

    // The same operations through the Rust API.
    let mut store = TextureStore::new();
    let data = [
        1.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0,
    ];
    let sampler = Sampler {
        wrap: WrapMode::Clamp,
        filter: FilterMode::Linear,
    };
    let h =
        store.insert(Texture::from_rgba32f(TextureKind::Tex2D, 2, 2, 1, &data, sampler).unwrap());

    assert_eq!(
        lines[0],
        format!("abi {} 1", metasl_runtime::METASL_RUNTIME_ABI_VERSION)
    );
    assert_eq!(lines[1], format!("handle {}", h.0));
    assert_eq!(parse(lines[2], "texel"), [0.0, 0.0, 1.0, 1.0]);
    assert_eq!(
        store.tex2d(h, [0.25, 0.75], [0.0; 2], [0.0; 2]),
        MslColor::new(0.0, 0.0, 1.0, 1.0)
    );
    assert_eq!(parse(lines[3], "centre"), [0.5, 0.5, 0.5, 1.0]);
    assert_eq!(parse(lines[4], "unbound"), [0.0; 4]);

    let s = spectrum::from_color3(0.2, 0.5, 0.8);
    assert_eq!(
        parse(lines[5], "spectrum"),
        [s.samples[0], s.samples[20], s.samples[40]]
    );
    let back = spectrum::to_color3(&s);
    assert_eq!(parse(lines[6], "back"), [back.r, back.g, back.b]);
    assert_eq!(parse(lines[7], "luminance"), [spectrum::luminance(&s)]);
    assert_eq!(
        parse(lines[8], "eval"),
        [spectrum::eval_at_wavelength(&s, 555.0)]
    );

    let (mut select, mut norm) = (0.5, -1.0);
    let types = [
        bsdf::BSDF_DIFFUSE_REFLECTION,
        bsdf::BSDF_GLOSSY_REFLECTION,
        bsdf::BSDF_SPECULAR_TRANSMISSION,
    ];
    let chosen = bsdf::bsdf_choose_component(
        &[0.25, 0.0, 0.5],
        &types,
        &mut select,
        bsdf::BSDF_ALL_COMPONENTS,
        &mut norm,
    );
    assert_eq!((chosen, select, norm), (2, 0.25, 0.75));
    assert_eq!(parse(lines[9], "choose"), [2.0, select, norm]);
    assert_eq!(lines[10], format!("check {}", bsdf::BSDF_TRANSMISSION));
    // The four-lane entry: lane `j` is the scalar lookup of lane `j`'s handle and coordinates, as rows
    // r, g, b, a of four lanes.
    let lanes = [
        (h, [0.25, 0.75]),
        (h, [0.5, 0.5]),
        (metasl_runtime::TextureHandle(0), [0.5, 0.5]),
        (h, [0.75, 0.25]),
    ];
    let mut want = [0.0f32; 16];
    for (j, (handle, uv)) in lanes.iter().enumerate() {
        let c = store.tex2d(*handle, *uv, [0.0; 2], [0.0; 2]);
        for (ch, v) in [c.r, c.g, c.b, c.a].into_iter().enumerate() {
            want[4 * ch + j] = v;
        }
    }
    assert_eq!(parse(lines[12], "quad"), want);

    assert!(lines[11].starts_with("load 0 "), "{}", lines[11]);
    assert!(
        lines[11].contains("/nonexistent-dir/missing.png"),
        "{}",
        lines[11]
    );
}
