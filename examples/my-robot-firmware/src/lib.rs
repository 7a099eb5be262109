//! An example user's firmware crate: the controller firmware of `my_robot.toml`, generated
//! on `cargo build` by twsbr's `firmware!` proc-macro (design, certificates, fixed-point
//! compilation). Editing the spec regenerates it on the next build.
#![no_std]
#![forbid(unsafe_code)]

codegen_macro::firmware!("my_robot.toml");
