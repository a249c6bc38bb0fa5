//! The pure core: every stage takes values and returns values, touches no bytes, files or
//! threads, and depends on nothing outside this module.
//!
//! ```text
//! geometry  model            poses, points; the values that flow between the stages
//! detect                     scan → cylinders (derivative edges, averaged rays)
//! odometry  tf  stream       odometry samples and interpolation, the frame tree, lining scans
//!                            up with odometry in a bounded out-of-order window
//! pair  estimate  correct    detections ↔ landmarks, the closed-form transform, the corrected
//!                            pose and the track-mode fold (Tracker)
//! index  relocalize          the landmark map's grid; finding the pose again from one scan's
//!                            constellation of detections, with no prior (issue 15)
//! ```

pub mod correct;
pub mod detect;
pub mod estimate;
pub mod filter;
pub mod geometry;
pub mod index;
pub mod model;
pub mod odometry;
pub mod pair;
pub mod relocalize;
pub mod robust;
pub mod smooth;
pub mod stream;
pub mod tf;
