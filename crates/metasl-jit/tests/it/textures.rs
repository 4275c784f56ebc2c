//! Texture inputs end to end through the JIT: a default file name resolved against the engine's search
//! path and sampled in `main` (texel centres exact, bilinear midpoints), a file bound by name at
//! instantiation, a missing file reported with its path, a device, a FIFO or an oversized file refused
//! at once with its path, and an unbound texture sampling `Color(0)`.

use metasl_interp::Value;
use metasl_jit::{CallError, Engine, EngineConfig, StateBlock};

const SOURCE: &str = r#"
shader Tex {
  input:
    texture2D tex = "checker.png";
    texture2D unbound;
    float2 uv = float2(0.25, 0.25);
  output:
    Color result;
    Color empty;
  void main() { result = tex2D(tex, uv); empty = tex2D(unbound, uv); }
};
"#;

/// A 2x2 PNG: black, white / white, black.
fn write_checker(dir: &std::path::Path, name: &str) {
    let img = image::RgbaImage::from_fn(2, 2, |x, y| {
        let v = if (x + y) % 2 == 0 { 0 } else { 255 };
        image::Rgba([v, v, v, 255])
    });
    img.save(dir.join(name)).unwrap();
}

fn floats(v: Option<Value>) -> Vec<f32> {
    match v {
        Some(Value::Floats(f)) => f,
        other => panic!("expected a color, got {other:?}"),
    }
}

#[test]
fn default_file_is_found_on_the_search_path_and_sampled() {
    let dir = std::env::temp_dir().join(format!("metasl-jit-tex-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    write_checker(&dir, "checker.png");
    write_checker(&dir, "other.png");
    let config = EngineConfig {
        texture_search_paths: vec![dir.clone()],
        ..Default::default()
    };
    let unit = Engine::new(config)
        .unwrap()
        .compile(SOURCE, "tex.msl")
        .unwrap();

    // Texel centre (0.25, 0.25) is texel (0, 0): black; (0.75, 0.25) is white; the middle blends to 0.5.
    for (uv, want) in [
        ([0.25f32, 0.25], 0.0f32),
        ([0.75, 0.25], 1.0),
        ([0.5, 0.25], 0.5),
    ] {
        let mut inst = unit
            .instantiate("Tex", &[("uv", Value::Floats(uv.to_vec()))])
            .unwrap();
        inst.shade(&StateBlock::new()).unwrap();
        let c = floats(inst.get("result"));
        assert!(
            (c[0] - want).abs() < 1e-6 && (c[3] - 1.0).abs() < 1e-6,
            "uv {uv:?}: {c:?}"
        );
        assert_eq!(
            floats(inst.get("empty")),
            vec![0.0; 4],
            "an unbound texture samples Color(0)"
        );
    }

    let mut inst = unit
        .instantiate("Tex", &[("tex", Value::String("other.png".into()))])
        .unwrap();
    inst.shade(&StateBlock::new()).unwrap();
    assert_eq!(floats(inst.get("result"))[0], 0.0);

    let missing = unit.instantiate("Tex", &[("tex", Value::String("missing.png".into()))]);
    match missing {
        Err(CallError::Texture { input, message }) => {
            assert_eq!(input, "tex");
            assert!(message.contains("missing.png"), "{message}");
        }
        other => panic!("expected a texture error, got {:?}", other.err()),
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A texture input naming a device, a FIFO or a file over `MAX_TEXTURE_FILE_BYTES` is an
/// instantiation error naming the file, returned at once: nothing is read from the device, opening
/// the FIFO does not wait for a writer, the oversized file is refused by its size.
#[test]
fn texture_inputs_read_only_regular_files_within_the_limit() {
    let dir = std::env::temp_dir().join(format!("metasl-jit-tex-kinds-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let fifo = dir.join("pipe.png");
    assert!(
        std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let big = dir.join("big.png");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(metasl_runtime::MAX_TEXTURE_FILE_BYTES + 1)
        .unwrap();
    let config = EngineConfig {
        texture_search_paths: vec![dir.clone()],
        ..Default::default()
    };
    let unit = Engine::new(config)
        .unwrap()
        .compile(SOURCE, "tex.msl")
        .unwrap();
    let unit = std::sync::Arc::new(unit);
    for (name, why) in [
        ("/dev/zero", "not a regular file (it is a character device)"),
        ("pipe.png", "not a regular file (it is a FIFO)"),
        ("big.png", "file is too large"),
    ] {
        let (tx, rx) = std::sync::mpsc::channel();
        let u = unit.clone();
        std::thread::spawn(move || {
            let r = u.instantiate("Tex", &[("tex", Value::String(name.into()))]);
            let _ = tx.send(r.err().map(|e| e.to_string()));
        });
        let message = rx
            .recv_timeout(std::time::Duration::from_secs(30))
            .unwrap_or_else(|_| panic!("instantiating with {name} did not return (blocked?)"))
            .unwrap_or_else(|| panic!("{name} was loaded as a texture"));
        assert!(message.contains(name) && message.contains(why), "{message}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
