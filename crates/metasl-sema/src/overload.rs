//! Overload resolution, shared by builtins and user functions.
//!
//! Each candidate of the right arity is scored argument by argument: an `in` parameter takes an argument
//! through an implicit conversion ([`crate::types::implicit_cost`]); an `out`/`inout` parameter needs an
//! argument of exactly its type. Viable candidates are ranked by (number of conversions, total cost);
//! a unique best wins, a tie is an ambiguity. Either failure lists the candidates.
//!
//! Conversions between colours and vectors (`float3` <-> `Color3`, `float4` <-> `Color`, dialect
//! section 11) are tried in a second round, only when no candidate fits without them: a call that
//! resolved before colours were four-vectors keeps its choice (or its ambiguity), and in the second
//! round a vector converting to a colour costs less than the reverse, so `lerp(Color, float4, float)`
//! picks the `Color` overload.

use crate::types::{color_vector, implicit_cost};
use metasl_ir::{Module, ParamMode, Signature, Type};

/// The outcome of resolving one call.
pub enum Resolution {
    /// The index of the chosen candidate.
    Chosen(usize),
    /// No candidate fits.
    NoMatch,
    /// Several candidates fit equally well (their indices).
    Ambiguous(Vec<usize>),
}

/// Picks the best candidate for arguments of types `args`.
pub fn resolve(candidates: &[Signature], args: &[Type]) -> Resolution {
    match resolve_round(candidates, args, false) {
        Resolution::NoMatch => resolve_round(candidates, args, true),
        other => other,
    }
}

/// One round of [`resolve`]; `colors`: whether colour <-> vector conversions are allowed.
fn resolve_round(candidates: &[Signature], args: &[Type], colors: bool) -> Resolution {
    let mut best: Option<(u32, u32)> = None;
    let mut best_idx: Vec<usize> = Vec::new();
    for (i, sig) in candidates.iter().enumerate() {
        if sig.params.len() != args.len() {
            continue;
        }
        let mut conversions = 0;
        let mut cost = 0;
        let mut viable = true;
        for ((pt, mode), at) in sig.params.iter().zip(args) {
            let c = match mode {
                ParamMode::In if !colors && color_vector(at, pt) => None,
                ParamMode::In => implicit_cost(at, pt),
                ParamMode::Out | ParamMode::InOut => (at == pt).then_some(0),
            };
            match c {
                Some(0) => {}
                Some(c) => {
                    conversions += 1;
                    cost += c;
                }
                None => {
                    viable = false;
                    break;
                }
            }
        }
        if !viable {
            continue;
        }
        let score = (conversions, cost);
        match best {
            Some(b) if score > b => {}
            Some(b) if score == b => best_idx.push(i),
            _ => {
                best = Some(score);
                best_idx = vec![i];
            }
        }
    }
    match best_idx.len() {
        0 => Resolution::NoMatch,
        1 => Resolution::Chosen(best_idx[0]),
        _ => Resolution::Ambiguous(best_idx),
    }
}

/// `ret name(mode type, ...)` for a candidate list.
pub fn describe(module: &Module, name: &str, sig: &Signature) -> String {
    let params: Vec<String> = sig
        .params
        .iter()
        .map(|(t, m)| match m {
            ParamMode::In => module.type_name(t),
            other => format!("{} {}", other.name(), module.type_name(t)),
        })
        .collect();
    format!(
        "{} {}({})",
        module.type_name(&sig.ret),
        name,
        params.join(", ")
    )
}

/// The note listing candidates: those of the call's arity first; at most `limit` lines.
pub fn candidate_note(
    module: &Module,
    name: &str,
    candidates: &[Signature],
    only: Option<&[usize]>,
    arity: usize,
) -> String {
    const LIMIT: usize = 24;
    let mut picked: Vec<&Signature> = match only {
        Some(idx) => idx.iter().map(|&i| &candidates[i]).collect(),
        None => {
            let same: Vec<&Signature> = candidates
                .iter()
                .filter(|s| s.params.len() == arity)
                .collect();
            if same.is_empty() {
                candidates.iter().collect()
            } else {
                same
            }
        }
    };
    let total = picked.len();
    picked.truncate(LIMIT);
    let mut text = String::from(if only.is_some() {
        "equally good candidates:"
    } else {
        "candidates:"
    });
    for s in picked {
        text.push_str("\n  ");
        text.push_str(&describe(module, name, s));
    }
    if total > LIMIT {
        text.push_str(&format!("\n  ... and {} more", total - LIMIT));
    }
    text
}
