//! serde's deserialization errors in the user's terms: the field at fault and what it accepts.

use super::checks::one_line;
use super::controllers::quoted;
use super::exact;
use super::spec::MotionSpec;
use crate::field_error::FieldError;

/// A deserialization error at `path` (serde_path_to_error's, `.` for the whole file)
/// in the user's terms: `root` names the whole file; an unknown name of a choice
/// (`controller`, `planner.kind`, `target.motion.kind`, …) lists the names serde knows;
/// and serde's words for the tagged table `target.motion` (whose path serde reports
/// without the key) become the key at fault; `motion_kind` is the `kind` the file
/// gives there, if any.
pub fn spec_error(path: &str, message: &str, root: &str, motion_kind: Option<&str>) -> FieldError {
    let path = if path == "." { root } else { path };
    let msg = one_line(message);
    // serde reports an unknown kind at `target.motion.kind`, a key at `target.motion`.
    let motion = path.strip_suffix(".kind").unwrap_or(path);
    let is_motion = motion.ends_with("target.motion");
    if let Some((got, known)) = unknown_variant(&msg) {
        let path = if is_motion {
            format!("{motion}.kind")
        } else {
            path.to_string()
        };
        let one_of = if known.matches(", ").count() + known.matches(" or ").count() > 1 {
            "one of "
        } else {
            ""
        };
        return FieldError::new(path, format!("must be {one_of}{known}, got {got:?}"));
    }
    if is_motion {
        let path = motion;
        let quoted_key = |prefix: &str| {
            let rest = msg.strip_prefix(prefix)?;
            Some(rest[..rest.find('`')?].to_string())
        };
        let kind = motion_kind.map_or_else(|| "this kind".to_string(), |k| format!("kind = {k:?}"));
        if let Some(key) = quoted_key("missing field `") {
            let reason = if key == "kind" {
                format!("is required (one of {})", kinds_of::<MotionSpec>())
            } else {
                format!("is required for {kind}")
            };
            return FieldError::new(format!("{path}.{key}"), reason);
        }
        if let Some(key) = quoted_key("unknown field `") {
            return FieldError::new(format!("{path}.{key}"), format!("does not apply to {kind}"));
        }
    }
    if let Some(key) = msg
        .strip_prefix("missing field `")
        .and_then(|rest| rest.split('`').next())
    {
        let at = if path == root {
            key.to_string()
        } else {
            format!("{path}.{key}")
        };
        return FieldError::new(at, "is required");
    }
    FieldError::new(path, plain_words(&msg))
}

/// serde's ``unknown variant `x`, expected one of `a`, `b`, `c` `` as `x` and
/// `"a", "b" or "c"`.
fn unknown_variant(msg: &str) -> Option<(&str, String)> {
    let rest = msg.strip_prefix("unknown variant `")?;
    let (got, known) = rest.split_once("`, expected ")?;
    Some((got, quoted(known.split('`').skip(1).step_by(2))))
}

/// The `kind`s the tagged enum `T` knows, as serde lists them for an unknown one: the
/// enum's own list, not a table kept beside it.
fn kinds_of<T: serde::de::DeserializeOwned>() -> String {
    match serde_json::from_value::<T>(serde_json::json!({ "kind": "" })) {
        Err(e) => unknown_variant(&e.to_string()).map_or_else(String::new, |(_, known)| known),
        Ok(_) => String::new(),
    }
}

/// serde's words for a type mismatch in the user's terms: `invalid type: string "a",
/// expected f64` → `must be a number, got the string "a"`; the typed array reader's own
/// expectation (`a list of exactly 3 numbers`, `exact::Fixed`) is kept as it is.
fn plain_words(msg: &str) -> String {
    let expected = |e: &str| -> Option<String> {
        let e = e.trim();
        Some(match e {
            "f64" => "a number".into(),
            "u64" | "usize" | "u32" => "a whole number ≥ 0".into(),
            "a boolean" => "true or false".into(),
            "a string" => "a string".into(),
            _ if e.starts_with("a finite number") || e.starts_with(exact::EXPECTING) => e.into(),
            _ => return None,
        })
    };
    for prefix in ["invalid type: ", "invalid value: "] {
        let Some(rest) = msg.strip_prefix(prefix) else {
            continue;
        };
        let Some((got, want)) = rest.rsplit_once(", expected ") else {
            continue;
        };
        let Some(want) = expected(want) else {
            continue;
        };
        let got = got
            .replace("integer `", "")
            .replace("floating point `", "")
            .replace("boolean `", "")
            .replace('`', "");
        // A long number (1e308 written out in full) is shown in exponent form.
        let got = match got.trim().parse::<f64>() {
            Ok(v) if got.len() > 12 => format!("{v:e}"),
            _ => got,
        };
        // A JSON value has no NaN: Python's float("nan") arrives as null.
        if (want == "a number" || want.starts_with("a finite number")) && got == "null" {
            return "must be a finite number, got NaN or None".into();
        }
        return format!("must be {want}, got {got}");
    }
    msg.to_string()
}
