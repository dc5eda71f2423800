//! # stovsg-formats
//!
//! Data in and out of stovsg, and the only crate that builds on rerun, mcap, zstd, lz4 and resvg:
//! - [`bag`]: ROS 2 bags in MCAP storage, read (records, index, decoding) and written;
//! - `rerun_log.rs`: Rerun recordings of episodes and recordings ([`RerunLog`]);
//! - `raster.rs`: SVG to PNG for the plots ([`Rasteriser`]);
//! - [`render_scene`]: a scene's frames and truth written to a recording folder or a bag;
//! - [`recording_graph`]: the ST-OVSG of a recording folder or bag, scored and queried;
//! - `error.rs`: [`FormatsError`], naming the file (and topic, message, field) at fault.

pub mod bag;
mod error;
mod raster;
pub mod recording_graph;
pub mod render_scene;
mod rerun_log;

pub use error::FormatsError;
pub use raster::Rasteriser;
pub use rerun_log::{FRAME, RerunLog, SIM_TIME};
