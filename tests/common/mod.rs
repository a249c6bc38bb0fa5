#![allow(dead_code)]
pub mod lecture;
pub mod mcap_out;
