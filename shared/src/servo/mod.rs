//! Servo boards and the servo mapping (DESIGN.md §6): the groundwork of the servo bridge.
//! Byte-exact encoders and decoders of the Pololu Maestro compact protocol and the Lynxmotion
//! SSC-32 ASCII protocol, and the joint-angle → pulse mapping with its limits.

pub mod board;
pub mod emulator;
pub mod mapping;
pub mod protocol;
