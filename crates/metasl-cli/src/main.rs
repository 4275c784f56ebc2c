//! `metaslc`: the MetaSL command-line compiler.
//!
//! The only crate that touches the file system and sets exit codes: it reads sources (and their
//! imports) from disk, runs the compiler stages and prints diagnostics as text or JSON.
//! Exit status: 0 clean, 1 when any file has errors, 2 for usage errors.

use clap::{Parser, Subcommand, ValueEnum};
use metasl::Source;
use metasl_diagnostics::{Diagnostic, SourceMap, has_errors, render};
use metasl_syntax::SourceLoader;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "metaslc",
    version,
    about = "The MetaSL shading-language compiler"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Format {
    Text,
    Json,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Engine {
    /// The reference interpreter.
    Interp,
    /// The Cranelift JIT.
    Jit,
    /// The JIT's quad kernel: four shading points (a 2x2 pixel quad) in lock step; prints the value
    /// of each lane. `ddx`/`ddy` may differentiate any expression.
    Quad,
}

#[derive(clap::Args)]
struct Common {
    /// Folder to search for `#import`ed files (after the importing file's own folder); repeatable.
    #[arg(short = 'I', long = "include", value_name = "DIR")]
    include: Vec<PathBuf>,
    /// Print nothing; only the exit status tells.
    #[arg(short, long)]
    quiet: bool,
    /// How diagnostics are printed.
    #[arg(long, value_enum, default_value = "text")]
    format: Format,
}

#[derive(Subcommand)]
enum Command {
    /// Check MetaSL files for errors.
    Check {
        /// Files to check.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        #[command(flatten)]
        common: Common,
    },
    /// Print the typed IR of a file.
    EmitIr {
        /// The file.
        file: PathBuf,
        #[command(flatten)]
        common: Common,
    },
    /// Print the optimised Cranelift IR and machine code the JIT makes of a function or method.
    EmitAsm {
        /// The file.
        file: PathBuf,
        /// A global function, or a method as `Shader::method` (e.g. `Phong::main`).
        function: String,
        /// Use the fast (approximate) math mode.
        #[arg(long)]
        fast_math: bool,
        /// List `main()` of an instance with default inputs, specialised to them (`FUNCTION` names the
        /// shader).
        #[arg(long)]
        specialize: bool,
        /// List the quad kernel (four points in lock step) instead of the single-point entry.
        #[arg(long, conflicts_with = "specialize")]
        quad: bool,
        #[command(flatten)]
        common: Common,
    },
    /// Evaluate an expression in the scope of a file's globals and print its value.
    Eval {
        /// The engine that runs the expression.
        #[arg(long, value_enum, default_value = "jit")]
        engine: Engine,
        /// Use the fast (approximate) math mode (JIT engine only).
        #[arg(long)]
        fast_math: bool,
        /// Units of work the evaluation may spend, one per function entered and per loop iteration
        /// (both engines count alike), or `none` for no bound.
        #[arg(long, value_name = "N|none", default_value = DEFAULT_EVAL_BUDGET, value_parser = parse_budget)]
        budget: Budget,
        /// A MetaSL file whose functions, constants and types the expression may use.
        #[arg(long)]
        file: Option<PathBuf>,
        /// Quad engine: a state variable's value in each of the four lanes, as
        /// `NAME=LANE0:LANE1:LANE2:LANE3` in the value syntax of its type (e.g.
        /// `position=0,0,0:1,0,0:0,1,0:1,1,0`); repeatable. Unset, lane `j` is the default state moved
        /// by one pixel per lane: `raster` + (j % 2, j / 2) and `position` + (j % 2, j / 2, 0) / 64.
        #[arg(long = "lane-state", value_name = "NAME=V0:V1:V2:V3")]
        lane_state: Vec<String>,
        /// The expression, e.g. `normalize(float3(1, 2, 2))`.
        #[arg(allow_hyphen_values = true)]
        expression: String,
        #[command(flatten)]
        common: Common,
    },
    /// Print the syntax tree of a file.
    Parse {
        /// The file.
        file: PathBuf,
        #[command(flatten)]
        common: Common,
    },
}

/// Reads the root file and its imports from the file system: only regular files, at most
/// `MAX_SOURCE_BYTES` of them (`metasl_runtime::file`), so `/dev/zero` cannot fill the memory and a FIFO
/// cannot hang the run. A refusal is the front end's "cannot read" diagnostic, naming the file (at the
/// `#import`, or for the root file on its own).
struct FsLoader;

impl SourceLoader for FsLoader {
    fn read(&self, path: &Path) -> Result<Option<Vec<u8>>, String> {
        let limit = metasl_syntax::MAX_SOURCE_BYTES as u64;
        match metasl_runtime::file::read_regular(path, limit) {
            Ok(b) => Ok(Some(b)),
            Err(metasl_runtime::file::ReadError::NotFound) => Ok(None),
            Err(e) => Err(e.to_string()),
        }
    }
}

fn json_diagnostics(sources: &SourceMap, diags: &[Diagnostic]) -> String {
    let mut out = String::new();
    for d in diags {
        let (file, line, column) = d.location(sources);
        let obj = serde_json::json!({
            "file": file,
            "line": line,
            "column": column,
            "severity": d.severity.to_string(),
            "message": d.message,
        });
        out.push_str(&obj.to_string());
        out.push('\n');
    }
    out
}

fn report(common: &Common, sources: &SourceMap, diags: &[Diagnostic]) {
    if common.quiet || diags.is_empty() {
        return;
    }
    let text = match common.format {
        Format::Text => render(sources, diags),
        Format::Json => json_diagnostics(sources, diags),
    };
    let stream = if common.format == Format::Json {
        &mut std::io::stdout() as &mut dyn Write
    } else {
        &mut std::io::stderr()
    };
    let _ = stream.write_all(text.as_bytes());
}

fn options(common: &Common) -> metasl::FrontendOptions {
    metasl::FrontendOptions {
        include_dirs: common.include.clone(),
        ..Default::default()
    }
}

/// The lanes' state for `eval --engine quad`: the default state moved by one pixel per lane, then the
/// `--lane-state` values.
fn quad_state(
    settings: &[String],
    module: &metasl_ir::Module,
) -> Result<metasl::QuadState, String> {
    use metasl_ir::StateVar;
    let mut points: Vec<metasl::StateBlock> = (0..metasl::QUAD)
        .map(|j| {
            let mut s = metasl::StateBlock::new();
            let (dx, dy) = ((j % 2) as f32, (j / 2) as f32);
            if let metasl::Value::Floats(r) = s.get(StateVar::Raster) {
                s.set(
                    StateVar::Raster,
                    &metasl::Value::Floats(vec![r[0] + dx, r[1] + dy]),
                );
            }
            if let metasl::Value::Floats(p) = s.get(StateVar::Position) {
                s.set_float3(
                    StateVar::Position,
                    [p[0] + dx / 64.0, p[1] + dy / 64.0, p[2]],
                );
            }
            s
        })
        .collect();
    for setting in settings {
        let (name, values) = setting
            .split_once('=')
            .ok_or_else(|| format!("`--lane-state {setting}`: expected NAME=V0:V1:V2:V3"))?;
        let var = StateVar::from_name(name.trim())
            .ok_or_else(|| format!("`--lane-state {setting}`: no state variable `{name}`"))?;
        let lanes: Vec<&str> = values.split(':').collect();
        if lanes.len() != metasl::QUAD {
            return Err(format!(
                "`--lane-state {setting}`: {} values given, one per lane (4) expected",
                lanes.len()
            ));
        }
        for (j, text) in lanes.iter().enumerate() {
            let v = metasl_interp::parse_value(text, &var.ty(), module).map_err(|e| {
                format!(
                    "`--lane-state {setting}`: lane {j}: `{text}` is not a `{}`: {e}",
                    var.ty()
                )
            })?;
            points[j].set(var, &v);
        }
    }
    Ok(metasl::QuadState::from_points([
        &points[0], &points[1], &points[2], &points[3],
    ]))
}

/// The validated IR of `file`, its diagnostics reported; `None` when it has errors.
fn compile_file(file: &Path, common: &Common) -> Option<metasl_ir::Module> {
    compile_file_with(file, common, false)
}

/// [`compile_file`], accepting derivatives of any expression when `quad` (quad kernels).
fn compile_file_with(file: &Path, common: &Common, quad: bool) -> Option<metasl_ir::Module> {
    let mut sources = SourceMap::new();
    let (module, diags) = metasl::compile(
        &mut sources,
        Source::Path(file),
        &FsLoader,
        &metasl::FrontendOptions {
            sema: metasl::sema::Options {
                allow_nonlinear_derivatives: quad,
            },
            ..options(common)
        },
    );
    report(common, &sources, &diags);
    module
}

/// The `--budget` of `eval` when none is given: the interpreter spends it in seconds, and a loop that
/// does not end stops instead of hanging the terminal.
const DEFAULT_EVAL_BUDGET: &str = "10000000";

/// A `--budget`: `Some(units)`, or `None` for no bound (`none`).
#[derive(Clone, Copy)]
struct Budget(Option<u64>);

fn parse_budget(text: &str) -> Result<Budget, String> {
    if text == "none" {
        return Ok(Budget(None));
    }
    text.parse()
        .map(|n| Budget(Some(n)))
        .map_err(|_| format!("`{text}` is neither a number of units nor `none`"))
}

fn math_mode(fast_math: bool) -> metasl::MathMode {
    if fast_math {
        metasl::MathMode::Fast
    } else {
        metasl::MathMode::Precise
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Check { files, common } => {
            let mut failed = false;
            for file in &files {
                let mut sources = SourceMap::new();
                let (_module, diags) = metasl::compile(
                    &mut sources,
                    Source::Path(file),
                    &FsLoader,
                    &options(&common),
                );
                report(&common, &sources, &diags);
                failed |= has_errors(&diags);
            }
            if failed {
                ExitCode::from(1)
            } else {
                ExitCode::SUCCESS
            }
        }
        Command::EmitIr { file, common } => match compile_file(&file, &common) {
            Some(m) => {
                print!("{}", metasl_ir::dump(&m));
                ExitCode::SUCCESS
            }
            None => ExitCode::from(1),
        },
        Command::EmitAsm {
            file,
            function,
            fast_math,
            specialize,
            quad,
            common,
        } => {
            let Some(module) = compile_file_with(&file, &common, quad) else {
                return ExitCode::from(1);
            };
            let config = metasl::EngineConfig {
                math: math_mode(fast_math),
                quad_derivatives: quad,
                ..Default::default()
            };
            let listing = metasl::Engine::new(config)
                .and_then(|e| e.compile_module(module))
                .map_err(|e| e.to_string())
                .and_then(|unit| {
                    if specialize {
                        unit.instantiate(&function, &[])
                            .and_then(|inst| inst.disassemble_specialized())
                    } else if quad {
                        unit.disassemble_quad(&function)
                    } else {
                        unit.disassemble(&function)
                    }
                    .map_err(|e| e.to_string())
                });
            match listing {
                Ok(text) => {
                    print!("{text}");
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("{}: error: {e}", file.display());
                    ExitCode::from(1)
                }
            }
        }
        Command::Eval {
            engine,
            fast_math,
            budget: Budget(budget),
            file,
            lane_state,
            expression,
            common,
        } => {
            if !lane_state.is_empty() && engine != Engine::Quad {
                eprintln!("metaslc: error: `--lane-state` applies to the quad engine only");
                return ExitCode::from(2);
            }
            if fast_math && engine == Engine::Interp {
                eprintln!("metaslc: error: `--fast-math` applies to the JIT engine only");
                return ExitCode::from(2);
            }
            let mut sources = SourceMap::new();
            let source = file.as_deref().map(Source::Path);
            let (compiled, diags) = metasl::compile_expression(
                &mut sources,
                source,
                &expression,
                &FsLoader,
                &metasl::FrontendOptions {
                    sema: metasl::sema::Options {
                        allow_nonlinear_derivatives: engine == Engine::Quad,
                    },
                    ..options(&common)
                },
            );
            report(&common, &sources, &diags);
            let Some((module, func)) = compiled else {
                return ExitCode::from(1);
            };
            let ty = module.function(func).ret.clone();
            let result = match engine {
                Engine::Interp => metasl_interp::Interpreter::with_options(
                    &module,
                    metasl_interp::Options {
                        budget,
                        ..Default::default()
                    },
                    Default::default(),
                )
                .and_then(|i| i.call_function(func, &[]))
                .map(|(v, _)| v)
                .map_err(|e| e.to_string()),
                Engine::Jit => {
                    let config = metasl::EngineConfig {
                        math: math_mode(fast_math),
                        budget,
                        ..Default::default()
                    };
                    metasl::Engine::new(config)
                        .and_then(|e| e.compile_module(module.clone()))
                        .map_err(|e| e.to_string())
                        .and_then(|unit| {
                            unit.call_id(func, &[], &metasl::StateBlock::new())
                                .map(|(v, _)| v)
                                .map_err(|e| e.to_string())
                        })
                }
                Engine::Quad => {
                    let config = metasl::EngineConfig {
                        math: math_mode(fast_math),
                        budget,
                        quad_derivatives: true,
                        ..Default::default()
                    };
                    let lanes = match quad_state(&lane_state, &module) {
                        Ok(s) => s,
                        Err(e) => {
                            eprintln!("metaslc: error: {e}");
                            return ExitCode::from(2);
                        }
                    };
                    let result = metasl::Engine::new(config)
                        .and_then(|e| e.compile_module(module.clone()))
                        .map_err(|e| e.to_string())
                        .and_then(|unit| {
                            unit.call_quad_id(func, [&[], &[], &[], &[]], &lanes)
                                .map_err(|e| e.to_string())
                        });
                    return match result {
                        Ok(values) => {
                            for (j, (v, _)) in values.iter().enumerate() {
                                let text = metasl_interp::format_value(v, &ty, &module);
                                println!("lane {j}: {text}");
                            }
                            ExitCode::SUCCESS
                        }
                        Err(e) => {
                            eprintln!("<expression>: error: {e}");
                            ExitCode::from(1)
                        }
                    };
                }
            };
            match result {
                Ok(value) => {
                    println!("{}", metasl_interp::format_value(&value, &ty, &module));
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("<expression>: error: {e}");
                    ExitCode::from(1)
                }
            }
        }
        Command::Parse { file, common } => {
            let mut sources = SourceMap::new();
            let (program, diags) =
                metasl_syntax::load_program(&mut sources, &file, &common.include, &FsLoader);
            report(&common, &sources, &diags);
            if let Some(root) = program.files.last() {
                print!("{}", metasl_syntax::dump::dump_file(&root.ast));
            }
            if has_errors(&diags) {
                ExitCode::from(1)
            } else {
                ExitCode::SUCCESS
            }
        }
    }
}
