//! Typed diagnostics: each law's internals for the log as a struct of named `f64` fields, from
//! which the names the recorder uses and the wire array [`plant::bus::AgentOutput::diag`] are
//! derived ([`diagnostics!`]), so the two cannot get out of step.

/// Defines a law's diagnostics struct: its fields, in wire order, are `f64`s named as the log
/// names them; the struct gets `NAMES` (the field names, in order), `to_wire` (field k in
/// `diag[k]`, the rest 0) and `from_wire`, and a compile-time check that it fits in
/// [`plant::bus::MAX_DIAG`].
///
/// ```text
/// diagnostics! {
///     /// What the law logs.
///     pub struct Diagnostics {
///         /// The error, m.
///         err,
///     }
/// }
/// ```
macro_rules! diagnostics {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $(#[$fmeta:meta])* $field:ident ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Default)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: f64, )*
        }

        impl $name {
            /// The field names in wire order: the log's name of `diag[k]`.
            pub const NAMES: &'static [&'static str] = &[$(stringify!($field)),*];

            /// The wire array: field k in `diag[k]`, the entries beyond [`Self::NAMES`] 0.
            pub fn to_wire(self) -> [f64; ::plant::bus::MAX_DIAG] {
                let values = [$(self.$field),*];
                let mut wire = [0.0; ::plant::bus::MAX_DIAG];
                wire[..values.len()].copy_from_slice(&values);
                wire
            }

            /// The struct back from a wire array (entries beyond [`Self::NAMES`] ignored).
            pub fn from_wire(wire: &[f64; ::plant::bus::MAX_DIAG]) -> Self {
                let mut next = wire.iter().copied();
                Self {
                    $( $field: next.next().unwrap_or(0.0), )*
                }
            }
        }

        const _: () = assert!($name::NAMES.len() <= ::plant::bus::MAX_DIAG);
    };
}

#[cfg(test)]
mod tests {
    diagnostics! {
        /// A test struct.
        pub struct Two {
            /// First.
            alpha,
            /// Second.
            beta,
        }
    }

    #[test]
    fn names_and_wire_follow_the_fields() {
        assert_eq!(Two::NAMES, ["alpha", "beta"]);
        let d = Two {
            alpha: 1.5,
            beta: -2.0,
        };
        let w = d.to_wire();
        assert_eq!((w[0], w[1], w[2]), (1.5, -2.0, 0.0));
        assert_eq!(Two::from_wire(&w), d);
    }
}
