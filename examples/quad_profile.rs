//! Times single-point shading against batched quad shading of one benchmark shader (minimum of
//! interleaved rounds), for profiling the quad path with `perf`: `cargo run --release --example quad_profile --
//! [phong|marble|tiles|bsdf|texture] [quad] [precise]` (`quad`: only the batched loop, for a profile of it alone; `precise`: precise math,
//! fast otherwise).

use metasl::jit::{StateVar, Texture, TextureKind, TextureStore, Value};
use metasl::{Engine, EngineConfig, MathMode, StateBatch, StateBlock};
use std::time::Instant;

const TEXTURED: &str = "shader Textured {
  input:
    texture2D tex;
  output:
    Color result;
  void main() {
      float2 uv = state::texture_coordinate[0].xy;
      Color a = tex2D(tex, uv * 3.0);
      Color b = tex2D(tex, uv.yx * 5.0 + float2(0.3, 0.1));
      result = lerp(a, b, 0.25) * 1.5;
  }
};";

fn main() {
    let which = std::env::args().nth(1).unwrap_or_else(|| "phong".into());
    let flag = |name: &str| std::env::args().skip(2).any(|a| a == name);
    let quad_only = flag("quad");
    let (src, shader, var, output) = match which.as_str() {
        "tiles" => (
            include_str!("../benches/shaders/tiles.msl"),
            "Bench_tiles",
            StateVar::TextureCoordinate,
            "result",
        ),
        "marble" => (
            include_str!("../benches/shaders/marble.msl"),
            "Bench_marble",
            StateVar::Position,
            "result",
        ),
        // Random numbers in the coordinate's x and y, a component mask in z (the default normal and
        // direction).
        "bsdf" => (
            include_str!("../benches/shaders/bsdf_select.msl"),
            "Bench_bsdf_select",
            StateVar::TextureCoordinate,
            "selection",
        ),
        // Two bilinear lookups of a 64x64 texture and a little arithmetic.
        "texture" => (TEXTURED, "Textured", StateVar::TextureCoordinate, "result"),
        _ => (
            include_str!("../benches/shaders/phong.msl"),
            "Bench_phong",
            StateVar::Normal,
            "result",
        ),
    };
    let engine = Engine::new(EngineConfig {
        math: if flag("precise") {
            MathMode::Precise
        } else {
            MathMode::Fast
        },
        ..Default::default()
    })
    .expect("engine");
    let unit = engine.compile(src, "bench.msl").expect("compiles");
    let instance = || {
        if which != "texture" {
            return unit.instantiate(shader, &[]).expect("instance");
        }
        let texels: Vec<f32> = (0..64 * 64)
            .flat_map(|i| {
                let (x, y) = ((i % 64) as f32, (i / 64) as f32);
                [
                    (x * 0.3).sin().abs(),
                    (y * 0.2).cos().abs(),
                    ((x + y) % 7.0) / 7.0,
                    1.0,
                ]
            })
            .collect();
        let texture =
            Texture::from_rgba32f(TextureKind::Tex2D, 64, 64, 1, &texels, Default::default())
                .expect("texture");
        let mut store = TextureStore::new();
        let handle = store.insert(texture);
        unit.instantiate_with_textures(shader, &[("tex", Value::Texture(handle))], store)
            .expect("instance")
    };
    let mut single = instance();
    let mut quad = instance();
    let out1 = single.float_output(output).expect("output");
    let out4 = quad.float_output(output).expect("output");
    let n = 512;
    let pts: Vec<[f32; 3]> = (0..n)
        .map(|i| {
            let t = i as f32 * 0.37;
            [t.sin(), t.cos().abs() + 0.1, 0.3 + (t * 0.5).sin() * 0.2]
        })
        .collect();
    let mut st = StateBlock::new();
    let mut batch = StateBatch::new(n);
    let mut out = vec![0.0f32; 4 * n];
    // The host's points as arrays, one per state variable, for the bulk setters.
    let uvs: Vec<[f32; 4]> = pts
        .iter()
        .enumerate()
        .map(|(i, p)| [p[0].abs(), p[1].fract(), (i % 8) as f32, 0.0])
        .collect();
    let floats: Vec<f32> = pts.iter().flatten().copied().collect();
    // Rounds of the two loops interleaved, the minimum of each kept (the VM's noise only adds time).
    let rounds = if quad_only { 20_000 } else { 4_000 };
    let (mut single_best, mut quad_best) = (f64::MAX, f64::MAX);
    for _ in 0..rounds {
        if !quad_only {
            let t = Instant::now();
            for (i, p) in pts.iter().enumerate() {
                if var == StateVar::TextureCoordinate {
                    st.set_texture_coordinate(0, uvs[i]);
                } else {
                    st.set_float3(var, *p);
                }
                single.shade(&st).expect("shade");
                let mut o = [0.0f32; 4];
                single.read_output(out1, &mut o);
                std::hint::black_box(o);
            }
            single_best = single_best.min(t.elapsed().as_secs_f64());
        }
        let t = Instant::now();
        if var == StateVar::TextureCoordinate {
            batch.set_texture_coordinates(0, &uvs).expect("points");
        } else {
            batch.set_floats_all(var, &floats).expect("points");
        }
        quad.shade_batch(&batch, &[out4], &mut out).expect("batch");
        std::hint::black_box(&out);
        quad_best = quad_best.min(t.elapsed().as_secs_f64());
    }
    let single_ns = single_best * 1e9 / n as f64;
    let quad_ns = quad_best * 1e9 / n as f64;
    println!(
        "{which}: single {single_ns:.1} ns/pt, quad {quad_ns:.1} ns/pt ({:.2}x)",
        quad_ns / single_ns
    );
    if quad_only {
        return;
    }
    // An image on all cores against one (RAYON_NUM_THREADS decides "all").
    let (w, h) = (256, 128);
    let mut img = vec![0.0f32; w * h * 4];
    let t = Instant::now();
    for _ in 0..50 {
        quad.shade_image(
            w,
            h,
            &[out4],
            |x, y, lane, q| {
                let (u, v) = (x as f32 / 256.0, y as f32 / 256.0);
                if var == StateVar::TextureCoordinate {
                    q.set_texture_coordinate(lane, 0, [u, v, 0.0, 0.0])
                } else {
                    q.set_floats(lane, var, &[u, v, 0.3])
                }
            },
            &mut img,
        )
        .expect("image");
    }
    println!(
        "{which}: image {:.1} ns/px on {} threads",
        t.elapsed().as_secs_f64() * 1e9 / (50 * w * h) as f64,
        rayon::current_num_threads()
    );
}
