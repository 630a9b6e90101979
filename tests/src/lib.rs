//! Home of the cross-crate tests (in `tests/tests/`) and, beside them, the Python tests
//! (`tests/python/`). The library itself is empty.
#![forbid(unsafe_code)]
