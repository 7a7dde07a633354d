//! PyO3 bindings (filled in later).
