//! The one pipeline both drivers run, the live node and bag replay: decoded input messages →
//! synchroniser → sequence solver → output messages.

pub mod sync;
