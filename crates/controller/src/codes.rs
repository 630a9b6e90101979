//! The wire codes of the controller's enums: each enum's numbers (in the log, on the
//! status service), its names (in the log's events and the operator's messages) and
//! its variants, written once as a table.
//!
//! [`wire_table!`] turns a table of `Variant = code, "name";` rows into `code`,
//! `from_code`, `name` and `ALL`, so that a code cannot be given twice to two variants
//! by two hand-written functions that drift apart: the compiler checks that the table
//! covers every variant (the `match` of `code` is exhaustive) and that no code repeats
//! (the `match` of `from_code` would have an unreachable arm, which the macro makes an
//! error), and the tests check that every row reads back.

/// Implements `code`, `from_code`, `name` and `ALL` for a fieldless enum (or one whose
/// variants carry a fieldless enum, written `Variant(Inner::Case)`) from one table.
///
/// ```ignore
/// wire_table! {
///     ArmAction {
///         None = 0, "none";
///         Arm = 1, "arm";
///     }
/// }
/// ```
macro_rules! wire_table {
    ($ty:ident { $( $variant:ident $( ( $inner:path ) )? = $code:literal, $name:literal; )* }) => {
        impl $ty {
            /// Every value, in the table's order.
            pub const ALL: &'static [Self] = &[ $( Self::$variant $( ( $inner ) )?, )* ];

            /// The number on the wire (the log's records, the status service).
            pub const fn code(self) -> u32 {
                match self {
                    $( Self::$variant $( ( $inner ) )? => $code, )*
                }
            }

            /// The value of a wire code; `None` for a code the table does not have.
            #[deny(unreachable_patterns)]
            pub const fn from_code(code: u32) -> Option<Self> {
                match code {
                    $( $code => Some(Self::$variant $( ( $inner ) )?), )*
                    _ => None,
                }
            }

            /// The short machine-readable name (the log's events, `status --json`).
            pub const fn name(self) -> &'static str {
                match self {
                    $( Self::$variant $( ( $inner ) )? => $name, )*
                }
            }
        }
    };
}

pub(crate) use wire_table;
