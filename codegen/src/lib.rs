//! The codegen stage: chooses fixed-point formats by range analysis and emits `#![no_std]`
//! controller modules. Not built yet (issue 4); this crate holds no code so that nothing can
//! call a stage that does not exist.
