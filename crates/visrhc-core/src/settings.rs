//! The declaration macro of a settings struct whose fields carry their defaults
//! (`IbvsSettings`, `PbvsSettings`, `TargetEstimatorSettings`, …): each field and its
//! default are written once, side by side, in the syntax of Rust's default field
//! values (RFC 3681, `field: Type = value`), instead of a struct and a hand-kept
//! `impl Default` that lists every field again.

/// A struct as written, but with `= default` after each field's type, and the
/// `Default` that gives every field its value.
macro_rules! settings {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            $($(#[$fmeta:meta])* $fvis:vis $field:ident: $ty:ty = $default:expr,)+
        }
    ) => {
        $(#[$meta])*
        $vis struct $name {
            $($(#[$fmeta])* $fvis $field: $ty,)+
        }

        impl Default for $name {
            fn default() -> Self {
                Self {
                    $($field: $default,)+
                }
            }
        }
    };
}

pub(crate) use settings;
