#![allow(dead_code)]
pub mod lecture;
pub mod mcap_out;
#[path = "../support/shared.rs"]
pub mod shared;
