//! The thin proc-macro that runs codegen at build time. Not built yet (issue 4).
