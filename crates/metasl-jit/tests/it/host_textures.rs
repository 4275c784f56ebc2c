//! Textures a host makes in memory: inserted into a `TextureStore`, bound to a texture input by handle
//! with `Unit::instantiate_with_textures`, and sampled by the shader (texel centres exact, a bilinear
//! midpoint, a default file loaded into the same store); handles the store does not hold, or of
//! another kind, are errors.

use metasl_interp::Value;
use metasl_jit::{CallError, Engine, EngineConfig, StateBlock};
use metasl_runtime::{Sampler, Texture, TextureHandle, TextureKind, TextureStore};

const SOURCE: &str = r#"
shader Lookup {
  input:
    texture2D tex;
    texture2D file_default = "host-textures-default.png";
    float2 uv = float2(0.25, 0.25);
  output:
    Color result;
    Color from_file;
  void main() { result = tex2D(tex, uv); from_file = tex2D(file_default, uv); }
};
"#;

/// 2x2 RGBA texels, row 0 first: red, green / blue, white with alpha 0.5.
const TEXELS: [f32; 16] = [
    1.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, //
    0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.5,
];

fn texture(kind: TextureKind) -> Texture {
    match kind {
        TextureKind::Tex1D => {
            Texture::from_rgba32f(kind, 4, 1, 1, &TEXELS, Sampler::default()).unwrap()
        }
        _ => Texture::from_rgba32f(kind, 2, 2, 1, &TEXELS, Sampler::default()).unwrap(),
    }
}

fn color(v: Option<Value>) -> Vec<f32> {
    match v {
        Some(Value::Floats(f)) => f,
        other => panic!("expected a color, got {other:?}"),
    }
}

fn close(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6)
}

#[test]
fn a_texture_made_in_memory_is_bound_by_handle_and_sampled() {
    // The default file is a 1x1 grey PNG on the engine's search path: it is loaded into the host's
    // store too, after the host's texture.
    let dir = std::env::temp_dir().join(format!("metasl-jit-host-tex-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    image::RgbaImage::from_pixel(1, 1, image::Rgba([51, 51, 51, 255]))
        .save(dir.join("host-textures-default.png"))
        .unwrap();
    let unit = Engine::new(EngineConfig {
        texture_search_paths: vec![dir.clone()],
        ..Default::default()
    })
    .unwrap()
    .compile(SOURCE, "lookup.msl")
    .unwrap();

    for (uv, want) in [
        ([0.25f32, 0.25], [1.0f32, 0.0, 0.0, 1.0]),
        ([0.75, 0.25], [0.0, 1.0, 0.0, 1.0]),
        ([0.25, 0.75], [0.0, 0.0, 1.0, 1.0]),
        ([0.75, 0.75], [1.0, 1.0, 1.0, 0.5]),
        // Halfway between the red and the green texel.
        ([0.5, 0.25], [0.5, 0.5, 0.0, 1.0]),
    ] {
        let mut store = TextureStore::new();
        let handle = store.insert(texture(TextureKind::Tex2D));
        assert_eq!(handle, TextureHandle(1));
        let mut inst = unit
            .instantiate_with_textures(
                "Lookup",
                &[
                    ("tex", Value::Texture(handle)),
                    ("uv", Value::Floats(uv.to_vec())),
                ],
                store,
            )
            .unwrap();
        inst.shade(&StateBlock::new()).unwrap();
        let got = color(inst.get("result"));
        assert!(close(&got, &want), "uv {uv:?}: {got:?}, want {want:?}");
        assert_eq!(inst.get("tex"), Some(Value::Texture(handle)));
        let grey = 51.0 / 255.0;
        assert!(close(
            &color(inst.get("from_file")),
            &[grey, grey, grey, 1.0]
        ));
        assert_eq!(
            inst.textures().len(),
            2,
            "the host's texture and the default file"
        );
        // A clone samples the same store.
        let mut clone = inst.clone();
        clone.shade(&StateBlock::new()).unwrap();
        assert!(close(&color(clone.get("result")), &want));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn handles_the_store_does_not_hold_are_errors() {
    let unit = Engine::new(EngineConfig::default())
        .unwrap()
        .compile(SOURCE, "lookup.msl")
        .unwrap();
    let bad_args = |r: Result<metasl_jit::Instance, CallError>| match r.err() {
        Some(CallError::BadArguments { name, .. }) => name,
        other => panic!("expected BadArguments, got {other:?}"),
    };
    let unbound = ("file_default", Value::Texture(TextureHandle::UNBOUND));
    // Without a store of its own the instance's store is empty: a host handle refers to nothing.
    assert_eq!(
        bad_args(unit.instantiate(
            "Lookup",
            &[("tex", Value::Texture(TextureHandle(1))), unbound.clone()]
        )),
        "tex"
    );
    let mut store = TextureStore::new();
    let h1d = store.insert(texture(TextureKind::Tex1D));
    assert_eq!(
        bad_args(unit.instantiate_with_textures(
            "Lookup",
            &[("tex", Value::Texture(h1d)), unbound.clone()],
            store,
        )),
        "tex",
        "a 1D texture bound to a texture2D input"
    );
    // The unbound handle is always fine and samples Color(0).
    let mut inst = unit
        .instantiate(
            "Lookup",
            &[("tex", Value::Texture(TextureHandle::UNBOUND)), unbound],
        )
        .unwrap();
    inst.shade(&StateBlock::new()).unwrap();
    assert_eq!(color(inst.get("result")), vec![0.0; 4]);
}

#[test]
fn the_interpreter_samples_the_same_texture_made_in_memory() {
    let unit = Engine::new(EngineConfig::default())
        .unwrap()
        .compile(SOURCE, "lookup.msl")
        .unwrap();
    let m = unit.module();
    let interp = metasl_interp::Interpreter::new(m).unwrap();
    let handle = interp.textures().insert(texture(TextureKind::Tex2D));
    let sid = m.find_shader("Lookup").unwrap();
    for uv in [[0.25f32, 0.25], [0.75, 0.75], [0.5, 0.25], [0.1, 0.9]] {
        let inputs = [
            ("tex", Value::Texture(handle)),
            ("file_default", Value::Texture(TextureHandle::UNBOUND)),
            ("uv", Value::Floats(uv.to_vec())),
        ];
        let mut a = interp.instantiate(sid, &inputs).unwrap();
        interp
            .call_method(
                &mut a,
                metasl_interp::Method::Name("main"),
                &metasl_interp::State::default(),
            )
            .unwrap();
        let mut store = TextureStore::new();
        assert_eq!(store.insert(texture(TextureKind::Tex2D)), handle);
        let mut b = unit
            .instantiate_with_textures("Lookup", &inputs, store)
            .unwrap();
        b.shade(&StateBlock::new()).unwrap();
        let want = color(a.get(m, "result").cloned());
        assert!(close(&want, &color(b.get("result"))), "uv {uv:?}: {want:?}");
        assert!(
            want.iter().any(|&x| x != 0.0),
            "uv {uv:?} samples the texture"
        );
    }
}
