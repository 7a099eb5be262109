//! Firmware modules generated from `model-spec/robots/asac2011.toml`. Not built yet (issue 4).
#![no_std]
