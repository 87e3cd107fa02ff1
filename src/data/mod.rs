//! Parcel data: reading CSV streams, generating synthetic ones, and the item-type table that
//! gives the planner its familiarity score. This module knows nothing about the bin.

pub mod br;
mod csv_read;
mod generate;
mod item_types;
pub mod split;

pub use csv_read::{
    DEFAULT_MAX_PARCELS, DataError, ReadOptions, ReadReport, Units, oversized, read_parcels,
    read_parcels_from,
};
pub use generate::{GenOptions, Preset, generate, write_csv};
pub use item_types::{ItemTypes, TypeKey};
