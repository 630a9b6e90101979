//! Python bindings. SKELETON: filled in by issue 5.
