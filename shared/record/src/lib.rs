//! The recording format of hand, shared by the operator CLI (`hand`) and the gateway
//! (`hand-gateway`): a sample as recorded ([`rows`]), the columns of each stream ([`columns`]),
//! their CSV ([`csv`]) and wire ([`wire`]) encodings, the subscriptions of a running set
//! ([`inlets`], [`fingers`]) and the names on Zenoh with the two sides' session
//! configurations ([`keys`]).

pub mod columns;
pub mod csv;
pub mod fingers;
pub mod inlets;
pub mod keys;
pub mod rows;
pub mod wire;
